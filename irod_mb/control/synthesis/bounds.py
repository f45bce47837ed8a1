"""Lower bounds on the optimal gamma: certified full-order bound, relaxed LMI (3.21) with a certifying P.

* :func:`full_order_bound` -- bisection on gamma over the elimination-lemma
  LMIs (Gahinet and Apkarian 1994); a level is refuted only by a dual
  (Farkas) certificate that passes a numerical check, so the bound is valid
  for every controller of every order whatever the solver's accuracy.
* :func:`relaxed_lower_bound` -- eq. (3.21): the BMI with every product
  ``p_i theta_j`` replaced by a variable in its McCormick envelope over a
  box; a lower bound for controllers and Lyapunov matrices in that box only.
"""

from __future__ import annotations

import cvxpy as cp
import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
from scipy.linalg import block_diag

from irod_mb.control.plant import GeneralizedPlant
from irod_mb.control.synthesis.lmi import solve_named
from irod_mb.control.synthesis.objective import HINF

__all__ = ["full_order_bound", "relaxed_lower_bound"]


def _null(M: np.ndarray, tol: float = 1e-10) -> np.ndarray:
    """Orthonormal basis of the null space of M (columns)."""
    if M.shape[0] == 0:
        return np.eye(M.shape[1])
    u, s, vt = np.linalg.svd(M)
    r = int(np.sum(s > tol * max(1.0, s[0] if s.size else 0.0)))
    return vt[r:].T


def _psd(M):
    M = 0.5 * (M + M.T)
    w, V = np.linalg.eigh(M)
    return (V * np.maximum(w, 0.0)) @ V.T


class _EliminationLMIs:
    """The elimination-lemma LMIs of one plant at a parameter level, and their dual check.

    The check accepts ``W`` with eigenvalues down to ``-psd_tol`` times its
    largest and requires ``c`` above ``margin`` times the size of its terms
    (the certificate "checks out numerically").
    """

    psd_tol = 0.0
    margin = 1e-6

    def __init__(self, pl: GeneralizedPlant, objective):
        n = pl.n
        if n:  # a diagonal state scaling changes no closed-loop norm and conditions the LMIs
            _, (sc, _) = sla.matrix_balance(pl.A, permute=False, separate=True)
            pl = pl.replace(A=pl.A * sc[None, :] / sc[:, None], B1=pl.B1 / sc[:, None], B2=pl.B2 / sc[:, None],
                            C1=pl.C1 * sc[None, :], C2=pl.C2 * sc[None, :])
        self.pl = pl
        NR = _null(np.hstack([pl.B2.T, pl.D12.T]))
        NS = _null(np.hstack([pl.C2, pl.D21]))
        self.TR, self.TS = block_diag(NR, np.eye(pl.nw)), block_diag(NS, np.eye(pl.nz))
        self.R = cp.Variable((n, n), symmetric=True)
        self.S = cp.Variable((n, n), symmetric=True)
        self.t = cp.Variable()
        self.g = cp.Parameter(nonneg=True)
        # dual form: block(A R, R C1^T, B1^T, D11^T) = [[AR + RA^T, R C1^T, B1], [C1 R, -g, D11], [B1^T, D11^T, -g]]
        MR = objective.lmi_block(pl.A @ self.R, self.R @ pl.C1.T, pl.B1.T, pl.D11.T, self.g)
        MS = objective.lmi_block(self.S @ pl.A, self.S @ pl.B1, pl.C1, pl.D11, self.g)
        LR, LS = self.TR.T @ MR @ self.TR, self.TS.T @ MS @ self.TS
        LR, LS = 0.5 * (LR + LR.T), 0.5 * (LS + LS.T)
        self.cR = LR << -self.t * np.eye(LR.shape[0])
        self.cS = LS << -self.t * np.eye(LS.shape[0])
        self.cW = cp.bmat([[self.R, np.eye(n)], [np.eye(n), self.S]]) >> 0
        self.prob = cp.Problem(cp.Maximize(self.t), [self.cR, self.cS, self.cW, self.t <= 1])
        self.strict0 = [LR << 0, LS << 0, cp.bmat([[self.R, np.eye(n)], [np.eye(n), self.S]]) >> 0]
        self.feas = None

    def constants(self, g):
        """The parts of the two LMIs that do not depend on (R, S) at level g."""
        pl, nz, nw = self.pl, self.pl.nz, self.pl.nw
        n = pl.n
        MR0 = np.block([[np.zeros((n, n)), np.zeros((n, nz)), pl.B1], [np.zeros((nz, n)), -g * np.eye(nz), pl.D11],
                        [pl.B1.T, pl.D11.T, -g * np.eye(nw)]])
        MS0 = np.block([[np.zeros((n, n)), np.zeros((n, nw)), pl.C1.T], [np.zeros((nw, n)), -g * np.eye(nw),
                        pl.D11.T], [pl.C1, pl.D11, -g * np.eye(nz)]])
        return self.TR.T @ MR0 @ self.TR, self.TS.T @ MS0 @ self.TS

    def certificate(self, g, ZR, ZS, W12) -> bool:
        """Check a Farkas certificate that no (R, S) satisfies the strict LMIs at level g.

        With ``ZR, ZS >= 0`` (not both 0), ``W11 = Phi_R*(ZR)``, ``W22 = Phi_S*(ZS)`` (the
        adjoints of the (R, S)-linear parts, so those parts cancel exactly) and
        ``W = [[W11, W12], [W12^T, W22]] >= 0`` (``W12`` the solver's, shrunk if
        needed), any strictly feasible point would give
        ``0 > <ZR, LR> + <ZS, LS> - <W, [[R, I], [I, S]]> = <ZR, LR0> + <ZS, LS0> - 2 tr W12``;
        so ``c = <ZR, LR0> + <ZS, LS0> - 2 tr W12 >= 0`` refutes the level.
        """
        pl, n = self.pl, self.pl.n
        ZR, ZS = _psd(ZR), _psd(ZS)
        scale = np.trace(ZR) + np.trace(ZS)
        if not scale > 0:
            return False
        ZR, ZS, W12 = ZR / scale, ZS / scale, W12 / scale
        YR, YS = self.TR @ ZR @ self.TR.T, self.TS @ ZS @ self.TS.T
        Y11, Y12 = YR[:n, :n], YR[:n, n:n + pl.nz]
        W11 = pl.A.T @ Y11 + Y11 @ pl.A + Y12 @ pl.C1 + pl.C1.T @ Y12.T
        V11, V12 = YS[:n, :n], YS[:n, n:n + pl.nw]
        W22 = pl.A @ V11 + V11 @ pl.A.T + V12 @ pl.B1.T + pl.B1 @ V12.T
        LR0, LS0 = self.constants(g)
        for shrink in (1.0, 0.999, 0.99, 0.9, 0.5):
            W = np.block([[W11, shrink * W12], [shrink * W12.T, W22]])
            ev = np.linalg.eigvalsh(0.5 * (W + W.T))
            if ev[0] >= -self.psd_tol * max(ev[-1], 1e-300):
                c = np.sum(ZR * LR0) + np.sum(ZS * LS0) - 2 * shrink * np.trace(W12)
                size = np.abs(ZR * LR0).sum() + np.abs(ZS * LS0).sum() + 2 * np.abs(W12).sum() + 1e-300
                return bool(c > self.margin * size)
        return False

    def infeasible(self, level, opts) -> bool:
        """The solver proves the non-strict LMIs (t = 0) infeasible (status ``infeasible``)."""
        if self.feas is None:
            self.feas = cp.Problem(cp.Minimize(0), [c for c in self.strict0])
        self.g.value = level
        try:
            self.feas.solve(**opts)
        except cp.error.SolverError:
            return False
        return self.feas.status == cp.INFEASIBLE

    def refuted(self, level, opts) -> bool:
        if self.infeasible(level, opts):
            return True
        self.g.value = level
        try:
            self.prob.solve(**opts)
        except cp.error.SolverError:
            return False
        if self.prob.status not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) or self.t.value is None or self.t.value >= 0:
            return False
        ZR, ZS, Wd = self.cR.dual_value, self.cS.dual_value, self.cW.dual_value
        if ZR is None or ZS is None or Wd is None:
            return False
        n = self.pl.n
        return self.certificate(level, np.asarray(ZR), np.asarray(ZS), np.asarray(Wd)[:n, n:])


def full_order_bound(plant: GeneralizedPlant, *, upper: float, rtol: float = 1e-3, max_steps: int = 30,
                     solver_opts: dict | None = None, objective=HINF) -> tuple[float, str]:
    """Lower bound on the full-order H-infinity optimum by bisection on gamma, from checked certificates.

    At each level ``g`` the elimination-lemma LMIs (Gahinet and Apkarian 1994)::

        [N_R 0; 0 I]^T [[A R + R A^T, R C1^T, B1], [C1 R, -g I, D11], [B1^T, D11^T, -g I]] [N_R 0; 0 I] <= -t I
        [N_S 0; 0 I]^T [[A^T S + S A, S B1, C1^T], [B1^T S, -g I, D11^T], [C1, D11, -g I]] [N_S 0; 0 I] <= -t I
        [[R, I], [I, S]] >= 0,   t <= 1

    are solved for their largest margin ``t`` (``N_R`` a basis of ker [B2^T, D12^T],
    ``N_S`` of ker [C2, D21]; some controller of some order reaches ``||T|| < g``
    iff ``t > 0`` is possible). A level counts as refuted only when ``t < 0``
    *and* the solver's dual variables, rebuilt so the (R, S) terms cancel
    exactly, form a Farkas certificate that passes a numerical check
    (:meth:`_EliminationLMIs.certificate`); otherwise it is not refuted. So
    the bound holds for every controller, whatever the solver's accuracy.

    Parameters
    ----------
    plant : GeneralizedPlant
    upper : float
        An achievable level (e.g. a certified closed-loop norm).
    rtol : float
        Relative bracket width at which to stop.
    max_steps : int
        Most levels tried.
    solver_opts : dict, optional
        Extra cvxpy ``solve`` options.
    objective : Objective
        Builds the LMI blocks.

    Returns
    -------
    lower : float
        Largest refuted level (0 if none).
    status : str
    """
    lmis = _EliminationLMIs(plant, objective)
    opts = {"solver": cp.CLARABEL}
    opts.update(solver_opts or {})
    hi, steps, proven = float(upper), 0, 0
    lo = 0.0
    for trial in (hi * (1 - 2 * rtol), hi * 1e-3):  # tight upper first; nothing refuted at 1e-3 -> none
        steps += 1
        if lmis.refuted(trial, opts):
            lo, proven = trial, proven + 1
            break
        hi = min(hi, trial) if trial > hi * 1e-2 else hi
    if lo == 0.0:
        return 0.0, f"{steps} levels, none refuted by a checked certificate"
    while hi - lo > rtol * hi and steps < max_steps:
        steps += 1
        mid = np.sqrt(lo * hi) if hi > 4 * lo else 0.5 * (lo + hi)
        if lmis.refuted(mid, opts):
            lo, proven = mid, proven + 1
        else:
            hi = mid
    return lo, (f"{steps} levels, {proven} refuted by a checked dual certificate; bracket [{lo:.6g}, {hi:.6g}]")


def _lifted_map(lft, Ebasis, Tb, npv, nth):
    """Sparse map of the lifted products ``w_ab`` to the entries of ``P B0 Theta_a``."""
    N, ncol = lft.N, Tb.shape[2]
    Lmap = sp.lil_matrix((N * ncol, npv * nth))
    for a in range(npv):
        EB = Ebasis[:, a].reshape(N, N) @ lft.B0
        for b in range(nth):
            col = (EB @ Tb[b]).ravel()
            for r in np.nonzero(col)[0]:
                Lmap[r, a * nth + b] = col[r]
    return Lmap.tocsr()


def relaxed_lower_bound(lft, theta_box: float, p_box: float, *, theta_free=None,
                        max_products: int = 20000, margin: float = 1e-8,
                        solver_opts: dict | None = None, objective=HINF) -> float | None:
    """Relaxed LMI lower bound (eq. 3.21) of the bounded-real BMI over a box.

    Every product ``p_a theta_b`` of a Lyapunov entry and a controller entry
    in ``P B0 Theta`` is replaced by a variable ``w_ab`` constrained to the
    McCormick envelope of the box ``|theta_b| <= theta_box``,
    ``|p_a| <= p_box``. The minimal gamma of the relaxed LMI is a lower
    bound on the BMI's gamma for every controller and Lyapunov matrix in the
    box (only meaningful when the box holds a certifying P of the design).

    Parameters
    ----------
    lft : irod_mb.control.synthesis.bmi.LFTModel
        The closed-loop structure (one model).
    theta_box, p_box : float
        Box half-widths.
    theta_free : bool array, optional
        Entries of theta that may change (others are 0).
    max_products : int
        Refuse (return ``None``) when the number of lifted products exceeds it.
    margin : float
        Strictness margin.
    solver_opts : dict, optional
    objective : Objective

    Returns
    -------
    float or None
        The bound, or ``None`` if the problem is too large.
    """
    N, nth = lft.N, lft.n_theta
    iu = np.triu_indices(N)
    npv = len(iu[0])
    if npv * nth > max_products:
        return None
    pvec, th, W = cp.Variable(npv), cp.Variable(nth), cp.Variable((npv, nth))
    Ebasis = np.zeros((N * N, npv))
    for a, (i, j) in enumerate(zip(*iu)):
        Ebasis[i * N + j, a] = 1.0
        Ebasis[j * N + i, a] = 1.0
    P = cp.reshape(Ebasis @ pvec, (N, N), order="C")
    Tb = lft.theta_basis()  # (nth, nr, ncol) basis of Theta_a
    Lmap = _lifted_map(lft, Ebasis, Tb, npv, nth)
    Bil = cp.reshape(Lmap @ cp.reshape(W, (npv * nth,), order="C"), (N, Tb.shape[2]), order="C")
    Theta_a = sum(th[b] * Tb[b] for b in range(nth))
    gam = cp.Variable()
    lmi = objective.lmi_block(P @ lft.A0 + Bil @ lft.C0, P @ lft.B0w + Bil @ lft.D0w,
                              lft.C0z + lft.E0 @ Theta_a @ lft.C0, lft.D11 + lft.E0 @ Theta_a @ lft.D0w, gam)
    tl, tu, pl_, pu = -theta_box, theta_box, -p_box, p_box
    TC = np.ones((npv, 1)) @ cp.reshape(th, (1, nth), order="C")
    PC = cp.reshape(pvec, (npv, 1), order="C") @ np.ones((1, nth))
    cons = [lmi << -margin * np.eye(lmi.shape[0]), P >> margin * np.eye(N),
            cp.abs(th) <= theta_box, cp.abs(pvec) <= p_box,
            W >= pl_ * TC + tl * PC - pl_ * tl, W >= pu * TC + tu * PC - pu * tu,
            W <= pu * TC + tl * PC - pu * tl, W <= pl_ * TC + tu * PC - pl_ * tu]
    if theta_free is not None:
        cons.append(th[~np.asarray(theta_free)] == 0)
    prob = cp.Problem(cp.Minimize(gam), cons)
    solve_named(prob, {"relaxed bounded-real LMI (3.21)": (lmi, "nsd")}, "relaxed LMI (3.21)", solver_opts)
    return float(gam.value)
