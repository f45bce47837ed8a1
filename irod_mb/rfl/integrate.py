"""A fixed-step, L-stable implicit integrator with exact discrete sensitivities.

Two-stage Radau IIA (order 3, stiffly accurate, L-stable) on a uniform grid.
The stage equations are solved by Newton's method to round-off (the Jacobian
is refreshed at every step), so that:

* stiff modes (a force loop at 1e7 rad/s, pressure dynamics beta / V) are
  damped without step-size limits, and
* the sensitivity S = dX/db is propagated by differentiating the discrete
  scheme itself (internal numerical differentiation): the stage equations
  are linear in S and solved exactly with the Jacobians at the stage points.
  This equals Radau IIA applied to the augmented equations
  S' = dF/dX S + dF/db, and it makes finite differences of two simulations
  on the same grid agree with S up to O(h_b^2), independently of the step.

Accuracy w.r.t. the continuous solution is controlled by the step size; the
callers demonstrate it by step halving.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from irod_mb.errors import NumericalError

__all__ = ["Trajectory", "simulate"]

_A = np.array([[5.0 / 12.0, -1.0 / 12.0], [3.0 / 4.0, 1.0 / 4.0]])
_C = np.array([1.0 / 3.0, 1.0])


@dataclass(frozen=True)
class Trajectory:
    """Simulation result on the grid ``t``.

    Attributes
    ----------
    t : ndarray, shape (N,)
        Time grid, s.
    X : ndarray, shape (N, n)
        States.
    S : ndarray or None, shape (N, n)
        Sensitivities dX/db (None if not requested).
    b : float
        Parameter value simulated.
    newton_iterations : int
        Total Newton iterations (a cost figure).
    """

    t: np.ndarray
    X: np.ndarray
    S: np.ndarray | None
    b: float
    newton_iterations: int


def simulate(model, t_end: float, h: float, X0: np.ndarray, b: float, *,
             sensitivity: bool = False, S0: np.ndarray | None = None,
             scale: np.ndarray | None = None, newton_tol: float = 1e-12,
             max_newton: int = 40) -> Trajectory:
    """Integrate X' = F(t, X, b) (and optionally S) on a uniform grid.

    Parameters
    ----------
    model : CompiledClosedLoop
        Provides ``rhs``, ``jac``, ``rhs_b``.
    t_end, h : float
        Final time and step, s; the grid is ``linspace(0, t_end, round(t_end/h)+1)``.
    X0 : ndarray, shape (n,)
        Initial state.
    b : float
        Plant parameter.
    sensitivity : bool
        Also integrate S = dX/db.
    S0 : ndarray, shape (n,), optional
        Initial sensitivity (default zero).
    scale : ndarray, shape (n,), optional
        Typical magnitudes of the states, for the Newton stopping test
        (default ``max(|X0|, 1)``).
    newton_tol : float
        Stop Newton when max |dZ / scale| < newton_tol (or when it stagnates
        at round-off).
    max_newton : int
        Newton iterations allowed per step before raising.

    Raises
    ------
    NumericalError
        Newton's method did not converge (the step is too large for the
        nonlinearity, or the state left the model's domain).
    """
    X0 = np.asarray(X0, float).reshape(-1)
    n = X0.size
    N = int(round(t_end / h))
    t = np.linspace(0.0, N * h, N + 1)
    h = t[1] - t[0]
    sc = np.maximum(np.abs(X0), 1.0) if scale is None else np.asarray(scale, float)
    X = np.empty((N + 1, n))
    X[0] = X0
    S = None
    if sensitivity:
        S = np.empty((N + 1, n))
        S[0] = np.zeros(n) if S0 is None else np.asarray(S0, float)
    I2n = np.eye(2 * n)
    sc2 = np.tile(sc, 2)
    iters = 0
    for k in range(N):
        tk, xk = t[k], X[k]
        Z, used = _stages(model, tk, xk, h, b, I2n, sc2, newton_tol, max_newton)
        iters += used
        X[k + 1] = xk + Z[n:]
        if sensitivity:
            S[k + 1] = _sensitivity_step(model, tk, xk, xk + Z[:n], X[k + 1], S[k], h, b, I2n)
    return Trajectory(t=t, X=X, S=S, b=float(b), newton_iterations=iters)


def _stages(model, tk, xk, h, b, I2n, sc2, newton_tol, max_newton):
    """Stage increments ``Z = (X_1 - x_k, X_2 - x_k)`` of one Radau IIA step by Newton.

    Simplified Newton (Jacobian at the step start, one LU) first, full Newton
    if it converges slowly. Returns ``(Z, iterations)``.
    """
    n = xk.size
    J = model.jac(tk, xk, b)
    M = I2n - h * np.kron(_A, J)
    lu = sla.lu_factor(M, check_finite=False)
    Z = np.zeros(2 * n)
    prev = np.inf
    full = False  # simplified Newton first, full Newton if it is slow
    for it in range(max_newton):
        x1, x2 = xk + Z[:n], xk + Z[n:]
        t1, t2 = tk + _C[0] * h, tk + _C[1] * h
        F1 = model.rhs(t1, x1, b)
        F2 = model.rhs(t2, x2, b)
        R = -Z + h * np.concatenate([_A[0, 0] * F1 + _A[0, 1] * F2,
                                     _A[1, 0] * F1 + _A[1, 1] * F2])
        if full:
            J1, J2 = model.jac(t1, x1, b), model.jac(t2, x2, b)
            Mf = I2n - h * np.block([[_A[0, 0] * J1, _A[0, 1] * J2],
                                     [_A[1, 0] * J1, _A[1, 1] * J2]])
            dZ = np.linalg.solve(Mf, R)
        else:
            dZ = sla.lu_solve(lu, R, check_finite=False)
        Z += dZ
        err = np.max(np.abs(dZ / sc2))
        if not np.isfinite(err):
            raise NumericalError(f"Newton diverged at t = {tk:.6g} s (non-finite state); "
                                 f"reduce the step h = {h:g} s or check the model's domain")
        if err < newton_tol or (it >= 2 and err >= 0.5 * prev and err < 1e3 * newton_tol):
            return Z, it + 1
        if not full and it >= 3 and err > 0.2 * prev:
            full = True
        prev = err
    raise NumericalError(f"Newton did not converge at t = {tk:.6g} s in {max_newton} "
                         f"iterations (last update {err:.2e}); reduce the step h = {h:g} s")


def _sensitivity_step(model, tk, xk, x1, x2, sk, h, b, I2n):
    """``S_{k+1}``: the exact derivative of the Radau step with respect to ``b``."""
    n = xk.size
    t1, t2 = tk + _C[0] * h, tk + _C[1] * h
    J1, J2 = model.jac(t1, x1, b), model.jac(t2, x2, b)
    P1, P2 = model.rhs_b(t1, x1, b), model.rhs_b(t2, x2, b)
    # dZ_i = h sum_j a_ij (J_j (S_k + dZ_j) + P_j), linear in dZ.
    Ms = I2n - h * np.block([[_A[0, 0] * J1, _A[0, 1] * J2],
                             [_A[1, 0] * J1, _A[1, 1] * J2]])
    g1, g2 = J1 @ sk + P1, J2 @ sk + P2
    rhs = h * np.concatenate([_A[0, 0] * g1 + _A[0, 1] * g2, _A[1, 0] * g1 + _A[1, 1] * g2])
    dS = np.linalg.solve(Ms, rhs)
    return sk + dS[n:]
