"""LMI steps of the sensitivity H-infinity design (thesis section 3.2), cvxpy + Clarabel.

* :func:`state_feedback_lmi` -- eq. (3.25): ``u = F x`` on the augmented
  closed loop (3.22), ``Q1 = diag(Q, ..., Q)`` (one block per (x, x_b)
  copy; the thesis's four blocks are a misprint), ``L = F Q``.
* :func:`output_feedback_lmi` -- eq. (3.31): order-n controller with
  ``Cc = F``, ``Dc = 0``, in the coordinates ``(x, x - x_c, x_b, x_b - x_cb)``
  (eq. 3.27), ``P1 = diag(P, Pc, P_b, Pc)``, ``Z = Pc Ac``, ``G = Pc Bc``
  (with the misprints of eq. 3.29 (D11 F -> D12 F) and 3.32 (K -> F) fixed).
  Its value is the upper bound and the BMI's initial point.
* :func:`full_order_lmi` -- full-order H-infinity optimum by the
  change of variables of Scherer, Gahinet and Chilali (1997); no rank
  assumption on D12, D21, so it also gives the lower bound on a
  sensitivity-augmented plant whose y_b is noise-free.
* :func:`relaxed_lower_bound` -- eq. (3.21): the BMI with every product
  ``p_i theta_j`` replaced by a new variable bounded by its McCormick
  envelope over a box; a lower bound for controllers and Lyapunov matrices
  in that box only.

All three of the first functions accept several models at once (a list of
``(plant, dplants, weights)``): one controller, per-model Lyapunov blocks
where the linearization allows it (the multi-model robust start).
Constraints are named; an infeasible problem raises
:class:`InfeasibleLMIError` naming the constraints that cannot hold.
"""

from __future__ import annotations

import dataclasses
import time
from typing import Sequence

import cvxpy as cp
import numpy as np

from irod_mb.errors import InputError, ModelError, SolverError
from irod_mb.control.plant import GeneralizedPlant
from irod_mb.control.sensitivity import Controller, _check_dplants

__all__ = [
    "LMIResult",
    "InfeasibleLMIError",
    "LMISolverError",
    "UnstabilizableError",
    "UndetectableError",
    "check_stabilizable",
    "check_detectable",
    "state_feedback_lmi",
    "output_feedback_lmi",
    "full_order_lmi",
    "relaxed_lower_bound",
    "as_models",
]


class InfeasibleLMIError(SolverError):
    """An LMI is infeasible; ``constraints`` names the ones that cannot hold."""

    def __init__(self, what: str, constraints: Sequence[str], hint: str = ""):
        self.constraints = tuple(constraints)
        msg = f"{what} is infeasible; constraint(s) that cannot hold: {', '.join(self.constraints) or '?'}"
        super().__init__(msg + (f"; {hint}" if hint else ""))


class LMISolverError(SolverError):
    """The LMI solver failed (numerical trouble, iteration limit)."""


class UnstabilizableError(ModelError):
    """(A, B2) has an unstable mode the control input cannot reach."""


class UndetectableError(ModelError):
    """(C2, A) has an unstable mode the measurements cannot see."""


@dataclasses.dataclass(frozen=True)
class LMIResult:
    """Result of one LMI step.

    Attributes
    ----------
    gamma : float
        The LMI's optimal bound (not yet the certified closed-loop norm).
    controller : Controller or None
        Output-feedback controller (``None`` for state feedback).
    F : ndarray or None
        State-feedback gain (state feedback and the (3.31) step).
    status : str
        Solver status.
    seconds : float
        Wall time.
    lyapunov : tuple of ndarray
        Lyapunov matrices in the closed loop's own coordinates (one per
        model), for warm starts.
    """

    gamma: float
    controller: Controller | None
    F: np.ndarray | None
    status: str
    seconds: float
    lyapunov: tuple = ()


Model = tuple  # (plant, dplants, weights)


def as_models(plant_or_models, dplants=(), weights=None) -> list[Model]:
    """Normalize a plant (+ derivatives) or a list of plants into a list of models."""
    if isinstance(plant_or_models, GeneralizedPlant):
        items = [(plant_or_models, list(dplants), weights)]
    else:
        items = []
        for m in plant_or_models:
            if isinstance(m, GeneralizedPlant):
                items.append((m, list(dplants), weights))
            else:
                m = tuple(m)
                items.append((m[0], list(m[1]) if len(m) > 1 else [], m[2] if len(m) > 2 else None))
    if not items:
        raise InputError("no plant given")
    p0 = items[0][0]
    out = []
    for i, (pl, dps, ws) in enumerate(items):
        if not isinstance(pl, GeneralizedPlant):
            raise InputError(f"model {i} is not a GeneralizedPlant")
        if (pl.nu, pl.ny, pl.nw, pl.nz) != (p0.nu, p0.ny, p0.nw, p0.nz):
            raise InputError(f"model {i} has channels (nu, ny, nw, nz) = {(pl.nu, pl.ny, pl.nw, pl.nz)}, "
                             f"expected {(p0.nu, p0.ny, p0.nw, p0.nz)} like model 0")
        _check_dplants(pl, dps)
        if np.any(pl.D22) or any(np.any(d.D22) for d in dps):
            raise ModelError(f"{pl.name}: D22 != 0 is not supported by the synthesis; "
                             "absorb it by loop shifting or remove the feedthrough from u to y")
        if ws is None:
            ws = [np.eye(pl.nz)] * len(dps)
        ws = [np.asarray(w, dtype=float) * np.eye(pl.nz) if np.ndim(w) == 0 else np.asarray(w, dtype=float)
              for w in ws]
        if len(ws) != len(dps):
            raise InputError(f"model {i}: {len(ws)} sensitivity weights for {len(dps)} parameters")
        out.append((pl, dps, ws))
    return out


# --------------------------------------------------------------------------- checks
def _pbh_unstable(A, M, left: bool, tol: float):
    ev, V = np.linalg.eig(A.T if left else A)
    bad = []
    for lam, v in zip(ev, V.T):
        if lam.real >= -tol:
            r = (v.conj() @ M) if left else (M @ v)
            if np.linalg.norm(r) <= 1e-8 * max(1.0, np.linalg.norm(M)) * np.linalg.norm(v):
                bad.append(lam)
    return bad


def check_stabilizable(plant: GeneralizedPlant, *, tol: float = 1e-9) -> None:
    """Raise :class:`UnstabilizableError` if (A, B2) is not stabilizable (PBH test)."""
    bad = _pbh_unstable(plant.A, plant.B2, True, tol)
    if bad:
        raise UnstabilizableError(
            f"{plant.name}: (A, B2) is not stabilizable: mode(s) {np.round(bad, 6).tolist()} with "
            "Re >= 0 cannot be reached by u; expected every unstable mode controllable, "
            "found these uncontrollable; add an actuator or change the model")


def check_detectable(plant: GeneralizedPlant, *, tol: float = 1e-9) -> None:
    """Raise :class:`UndetectableError` if (C2, A) is not detectable (PBH test)."""
    bad = _pbh_unstable(plant.A, plant.C2, False, tol)
    if bad:
        raise UndetectableError(
            f"{plant.name}: (C2, A) is not detectable: mode(s) {np.round(bad, 6).tolist()} with "
            "Re >= 0 are invisible in y; expected every unstable mode observable, "
            "found these unobservable; add a sensor or change the model")


# --------------------------------------------------------------------------- solving
def _solve(prob: cp.Problem, named: dict, what: str, solver_opts: dict | None, hint: str = "") -> str:
    opts = {"solver": cp.CLARABEL}
    opts.update(solver_opts or {})
    try:
        prob.solve(**opts)
    except cp.error.SolverError as exc:
        raise LMISolverError(f"{what}: the LMI solver failed ({' '.join(str(exc).split())[:200]}); "
                             "try rescaling the plant (states, inputs, parameter units) "
                             "or a larger margin") from None
    status = prob.status
    if status in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE):
        return status
    if status in (cp.INFEASIBLE, cp.INFEASIBLE_INACCURATE):
        raise InfeasibleLMIError(what, _culprits(named, opts), hint)
    raise LMISolverError(f"{what}: the LMI solver returned status {status!r}; expected 'optimal'")


def _culprits(named: dict, opts: dict, strict: bool = False) -> list[str]:
    """Relax every named LMI by a slack; those needing a positive slack are the culprits.

    ``strict``: return [] (not "all") when the diagnosis itself fails or finds none.
    """
    slacks, cons = {}, []
    for name, (expr, kind) in named.items():
        s = cp.Variable(nonneg=True)
        slacks[name] = s
        n = expr.shape[0]
        cons.append(expr << s * np.eye(n) if kind == "nsd" else expr >> -s * np.eye(n))
    try:
        cp.Problem(cp.Minimize(sum(slacks.values())), cons).solve(**opts)
        out = [k for k, s in slacks.items() if s.value is not None and s.value > 1e-6]
    except Exception:  # noqa: BLE001 - diagnosis only
        out = []
    return out if (out or strict) else list(named)


def _sym(X):
    return 0.5 * (X + X.T)


def _bl(rows):
    return cp.bmat(rows)


# --------------------------------------------------------------------------- state feedback (3.25)
def state_feedback_lmi(plant, dplants=(), weights=None, *, margin: float = 1e-7,
                       backoff: float = 0.02, solver_opts: dict | None = None) -> LMIResult:
    """State-feedback LMI (3.25) on the sensitivity-augmented closed loop (3.22).

    Parameters
    ----------
    plant : GeneralizedPlant or list of models
        Nominal plant, or a list of ``(plant, dplants, weights)`` for one
        gain F shared by several models (common ``Q``).
    dplants : sequence of GeneralizedPlant
        dG/db_i (empty: ordinary state-feedback H-infinity).
    weights : sequence, optional
        Static weights on z_bi.
    margin : float
        Strictness margin: ``LMI <= -margin I``, ``Q >= margin I``.
    backoff : float
        The gain F is taken from a second solve at ``gamma (1 + backoff)``
        that minimizes ``mu`` with ``F Q F^T <= mu I`` (optimal state
        feedback is often high-gain, which ruins the (3.31) step).

    Returns
    -------
    LMIResult
        ``F`` (nu, n) and the LMI bound ``gamma``: no state feedback reaches a
        smaller norm with a common block-diagonal Lyapunov matrix.
    """
    t0 = time.perf_counter()
    models = as_models(plant, dplants, weights)
    p0 = models[0][0]
    n, nu = p0.n, p0.nu
    for pl, _, _ in models:
        if pl.n != n:
            raise InputError("state feedback over several models needs equal state dimensions")
        check_stabilizable(pl)
    Q = cp.Variable((n, n), symmetric=True)
    L = cp.Variable((nu, n))
    gamma = cp.Variable()
    named = {"Q > 0": (Q, "psd")}
    cons = [Q >> margin * np.eye(n)]
    for m, (pl, dps, ws) in enumerate(models):
        k = 1 + len(dps)
        AQ = pl.A @ Q + pl.B2 @ L
        CQ = pl.C1 @ Q + pl.D12 @ L
        Ab = [[None] * k for _ in range(k)]
        Cb = [[None] * k for _ in range(len(ws) + 1)]
        for i in range(k):
            for j in range(k):
                Ab[i][j] = np.zeros((n, n))
        Ab = [[cp.Constant(np.zeros((n, n))) for _ in range(k)] for _ in range(k)]
        Cb = [[cp.Constant(np.zeros((pl.nz, n))) for _ in range(k)] for _ in range(k)]
        for i in range(k):
            Ab[i][i] = AQ
            Cb[i][i] = CQ
        for i, d in enumerate(dps):
            Ab[i + 1][0] = d.A @ Q + d.B2 @ L
            Cb[i + 1][0] = d.C1 @ Q + d.D12 @ L
        Cbw = [Cb[0]] + [[ws[i] @ Cb[i + 1][j] for j in range(k)] for i in range(len(dps))]
        AA = _bl(Ab)
        CC = _bl(Cbw)
        BB = np.vstack([pl.B1] + [d.B1 for d in dps])
        DD = np.vstack([pl.D11] + [ws[i] @ d.D11 for i, d in enumerate(dps)])
        nzk, nw = DD.shape
        lmi = _bl([[AA + AA.T, BB, CC.T],
                   [BB.T, -gamma * np.eye(nw), DD.T],
                   [CC, DD, -gamma * np.eye(nzk)]])
        lmi = _sym(lmi)
        name = f"state-feedback bounded-real LMI (3.25), model {m}"
        named[name] = (lmi, "nsd")
        cons.append(lmi << -margin * np.eye(lmi.shape[0]))
    prob = cp.Problem(cp.Minimize(gamma), cons)
    status = _solve(prob, named, "state-feedback LMI (3.25)", solver_opts,
                    "the plant may not be stabilizable by state feedback")
    g1 = float(gamma.value)
    Qv, Lv = Q.value, L.value
    if backoff > 0:
        # moderate gain: at gamma (1 + backoff) minimize mu with F Q F^T <= mu I, Q >= q0 I
        q0 = 0.5 * float(np.min(np.linalg.eigvalsh(0.5 * (Qv + Qv.T))))
        mu = cp.Variable()
        cons2 = [c for c in cons[1:]] + [Q >> max(q0, margin) * np.eye(n), gamma == g1 * (1 + backoff),
                                         _sym(_bl([[mu * np.eye(nu), L], [L.T, Q]])) >> 0]
        prob2 = cp.Problem(cp.Minimize(mu), cons2)
        try:
            _solve(prob2, named, "state-feedback LMI (3.25), gain step", solver_opts)
            Qv, Lv = Q.value, L.value
            status += "/gain step ok"
        except SolverError:
            status += "/gain step failed"
    F = np.linalg.solve(Qv.T, Lv.T).T
    return LMIResult(g1, None, F, status, time.perf_counter() - t0, (np.linalg.inv(Qv),))


# --------------------------------------------------------------------------- output feedback (3.31)
def output_feedback_lmi(plant, dplants=(), weights=None, *, F: np.ndarray, margin: float = 1e-7,
                        solver_opts: dict | None = None) -> LMIResult:
    """Output-feedback LMI (3.31): order-n controller with ``Cc = F``, ``Dc = 0``.

    Parameters
    ----------
    plant, dplants, weights
        As in :func:`state_feedback_lmi` (several models share ``Pc``, ``Z``,
        ``G``; each model has its own ``P`` and ``P_b``).
    F : (nu, n) array
        State-feedback gain (from :func:`state_feedback_lmi`).

    Returns
    -------
    LMIResult
        Controller ``(Pc^-1 Z, Pc^-1 G, F, 0)`` and the LMI bound; ``lyapunov``
        holds each model's P1 mapped back to the coordinates
        ``[x; x_c; x_b1; x_cb1; ...]`` of :func:`~irod_mb.control.sensitivity.sensitivity_closed_loop`.
    """
    t0 = time.perf_counter()
    models = as_models(plant, dplants, weights)
    p0 = models[0][0]
    n, nu, ny = p0.n, p0.nu, p0.ny
    F = np.asarray(F, dtype=float)
    if F.shape != (nu, n):
        from irod_mb.errors import DimensionError
        raise DimensionError("state-feedback gain F", (nu, n), F.shape)
    for m, (pl, _, _) in enumerate(models):
        check_detectable(pl)
        a = float(np.max(np.linalg.eigvals(pl.A + pl.B2 @ F).real))
        if a >= 0:
            raise InfeasibleLMIError(
                "output-feedback LMI (3.31)", [f"P (A + B2 F) + (A + B2 F)^T P < 0, block (1,1), model {m}"],
                f"A + B2 F has spectral abscissa {a:.4g} >= 0 (expected < 0): F does not stabilize; "
                "take F from state_feedback_lmi")
    Pc = cp.Variable((n, n), symmetric=True)
    Z = cp.Variable((n, n))
    G = cp.Variable((n, ny))
    gamma = cp.Variable()
    cons = [Pc >> margin * np.eye(n)]
    named = {"Pc > 0": (Pc, "psd")}
    Pvars = []
    Zn = np.zeros((n, n))
    for m, (pl, dps, ws) in enumerate(models):
        k = 1 + len(dps)
        Ps = [cp.Variable((n, n), symmetric=True) for _ in range(k)]
        Pvars.append(Ps)
        for i, P in enumerate(Ps):
            cons.append(P >> margin * np.eye(n))
            named[f"P{'' if i == 0 else f'_b{i}'} > 0, model {m}"] = (P, "psd")
        AF = pl.A + pl.B2 @ F
        B2F = pl.B2 @ F
        # rows of M = P1 A~ in block columns (x, x~, x_b1, x~_b1, ...)
        rows = []
        Nrows = []
        zero = cp.Constant(Zn)
        for i in range(k):
            rx = [zero] * (2 * k)
            rt = [zero] * (2 * k)
            Pi = Ps[i]
            rx[2 * i] = Pi @ AF
            rx[2 * i + 1] = -Pi @ B2F
            rt[2 * i] = Pc @ AF - Z - G @ pl.C2
            rt[2 * i + 1] = Z - Pc @ B2F
            if i == 0:
                Nx = Pi @ pl.B1
                Nt = Pc @ pl.B1 - G @ pl.D21
            else:
                d = dps[i - 1]
                AFb = d.A + d.B2 @ F
                rx[0] = Pi @ AFb
                rx[1] = -Pi @ (d.B2 @ F)
                rt[0] = Pc @ AFb - G @ d.C2
                rt[1] = -Pc @ (d.B2 @ F)
                Nx = Pi @ d.B1
                Nt = Pc @ d.B1 - G @ d.D21
            rows += [rx, rt]
            Nrows += [Nx, Nt]
        MM = _bl(rows)
        NN = cp.vstack(Nrows)
        # C~ (numeric): rows z, W_i z_bi
        CF = pl.C1 + pl.D12 @ F
        D12F = pl.D12 @ F
        Ct = np.zeros(((k) * pl.nz, 2 * k * n))
        Dt = [pl.D11]
        Ct[:pl.nz, 0:n] = CF
        Ct[:pl.nz, n:2 * n] = -D12F
        crow = []
        for i, d in enumerate(dps):
            blk = np.zeros((pl.nz, 2 * k * n))
            blk[:, 0:n] = d.C1 + d.D12 @ F
            blk[:, n:2 * n] = -d.D12 @ F
            blk[:, 2 * (i + 1) * n:(2 * (i + 1) + 1) * n] = CF
            blk[:, (2 * (i + 1) + 1) * n:(2 * (i + 1) + 2) * n] = -D12F
            crow.append(ws[i] @ blk)
            Dt.append(ws[i] @ d.D11)
        Ct = np.vstack([Ct[:pl.nz]] + crow)
        Dt = np.vstack(Dt)
        nzk, nw = Dt.shape
        lmi = _sym(_bl([[MM + MM.T, NN, Ct.T],
                        [NN.T, -gamma * np.eye(nw), Dt.T],
                        [Ct, Dt, -gamma * np.eye(nzk)]]))
        name = f"output-feedback bounded-real LMI (3.31), model {m}"
        named[name] = (lmi, "nsd")
        cons.append(lmi << -margin * np.eye(lmi.shape[0]))
    prob = cp.Problem(cp.Minimize(gamma), cons)
    status = _solve(prob, named, "output-feedback LMI (3.31)", solver_opts,
                    "A + B2 F must be stable and (C2, A) detectable")
    Pcv = Pc.value
    Ac = np.linalg.solve(Pcv, Z.value)
    Bc = np.linalg.solve(Pcv, G.value)
    K = Controller(Ac, Bc, F, np.zeros((nu, ny)))
    # P1 in original coordinates: X~ = T X with T = [[I, 0], [I, -I]] per copy
    T1 = np.block([[np.eye(n), np.zeros((n, n))], [np.eye(n), -np.eye(n)]])
    lyap = []
    for Ps in Pvars:
        blocks = []
        for P in Ps:
            P1 = np.block([[P.value, np.zeros((n, n))], [np.zeros((n, n)), Pcv]])
            blocks.append(T1.T @ P1 @ T1)
        from scipy.linalg import block_diag
        lyap.append(block_diag(*blocks))
    return LMIResult(float(gamma.value), K, F, status, time.perf_counter() - t0, tuple(lyap))


# --------------------------------------------------------------------------- full order
def full_order_lmi(plant: GeneralizedPlant, *, backoff: float = 1e-3, margin: float = 1e-8,
                   solver_opts: dict | None = None) -> LMIResult:
    """Full-order H-infinity optimum by LMI (Scherer, Gahinet, Chilali 1997).

    Minimizes gamma subject to the change-of-variables LMI in
    ``(X, Y, K^, L^, M^, N^)``; then re-solves at ``gamma (1 + backoff)``
    maximizing ``t`` in ``[[Y, I], [I, X]] >= t I`` (with ``X, Y`` bounded) so
    that ``I - X Y`` is well conditioned, and reconstructs ``(Ac, Bc, Cc, Dc)``.
    No rank condition on D12 or D21 is needed.

    Returns
    -------
    LMIResult
        ``gamma`` = the LMI optimum (a lower bound for every controller of
        any order, up to solver accuracy) and the reconstructed order-n
        controller (its closed-loop norm is certified by the caller).
    """
    t0 = time.perf_counter()
    models = as_models(plant)
    pl = models[0][0]
    check_stabilizable(pl)
    check_detectable(pl)
    A, B1, B2, C1, C2, D11, D12, D21 = (pl.A, pl.B1, pl.B2, pl.C1, pl.C2, pl.D11, pl.D12, pl.D21)
    n, nu, ny, nw, nz = pl.n, pl.nu, pl.ny, pl.nw, pl.nz
    X = cp.Variable((n, n), symmetric=True)
    Y = cp.Variable((n, n), symmetric=True)
    Kh = cp.Variable((n, n))
    Lh = cp.Variable((n, ny))
    Mh = cp.Variable((nu, n))
    Nh = cp.Variable((nu, ny))
    gamma = cp.Parameter(nonneg=True)
    g = cp.Variable()
    AA = _bl([[A @ Y + B2 @ Mh, A + B2 @ Nh @ C2], [Kh, X @ A + Lh @ C2]])
    BB = cp.vstack([B1 + B2 @ Nh @ D21, X @ B1 + Lh @ D21])
    CC = cp.hstack([C1 @ Y + D12 @ Mh, C1 + D12 @ Nh @ C2])
    DD = D11 + D12 @ Nh @ D21
    def brl(gv):
        return _sym(_bl([[AA + AA.T, BB, CC.T], [BB.T, -gv * np.eye(nw), DD.T], [CC, DD, -gv * np.eye(nz)]]))
    cpl = _sym(_bl([[Y, np.eye(n)], [np.eye(n), X]]))
    L1 = brl(g)
    named = {"full-order bounded-real LMI": (L1, "nsd"), "[[Y, I], [I, X]] > 0": (cpl, "psd")}
    cons = [L1 << -margin * np.eye(L1.shape[0]), cpl >> margin * np.eye(2 * n)]
    prob = cp.Problem(cp.Minimize(g), cons)
    status = _solve(prob, named, "full-order H-infinity LMI", solver_opts)
    gopt = float(g.value)
    bound = 10.0 * max(1.0, np.linalg.norm(X.value, 2), np.linalg.norm(Y.value, 2))
    gfix = gopt * (1 + backoff) + 1e-12
    gamma.value = gfix
    t = cp.Variable()
    L2 = brl(gamma)
    cons2 = [L2 << -margin * np.eye(L2.shape[0]), cpl >> t * np.eye(2 * n),
             X << bound * np.eye(n), Y << bound * np.eye(n)]
    named2 = {"full-order bounded-real LMI at gamma(1+backoff)": (L2, "nsd")}
    prob2 = cp.Problem(cp.Maximize(t), cons2)
    try:
        status2 = _solve(prob2, named2, "full-order LMI (conditioning step)", solver_opts)
        if t.value is None or t.value <= 0:
            raise LMISolverError("conditioning step gave no margin")
    except SolverError:
        prob.solve(solver=cp.CLARABEL, **(solver_opts or {}))
        status2 = "phase-1 solution"
    Xv, Yv = X.value, Y.value
    U_, s_, Vt_ = np.linalg.svd(np.eye(n) - Xv @ Yv)
    U = U_ * np.sqrt(s_)
    Vt = (np.sqrt(s_)[:, None]) * Vt_  # I - XY = U Vt
    left = np.block([[U, Xv @ B2], [np.zeros((nu, n)), np.eye(nu)]])
    right = np.block([[Vt, np.zeros((n, ny))], [C2 @ Yv, np.eye(ny)]])
    mid = np.block([[Kh.value - Xv @ A @ Yv, Lh.value], [Mh.value, Nh.value]])
    theta = np.linalg.solve(left, mid) @ np.linalg.inv(right)
    K = Controller.from_theta(theta, n)
    return LMIResult(gopt, K, None, f"{status}/{status2}", time.perf_counter() - t0, ())


# --------------------------------------------------------------------------- relaxed bound (3.21)
def relaxed_lower_bound(lft, theta_box: float, p_box: float, *, theta_free=None,
                        max_products: int = 20000, margin: float = 1e-8,
                        solver_opts: dict | None = None) -> float | None:
    """Relaxed LMI lower bound (eq. 3.21) of the bounded-real BMI over a box.

    Every product ``p_a theta_b`` of a Lyapunov entry and a controller entry
    in ``P B0 Theta`` is replaced by a variable ``w_ab`` constrained to the
    McCormick envelope of the box ``|theta_b| <= theta_box``,
    ``|p_a| <= p_box`` (tighter than the thesis's plain bounds on w, and
    still valid). The minimal gamma of the relaxed LMI is a lower bound on
    the BMI's gamma for every controller and Lyapunov matrix in the box.

    Parameters
    ----------
    lft : irod_mb.control.synthesis.bmi.LFTModel
        The closed-loop structure (one model).
    theta_box, p_box : float
        Box half-widths.
    max_products : int
        Refuse (return ``None``) when the number of lifted products exceeds it.

    Returns
    -------
    float or None
        The bound, or ``None`` if the problem is too large.
    """
    N = lft.N
    nth = lft.n_theta
    iu = np.triu_indices(N)
    npv = len(iu[0])
    if npv * nth > max_products:
        return None
    pvec = cp.Variable(npv)
    th = cp.Variable(nth)
    W = cp.Variable((npv, nth))
    # P from vech
    Ebasis = np.zeros((N * N, npv))
    for a, (i, j) in enumerate(zip(*iu)):
        Ebasis[i * N + j, a] = 1.0
        Ebasis[j * N + i, a] = 1.0
    P = cp.reshape(Ebasis @ pvec, (N, N), order="C")
    # bilinear part P B0 Theta_a: sum_ab w_ab E_a B0 T_b  (N x ncol)
    Tb = lft.theta_basis()  # (nth, nr, ncol) basis of Theta_a
    ncol = Tb.shape[2]
    import scipy.sparse as sp
    Lmap = sp.lil_matrix((N * ncol, npv * nth))
    for a in range(npv):
        Ea = Ebasis[:, a].reshape(N, N)
        EB = Ea @ lft.B0
        for b in range(nth):
            col = (EB @ Tb[b]).ravel()
            nzi = np.nonzero(col)[0]
            for r in nzi:
                Lmap[r, a * nth + b] = col[r]
    Lmap = Lmap.tocsr()
    Bil = cp.reshape(Lmap @ cp.reshape(W, (npv * nth,), order="C"), (N, ncol), order="C")
    Theta_a = sum(th[b] * Tb[b] for b in range(nth))
    gam = cp.Variable()
    nw, nz = lft.B0w.shape[1], lft.C0z.shape[0]
    APart = P @ lft.A0 + Bil @ lft.C0
    BPart = P @ lft.B0w + Bil @ lft.D0w
    Ccl = lft.C0z + lft.E0 @ Theta_a @ lft.C0
    Dcl = lft.D11 + lft.E0 @ Theta_a @ lft.D0w
    lmi = _sym(_bl([[APart + APart.T, BPart, Ccl.T], [BPart.T, -gam * np.eye(nw), Dcl.T],
                    [Ccl, Dcl, -gam * np.eye(nz)]]))
    tl, tu, pl_, pu = -theta_box, theta_box, -p_box, p_box
    TC = np.ones((npv, 1)) @ cp.reshape(th, (1, nth), order="C")
    PC = cp.reshape(pvec, (npv, 1), order="C") @ np.ones((1, nth))
    cons = [lmi << -margin * np.eye(lmi.shape[0]), P >> margin * np.eye(N),
            cp.abs(th) <= theta_box, cp.abs(pvec) <= p_box,
            W >= pl_ * TC + tl * PC - pl_ * tl, W >= pu * TC + tu * PC - pu * tu,
            W <= pu * TC + tl * PC - pu * tl, W <= pl_ * TC + tu * PC - pl_ * tu]
    if theta_free is not None:
        cons.append(th[~np.asarray(theta_free)] == 0)
    named = {"relaxed bounded-real LMI (3.21)": (lmi, "nsd")}
    prob = cp.Problem(cp.Minimize(gam), cons)
    _solve(prob, named, "relaxed LMI (3.21)", solver_opts)
    return float(gam.value)


# --------------------------------------------------------------------------- certified full-order bound
def _null(M: np.ndarray, tol: float = 1e-10) -> np.ndarray:
    """Orthonormal basis of the null space of M (columns)."""
    if M.shape[0] == 0:
        return np.eye(M.shape[1])
    u, s, vt = np.linalg.svd(M)
    r = int(np.sum(s > tol * max(1.0, s[0] if s.size else 0.0)))
    return vt[r:].T


def full_order_bound(plant: GeneralizedPlant, *, upper: float, rtol: float = 5e-3,
                     threshold: float = 1e-2, max_steps: int = 30,
                     solver_opts: dict | None = None) -> tuple[float, str]:
    """Lower bound on the full-order H-infinity optimum by bisection on gamma.

    At each level the elimination-lemma LMIs of Gahinet and Apkarian (1994) in
    ``(R, S)`` are solved for their largest margin ``t``::

        [N_R 0; 0 I]^T [[A R + R A^T, R C1^T, B1], [C1 R, -g I, D11], [B1^T, D11^T, -g I]] [N_R 0; 0 I] <= -t I
        [N_S 0; 0 I]^T [[A^T S + S A, S B1, C1^T], [B1^T S, -g I, D11^T], [C1, D11, -g I]] [N_S 0; 0 I] <= -t I
        [[R, I], [I, S]] >= 0,   t <= 1

    with ``N_R`` a basis of ker [B2^T, D12^T] and ``N_S`` of ker [C2, D21];
    some controller achieves ``||T|| < g`` iff ``t > 0`` is possible. No rank
    assumption on D12, D21 is needed. Near the optimum of a singular problem
    (optimum reached only with unbounded ``R, S``, i.e. infinite gain) the
    solver's ``t`` is unreliable in sign, so a level counts as refuted only
    when ``t < -threshold g`` with an accurate status: the bound is valid up
    to that margin, not a Farkas certificate.

    Parameters
    ----------
    plant : GeneralizedPlant
    upper : float
        An achievable level (e.g. a certified closed-loop norm).
    rtol : float
        Bracket width at which to stop (finer than ``threshold`` buys nothing).
    threshold : float
        Relative margin a level must miss by to count as refuted.

    Returns
    -------
    lower : float
        Largest refuted level (0 if none).
    status : str
    """
    pl = plant
    n = pl.n
    NR = _null(np.hstack([pl.B2.T, pl.D12.T]))
    NS = _null(np.hstack([pl.C2, pl.D21]))
    R = cp.Variable((n, n), symmetric=True)
    S = cp.Variable((n, n), symmetric=True)
    t = cp.Variable()
    g = cp.Parameter(nonneg=True)
    nw, nz = pl.nw, pl.nz
    TR = block_diag_np(NR, np.eye(nw))
    TS = block_diag_np(NS, np.eye(nz))
    MR = _bl([[pl.A @ R + R @ pl.A.T, R @ pl.C1.T, pl.B1], [pl.C1 @ R, -g * np.eye(nz), pl.D11],
              [pl.B1.T, pl.D11.T, -g * np.eye(nw)]])
    MS = _bl([[pl.A.T @ S + S @ pl.A, S @ pl.B1, pl.C1.T], [pl.B1.T @ S, -g * np.eye(nw), pl.D11.T],
              [pl.C1, pl.D11, -g * np.eye(nz)]])
    LR = _sym(TR.T @ MR @ TR)
    LS = _sym(TS.T @ MS @ TS)
    cons = [LR << -t * np.eye(LR.shape[0]), LS << -t * np.eye(LS.shape[0]),
            _sym(_bl([[R, np.eye(n)], [np.eye(n), S]])) >> 0, t <= 1]
    prob = cp.Problem(cp.Maximize(t), cons)
    opts = {"solver": cp.CLARABEL}
    opts.update(solver_opts or {})

    def refuted(level):
        g.value = level
        try:
            prob.solve(**opts)
        except cp.error.SolverError:
            return False
        return prob.status == cp.OPTIMAL and t.value is not None and t.value < -threshold * level

    lo, hi = 0.0, float(upper)
    d = float(np.linalg.norm(pl.D11, 2)) if pl.D11.size else 0.0
    steps = 0
    if d > 0 and d < hi:
        lo = d  # ||D11|| cannot be beaten when D12 or D21 annihilate it? only a heuristic start:
        lo = 0.0
    while hi - lo > rtol * hi and steps < max_steps:
        steps += 1
        mid = 0.5 * (lo + hi)
        if refuted(mid):
            lo = mid
        else:
            hi = mid
    return lo, f"{steps} levels, refuted when t < -{threshold:g} gamma"


def block_diag_np(*ms):
    from scipy.linalg import block_diag
    return block_diag(*ms)
