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
import scipy.sparse as sp

from irod_mb.control.plant import GeneralizedPlant
from irod_mb.control.synthesis.elimination import _Elimination
from irod_mb.control.synthesis.lmi import solve_named
from irod_mb.control.synthesis.objective import HINF
from irod_mb.errors import InputError

_EliminationLMIs = _Elimination  # the old name (tests)

__all__ = ["full_order_bound", "relaxed_lower_bound"]


def _bisect(lm: _Elimination, sides: str, upper: float, rtol: float, max_steps: int) -> tuple[float, float, int]:
    """Bisection on gamma, a level refuted only by a checked certificate; (largest refuted, lowest not, levels)."""
    lo, hi, steps = 0.0, float(upper), 0
    level = hi * (1 - 2 * rtol)  # a tight upper bound (a certified design) is the common case: try there first
    while steps < max_steps:
        steps += 1
        if lm.refuted(level, sides=sides):
            lo = level
        else:
            hi = level
        if lo == 0.0 and hi < upper * 2e-3:
            break  # not refuted at upper * 1e-3: nothing to bound
        if lo > 0 and hi - lo <= rtol * hi:
            break
        level = hi * 1e-3 if lo == 0.0 else (np.sqrt(lo * hi) if hi > 4 * lo else 0.5 * (lo + hi))
    return lo, hi, steps


def full_order_bound(plant: GeneralizedPlant, *, upper: float, rtol: float = 1e-3, max_steps: int = 30,
                     solver_opts: dict | None = None, objective=HINF) -> tuple[float, str]:
    """Lower bound on the full-order H-infinity optimum by bisection on gamma, from checked certificates.

    At each level ``g`` the elimination-lemma LMIs (Gahinet and Apkarian 1994, see
    :mod:`~irod_mb.control.synthesis.elimination`) are solved for their largest margin ``t``; the
    bisection follows the sign of ``t``, and a level counts as *refuted* only when the solver's
    duals, rebuilt and corrected in numpy, pass the Farkas check of
    :meth:`~irod_mb.control.synthesis.elimination._Elimination.certificate` (whatever the solver's
    status or accuracy). The bound is the largest refuted level: valid for every controller of
    every order. Sides whose dual cone has no strictly positive point (recession directions of
    ``R`` or ``S``, e.g. stable invariant zeros) cannot be certified in floating point; they are
    left out (a one-sided, full-information or full-control, certificate), so the bound is tight
    (within ``rtol`` of the bracket) only where the binding LMI has a corrector.

    Parameters
    ----------
    plant : GeneralizedPlant
    upper : float
        An achievable level (e.g. a certified closed-loop norm).
    rtol : float
        Relative bracket width at which to stop.
    max_steps : int
        Most levels tried per bisection.
    solver_opts : dict, optional
        Extra cvxpy ``solve`` options.
    objective : Objective
        Only the H-infinity (bounded-real) objective is supported here.

    Returns
    -------
    lower : float
        Largest refuted level (0 if none).
    status : str
        Levels tried, sides used, the bracket.
    """
    if objective is not HINF:
        raise InputError("full_order_bound: only the H-infinity objective has an elimination certificate")
    lm = _Elimination(plant, solver_opts)
    usable = [s for s in ("R", "S") if getattr(lm, s).find_corrector(lm.opts)[1] > 0]
    modes = ["RS"] if len(usable) == 2 else usable
    if not modes or not np.isfinite(upper) or not upper > 0:
        return 0.0, "no certificate possible: neither LMI has a strictly positive dual point (recession directions)"
    best, notes = 0.0, []
    for sides in modes:
        lb, hi, steps = _bisect(lm, sides, upper, rtol, max_steps)
        notes.append(f"{sides}: {steps} levels, refuted {lb:.6g}, not refuted {hi:.6g}")
        best = max(best, lb)
    return best, "; ".join(notes)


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
