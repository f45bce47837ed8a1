"""``synthesize``: the sensitivity H-infinity design of thesis chapter 3, end to end.

Steps (thesis 3.3.1, with the lower bounds of DESIGN.md):

1. Lower bound: the nominal full-order LMI optimum and, with sensitivity
   blocks, the full-order LMI optimum of the augmented open-loop plant
   (free controller); the larger is reported with its name. Optionally the
   relaxed LMI (3.21) over a box around the design.
2. Upper bound and start: state feedback (3.25), then output feedback with
   ``Cc = F`` (3.31); the nominal full-order controller is a second start.
   For another order the starts are reduced (balanced/modal truncation),
   padded, or (order 0) least-squares fits of F.
3. Local BMI with bisection on gamma (:mod:`irod_mb.control.synthesis.bmi`).
4. Certificate on the closed loop rebuilt from the returned controller.
"""

from __future__ import annotations

import dataclasses
import time
from typing import Sequence

import control
import numpy as np

from irod_mb.errors import CertificateError, InputError, SolverError
from irod_mb.control.norms import hinf_norm
from irod_mb.control.plant import GeneralizedPlant
from irod_mb.control.sensitivity import Controller, sensitivity_augment
from irod_mb.control.synthesis.bmi import LFTModel, bmi_bisection
from irod_mb.control.synthesis.certificate import Certificate, certify_models
from irod_mb.control.synthesis.lmi import (as_models, check_detectable, check_stabilizable, full_order_bound, full_order_lmi,
                                   output_feedback_lmi, relaxed_lower_bound, state_feedback_lmi)

__all__ = ["SynthesisResult", "synthesize", "candidate_starts", "worst_norm"]


@dataclasses.dataclass(frozen=True)
class SynthesisResult:
    """A certified H-infinity design.

    Attributes
    ----------
    controller : Controller
        ``x_c' = Ac x_c + Bc y, u = Cc x_c + Dc y`` (eq. 3.5).
    gamma : float
        Certified H-infinity norm of the (sensitivity-augmented) closed loop,
        recomputed from ``controller`` (worst over models for robust designs).
    gamma_lower : float
        Best valid lower bound on gamma over all controllers of any order.
    gamma_lower_method : str
        Which bound it is (``"full-order LMI (nominal)"``,
        ``"full-order LMI (augmented)"``, ``"relaxed LMI (3.21) ..."``).
    gamma_lmi_upper : float
        Certified norm of the best LMI start (3.31 or nominal full order), or
        ``nan`` when the order has no LMI start.
    spectral_abscissa : float
        Largest real part of the closed-loop poles, < 0.
    order : int
        Controller order.
    lower_bounds : dict
        Every lower bound computed, by method.
    statuses : dict
        Solver statuses and notes per step.
    history : tuple
        BMI bisection ``(gamma_trial, feasible, nu, seconds)``.
    seconds : float
        Wall time of the whole synthesis.
    certificate : Certificate
    """

    controller: Controller
    gamma: float
    gamma_lower: float
    gamma_lower_method: str
    gamma_lmi_upper: float
    spectral_abscissa: float
    order: int
    lower_bounds: dict
    statuses: dict
    history: tuple
    seconds: float
    certificate: Certificate

    def to_json_dict(self) -> dict:
        """The CLI's JSON: gamma, gamma_lower, gamma_lower_method, gamma_lmi_upper, controller, spectral_abscissa, seconds."""
        def num(x):
            return None if x is None or not np.isfinite(x) else float(x)
        return {"gamma": num(self.gamma), "gamma_lower": num(self.gamma_lower),
                "gamma_lower_method": self.gamma_lower_method,
                "gamma_lmi_upper": num(self.gamma_lmi_upper),
                "controller": self.controller.to_dict(),
                "spectral_abscissa": num(self.spectral_abscissa), "seconds": float(self.seconds)}


def worst_norm(lfts: Sequence[LFTModel], theta: np.ndarray, fast: bool = True) -> float:
    """Worst certified H-infinity norm over the LFT models for ``theta`` (inf if unstable).

    ``fast`` uses AB13DD confirmed by the Hamiltonian test (see
    :func:`irod_mb.control.norms.hinf_norm_certified`); the final certificate always
    runs both methods.
    """
    g = 0.0
    for l in lfts:
        Acl, Bcl, Ccl, Dcl = l.closed_loop(theta)
        if not np.all(np.isfinite(Acl)):
            return np.inf
        try:
            v = hinf_norm((Acl, Bcl, Ccl, Dcl), fast=fast)
        except CertificateError:
            return np.inf
        g = max(g, v)
        if not np.isfinite(g):
            return np.inf
    return g


def _reduce(K: Controller, nc: int) -> list[Controller]:
    """Order-nc versions of K: balanced truncation (stable K) and modal truncation."""
    out = []
    n = K.nc
    if nc == n:
        return [K]
    if nc > n:
        pad = nc - n
        Ac = np.block([[K.Ac, np.zeros((n, pad))], [np.zeros((pad, n)), -np.eye(pad)]])
        return [Controller(Ac, np.vstack([K.Bc, np.zeros((pad, K.ny))]),
                           np.hstack([K.Cc, np.zeros((K.nu, pad))]), K.Dc)]
    ss = K.to_statespace()
    try:
        if np.max(np.linalg.eigvals(K.Ac).real) < 0:
            r = control.balred(ss, nc, method="matchdc" if nc > 0 else "truncate")
            out.append(Controller(np.atleast_2d(r.A).reshape(nc, nc), np.asarray(r.B).reshape(nc, K.ny),
                                  np.asarray(r.C).reshape(K.nu, nc), np.asarray(r.D).reshape(K.nu, K.ny)))
            r = control.balred(ss, nc, method="truncate")
            out.append(Controller(np.atleast_2d(r.A).reshape(nc, nc), np.asarray(r.B).reshape(nc, K.ny),
                                  np.asarray(r.C).reshape(K.nu, nc), np.asarray(r.D).reshape(K.nu, K.ny)))
    except Exception:  # noqa: BLE001 - a failed reduction is just one start fewer
        pass
    # modal truncation: keep the nc slowest modes (real Schur form, sorted)
    try:
        import scipy.linalg as sla
        ev = np.linalg.eigvals(K.Ac)
        thr = np.sort(np.abs(ev))[min(nc, n) - 1] if nc > 0 else -1.0
        Tm, Zm, sdim = sla.schur(K.Ac, output="real", sort=lambda x, y=0.0: abs(complex(x, y)) <= thr + 1e-12)
        if sdim == nc and nc > 0:
            Ab = Zm.T @ K.Ac @ Zm
            Bb, Cb = Zm.T @ K.Bc, K.Cc @ Zm
            A11, A12, A21, A22 = Ab[:nc, :nc], Ab[:nc, nc:], Ab[nc:, :nc], Ab[nc:, nc:]
            out.append(Controller(A11, Bb[:nc], Cb[:, :nc], K.Dc))
            if np.linalg.cond(A22) < 1e10:  # singular perturbation (keeps DC gain)
                iA = np.linalg.inv(A22)
                out.append(Controller(A11 - A12 @ iA @ A21, Bb[:nc] - A12 @ iA @ Bb[nc:],
                                      Cb[:, :nc] - Cb[:, nc:] @ iA @ A21, K.Dc - Cb[:, nc:] @ iA @ Bb[nc:]))
    except Exception:  # noqa: BLE001
        pass
    if nc == 0:
        try:
            dc = K.Dc - K.Cc @ np.linalg.solve(K.Ac, K.Bc)
            out.append(Controller.static(dc))
        except np.linalg.LinAlgError:
            pass
        out.append(Controller.static(K.Dc))
    return out


def candidate_starts(plant: GeneralizedPlant, nc: int, starts: Sequence[Controller],
                     F: np.ndarray | None) -> list[Controller]:
    """Order-nc starting controllers from full-order starts and a state-feedback gain."""
    out = []
    for K in starts:
        if K is None:
            continue
        out += _reduce(K, nc) if K.nc != nc else [K]
    if F is not None:
        Cp = np.linalg.pinv(plant.C2)
        Dc = F @ Cp
        if nc == 0:
            out.append(Controller.static(Dc))
            for s in (0.5, 0.1):
                out.append(Controller.static(s * Dc))
        else:
            out.append(Controller(-np.eye(nc), np.zeros((nc, plant.ny)), np.zeros((plant.nu, nc)), Dc))
    out.append(Controller(-np.eye(nc), np.zeros((nc, plant.ny)), np.zeros((plant.nu, nc)),
                          np.zeros((plant.nu, plant.ny))))
    return out


def synthesize(plant: GeneralizedPlant, dplants: Sequence[GeneralizedPlant] = (), order="full",
               warm_start: Controller | None = None, *, weights=None,
               models: Sequence[tuple] | None = None, bmi: bool | str = "auto", rtol: float = 2e-3,
               max_steps: int = 8, maxiter: int = 150, polish: bool = True,
               polish_iter: int = 1000, time_limit: float | None = None,
               relaxed_bound: bool | str = "auto", lower_bound: bool | str = True, lmi_starts: bool = True,
               solver_opts: dict | None = None) -> SynthesisResult:
    """Sensitivity H-infinity synthesis of a controller of any order (thesis chapter 3).

    Minimizes the H-infinity norm from w to ``[z; W_1 z_b1; ...]`` of the
    augmented closed loop (eq. 3.6) over controllers of the given order.
    Without ``dplants`` this is ordinary fixed-order H-infinity design.

    Parameters
    ----------
    plant : GeneralizedPlant
        Nominal plant G(b0) (``D22 = 0``).
    dplants : sequence of GeneralizedPlant
        dG/db_i at b0 (same dimensions as ``plant``), one per uncertain parameter.
    order : "full" or int
        Controller order; ``"full"`` = ``plant.n``, 0 = static output feedback.
    warm_start : Controller, optional
        Start the BMI from this controller (e.g. the previous design of an
        outer loop); reduced or padded when its order differs.
    weights : sequence, optional
        Static weights on each z_bi (scalar or (k, nz) matrix).
    models : sequence of (plant, dplants, weights), optional
        Multi-model robust design: minimize the worst norm over these models
        (``plant``/``dplants`` then only name the first); see
        :func:`irod_mb.control.synthesis.comparators.robust_hinf`.
    bmi : bool or "auto"
        Run the local BMI after the LMI start (``False``: LMI upper bound
        only; ``"auto"``: skip it for full order without sensitivity blocks,
        where the full-order LMI controller is already optimal).
    rtol : float
        Relative gap at which the bisection stops.
    max_steps, maxiter : int
        Bisection steps; BFGS iterations per step.
    polish : bool
        Before the BMI, minimize the certified closed-loop norm directly over
        the controller entries (nonsmooth BFGS, :mod:`irod_mb.control.synthesis.direct`)
        from the start; the BMI then continues from there (it is smooth in
        (P, Theta), so it passes the multi-peak kinks where the direct BFGS
        stalls), and the direct step runs again if the BMI gained. The
        nu_gamma BFGS alone stalls when the Lyapunov matrix is ill-conditioned
        (lightly damped loops); the direct step does not.
    polish_iter : int
        BFGS iterations of the polish.
    time_limit : float, optional
        Seconds for the BMI phase; the best certified controller is returned.
    relaxed_bound : bool or "auto"
        Compute the relaxed LMI bound (3.21) in a box around the design
        ("auto": only when small enough).
    lower_bound : bool or "nominal"
        Compute the full-order lower bounds (nominal and augmented); ``"nominal"``:
        only the nominal one (valid for the augmented loop too, since its norm is
        at least the nominal loop's; much cheaper on large augmented plants).
    lmi_starts : bool
        Use the LMI starts (False: only ``warm_start`` and trivial starts).
    solver_opts : dict, optional
        Extra cvxpy ``solve`` options (e.g. ``{"max_iter": 200}``).

    Returns
    -------
    SynthesisResult
        Certified; never returned for a failed certificate.

    Raises
    ------
    DimensionError, PlantInputError, UnstabilizableError, UndetectableError,
    InfeasibleLMIError, LMISolverError, CertificateError
    """
    t0 = time.perf_counter()
    if models is None:
        models = as_models(plant, dplants, weights)
    else:
        models = as_models(models)
    p0 = models[0][0]
    for pl, _, _ in models:
        check_stabilizable(pl)
        check_detectable(pl)
    if isinstance(order, str):
        if order != "full":
            raise InputError(f"order must be 'full' or an integer >= 0, got {order!r}")
        nc = p0.n
    else:
        nc = int(order)
        if nc < 0 or nc != order:
            raise InputError(f"order must be 'full' or an integer >= 0, got {order!r}")
    if warm_start is not None and not isinstance(warm_start, Controller):
        raise InputError(f"warm_start must be a Controller, got {type(warm_start).__name__}")
    if warm_start is not None and warm_start.Dc.shape != (p0.nu, p0.ny):
        from irod_mb.errors import DimensionError
        raise DimensionError("warm_start Dc", (p0.nu, p0.ny), warm_start.Dc.shape)
    statuses: dict = {}
    lower: dict = {}
    # 1. nominal full-order LMI (controller, and the start of the lower bounds) ---
    # (only a start when lmi_starts, only a bound when lower_bound: skipped otherwise)
    nominal_full = []
    nominal_cert = []
    for i, (pl, dps, ws) in enumerate(models if (lmi_starts or lower_bound) else ()):
        r = full_order_lmi(pl, solver_opts=solver_opts)
        statuses[f"full-order LMI (nominal) model {i}"] = f"{r.status}, primal gamma={r.gamma:.6g}"
        nominal_full.append(r.controller)
        gK = worst_norm([LFTModel.build(pl, [], None, pl.n)], r.controller.theta)
        nominal_cert.append(gK)
        if lower_bound:
            up = gK if np.isfinite(gK) else r.gamma * 1.01
            lb, st = full_order_bound(pl, upper=up, solver_opts=solver_opts)
            statuses[f"full-order bound (nominal) model {i}"] = st
            key = "full-order LMI (nominal)"
            lower[key] = max(lower.get(key, 0.0), lb)
    lfts = [LFTModel.build(pl, dps, ws, nc) for pl, dps, ws in models]

    def cert(theta):
        return worst_norm(lfts, theta)

    # 2. LMI starts -----------------------------------------------------------
    starts: list[Controller] = []
    F = None
    lmi_upper = np.nan
    if lmi_starts:
        try:
            sf = state_feedback_lmi(models, solver_opts=solver_opts)
            statuses["state-feedback LMI (3.25)"] = f"{sf.status}, gamma={sf.gamma:.6g}"
            F = sf.F
            of = output_feedback_lmi(models, F=F, solver_opts=solver_opts)
            statuses["output-feedback LMI (3.31)"] = f"{of.status}, gamma={of.gamma:.6g}"
            starts.append(of.controller)
        except SolverError as exc:
            if len(models) == 1 and not len(models[0][1]):
                raise
            statuses["output-feedback LMI (3.31)"] = f"failed: {exc}"
        starts += nominal_full
        full_vals = []
        for K in starts:
            if K.nc == p0.n:
                full_vals.append(worst_norm([LFTModel.build(pl, dps, ws, p0.n) for pl, dps, ws in models],
                                            K.theta))
        finite = [v for v in full_vals if np.isfinite(v)]
        lmi_upper = min(finite) if finite else np.nan
    if warm_start is not None:
        starts = [warm_start] + starts
    cands = candidate_starts(p0, nc, starts, F)
    scored = []
    for K in cands:
        if K.nc != nc:
            continue
        v = cert(K.theta)
        scored.append((v, K))
    scored.sort(key=lambda t: t[0])
    if scored and not np.isfinite(scored[0][0]):
        # no stabilizing start: minimize the spectral abscissa from the least unstable ones
        from irod_mb.control.synthesis.bmi import stabilize

        def alpha(K):
            return max(np.max(np.linalg.eigvals(l.closed_loop(K.theta)[0]).real) for l in lfts)
        order_a = sorted(scored, key=lambda t: alpha(t[1]))
        rng = np.random.default_rng(0)
        tries = [K for _, K in order_a[:3]]
        tries += [Controller.from_theta(tries[0].theta + 0.1 * rng.standard_normal(tries[0].theta.shape)
                                        * max(1.0, np.abs(tries[0].theta).max()), nc) for _ in range(2)]
        for K in tries:
            th, a = stabilize(lfts, K.theta)
            if a < 0:
                v = cert(th)
                if np.isfinite(v):
                    scored.insert(0, (v, Controller.from_theta(th, nc)))
                    statuses["stabilization"] = f"spectral abscissa minimized to {a:.3g}"
                    break
    if not scored or not np.isfinite(scored[0][0]):
        raise SolverError(f"{p0.name}: no stabilizing order-{nc} start found (tried {len(scored)} "
                          "reductions of the LMI controllers); try another order or a warm_start")
    g0, K0 = scored[0]
    statuses["start"] = f"best of {len(scored)} starts, gamma={g0:.6g}"
    if lower_bound is True:
        for i, (pl, dps, ws) in enumerate(models):
            if len(dps):
                aug = sensitivity_augment(pl, dps, ws)
                ga = worst_norm([LFTModel.build(pl, dps, ws, nc)], K0.theta)
                lb, st = full_order_bound(aug, upper=ga if np.isfinite(ga) else g0,
                                          solver_opts=solver_opts)
                statuses[f"full-order bound (augmented) model {i}"] = st
                key = "full-order LMI (augmented)"
                lower[key] = max(lower.get(key, 0.0), lb)
    if not lower:
        lower["none"] = 0.0
    gamma_lower = max(lower.values())
    method = max(lower, key=lower.get)
    # 3. local optimization ----------------------------------------------------
    hist: tuple = ()
    theta = K0.theta
    gamma = g0
    if bmi == "auto":
        # full order, one plant, no sensitivity: the LMI controller is already the optimum
        bmi = not (nc == p0.n and len(models) == 1 and not len(models[0][1]) and warm_start is None)
        polish = polish and bmi
    deadline = None if time_limit is None else t0 + time_limit

    def left():
        return None if deadline is None else max(0.5, deadline - time.perf_counter())

    if polish and (gamma - gamma_lower) > rtol * gamma:
        from irod_mb.control.synthesis.direct import direct_hinf
        th2, g2, nfev, sec = direct_hinf(lfts, theta, maxiter=polish_iter, time_limit=left())
        g2c = cert(th2)
        statuses["direct"] = f"nonsmooth BFGS on the norm, {nfev} evaluations, gamma {gamma:.6g} -> {g2c:.6g}"
        if g2c < gamma:
            theta, gamma = th2, g2c
    if bmi and (gamma - gamma_lower) > rtol * gamma:
        gb = gamma
        res = bmi_bisection(lfts, theta, gamma, cert, gamma_lower=gamma_lower, rtol=rtol,
                            max_steps=max_steps, maxiter=min(maxiter, 100) if polish else maxiter,
                            time_limit=left(),
                            first_step=0.01 if polish else 0.05, max_fails=1 if polish else 4,
                            certify_one=lambda l, th: worst_norm([l], th))
        statuses["BMI"] = f"{res.status}, {len(res.history)} levels, gamma {gb:.6g} -> {res.gamma:.6g}"
        hist = res.history
        if res.gamma < gamma:
            theta, gamma = res.theta, res.gamma
            if polish and (gb - gamma) > rtol * gb:
                th2, g2, nfev, sec = direct_hinf(lfts, theta, maxiter=polish_iter, time_limit=left())
                g2c = cert(th2)
                statuses["direct (after BMI)"] = f"{nfev} evaluations, gamma {gamma:.6g} -> {g2c:.6g}"
                if g2c < gamma:
                    theta, gamma = th2, g2c
    K = Controller.from_theta(theta, nc)
    # optional relaxed bound (3.21) in a box around the design
    if relaxed_bound and len(lfts) == 1:
        small = lfts[0].N * (lfts[0].N + 1) // 2 * lfts[0].n_theta <= 6000
        if relaxed_bound is True or small:
            try:
                from irod_mb.control.synthesis.bmi import lyapunov_for
                P = lyapunov_for(lfts[0], theta, gamma * 1.01)
                tb = 2.0 * max(1e-6, float(np.max(np.abs(theta))))
                pb = 2.0 * max(1e-6, float(np.max(np.abs(P)))) if P is not None else 1.0
                rb = relaxed_lower_bound(lfts[0], tb, pb, max_products=10 ** 6, solver_opts=solver_opts)
                if rb is not None:
                    lower[f"relaxed LMI (3.21), box |theta|<={tb:.3g}, |P|<={pb:.3g}"] = rb
            except SolverError as exc:
                statuses["relaxed LMI (3.21)"] = f"failed: {exc}"
    # 4. certificate ------------------------------------------------------------
    c = certify_models(models, K, claimed=gamma, claimed_rtol=1e-3)
    glob = {k: v for k, v in lower.items() if not k.startswith("relaxed")}
    gamma_lower = max(glob.values())
    method = max(glob, key=glob.get)
    if gamma_lower > c.gamma * (1 + 1e-4):
        # the LMI bound is numerical; the design is certified independently, so keep the design
        # and refuse the bound instead of reporting a number that is contradicted
        statuses["lower bound"] = (f"{method} gave {gamma_lower:.8g} > certified {c.gamma:.8g}: "
                                   "numerically inconsistent, not reported")
        gamma_lower, method = 0.0, f"none ({method} inconsistent with the certified design)"
    return SynthesisResult(K, c.gamma, float(gamma_lower), method, float(lmi_upper),
                           c.spectral_abscissa, nc, dict(lower), statuses, hist,
                           time.perf_counter() - t0, c)
