"""A lower bound on the full-order H-infinity optimum from the Riccati (DGKF) existence test.

Where the standard assumptions hold -- ``(A, B2)`` stabilizable and ``(C2, A)``
detectable, ``D12`` of full column rank, ``D21`` of full row rank, and no
invariant zeros of ``(A, B2, C1, D12)`` or ``(A, B1, C2, D21)`` on the
imaginary axis -- a controller with ``||T_zw|| < g`` exists iff (Glover and
Doyle 1988; Zhou, Doyle and Glover, *Robust and Optimal Control*, Thm 17.1),
in the coordinates where ``D12 = [0; I]`` and ``D21 = [0, I]``:

(i)   ``g > max(smax([D1111, D1112]), smax([D1111; D1121]))``;
(ii)  the Hamiltonian ``H`` has a stabilizing Riccati solution ``X >= 0``;
(iii) the Hamiltonian ``J`` has a stabilizing Riccati solution ``Y >= 0``;
(iv)  ``rho(X Y) < g^2``.

Where only one side's assumptions hold (``D21`` rank deficient: no noise on
a measurement, common in COMPleib and in sensitivity-augmented plants; or
``D12``), the test is that of the full-information problem (the controller
sees ``x`` and ``w``; conditions (i) on ``[D1111, D1112]`` and (ii)), or of
the full-control problem (its dual, (i) on ``[D1111; D1121]`` and (iii)).
Output feedback is a special case of both, so their optimum is a valid lower
bound; it is tight where measuring the state would not help (e.g. the
disturbance-free part of the state is measured), loose elsewhere.

A level counts as *refuted* only when one condition fails with a margin
that covers the computed solutions' error: ``X`` comes from the ordered
Schur form of ``H``, its error is estimated from the residual through the
closed-loop Lyapunov operator (the first-order error of a Riccati
solution) and multiplied by :data:`SAFETY`; (ii) is refuted by
``lambda_min(X) < -e_X``, (iv) by ``rho((X - e_X I)(Y - e_Y I)) >= g^2 (1 +
1e-8)`` with ``X - e_X I > 0`` (``rho`` is monotone in the Loewner order
of positive semidefinite factors). A level where ``H`` or ``J`` has
eigenvalues near the imaginary axis, or where the error estimate is not
small, is *not* refuted (a conservative answer). The bisection's answer is
then checked once more: the achievable level it started from must not be
refuted, else no bound is returned.
"""

from __future__ import annotations

import warnings

import numpy as np
import scipy.linalg as sla

from irod_mb.control.plant import GeneralizedPlant

__all__ = ["RiccatiTest", "riccati_bound", "stabilizing_solution"]

#: Factor on the first-order error estimate of the Riccati solutions.
SAFETY = 100.0
_AXIS = 1e-7      # eigenvalue or zero within this (relative) distance of the imaginary axis
_RANK = 1e-9      # relative singular-value floor of the rank assumptions


def _normalized(pl: GeneralizedPlant, sides: str = "XY"):
    """``(A, B1, B2, C1, C2, D11)`` in coordinates with ``D12 = [0; I]`` (side ``X``), ``D21 = [0, I]`` (``Y``).

    Orthogonal changes of ``z`` and ``w`` (norm preserving) and invertible ones of ``u`` and ``y``
    (absorbed by the controller); ``D22`` does not change which levels are reachable. A side left
    out keeps its original coordinates (its ``D`` block may be rank deficient).
    """
    nu, ny = pl.nu, pl.ny
    Uz, Tu = np.eye(pl.nz), np.eye(nu)
    Tw, Ty = np.eye(pl.nw), np.eye(ny)
    if "X" in sides:
        U, s, Vt = np.linalg.svd(pl.D12)
        Uz = np.vstack([U[:, nu:].T, U[:, :nu].T])           # z~ = Uz z
        Tu = Vt.T / s                                         # u = Tu u~
    if "Y" in sides:
        P, sy, Qt = np.linalg.svd(pl.D21)
        Tw = np.hstack([Qt.T[:, ny:], Qt.T[:, :ny]])          # w = Tw w~
        Ty = (P / sy).T                                       # y~ = Ty y
    return pl.A, pl.B1 @ Tw, pl.B2 @ Tu, Uz @ pl.C1, Ty @ pl.C2, Uz @ pl.D11 @ Tw


def _side_fails(pl: GeneralizedPlant, side: str) -> str:
    """Why the assumptions of Riccati side ``"X"`` (``D12``, ``(A, B2)``, zeros of ``(A, B2, C1, D12)``)
    or ``"Y"`` (``D21``, ``(C2, A)``, zeros of ``(A, B1, C2, D21)``) fail; empty when they hold."""
    x = side == "X"
    if (pl.nu if x else pl.ny) == 0:
        return "no control input" if x else "no measurement"
    name, M, k = ("D12", pl.D12, pl.nu) if x else ("D21", pl.D21, pl.ny)
    s = np.linalg.svd(M, compute_uv=False)
    if len(s) < k or s[-1] <= _RANK * max(1.0, s[0]):
        return f"{name} is not of full rank"
    if x and _unobservable_mode(pl.A.T, pl.B2.T, stable=False):
        return "(A, B2) not stabilizable"
    if not x and _unobservable_mode(pl.A, pl.C2, stable=False):
        return "(C2, A) not detectable"
    A, B1, B2, C1, C2, D11 = _normalized(pl, side)
    nr, nc = pl.nz - pl.nu, pl.nw - pl.ny
    if x and _unobservable_mode(A - B2 @ C1[nr:], C1[:nr], stable=True):
        return "(A, B2, C1, D12) has an invariant zero on the imaginary axis"
    if not x and _unobservable_mode((A - B1[:, nc:] @ C2).T, B1[:, :nc].T, stable=True):
        return "(A, B1, C2, D21) has an invariant zero on the imaginary axis"
    return ""


def _unobservable_mode(A: np.ndarray, C: np.ndarray, stable: bool) -> bool:
    """Whether a mode of ``A`` on the imaginary axis (within :data:`_AXIS`), or also right of it when
    ``not stable``, is unobservable through ``C`` (PBH test, relative floor 1e-7)."""
    scale = max(1.0, np.linalg.norm(A, 2))
    for lam in np.linalg.eigvals(A):
        tol = _AXIS * max(1.0, abs(lam))
        if abs(lam.real) <= tol or (not stable and lam.real > 0):
            M = np.vstack([A - lam * np.eye(len(A)), C]) if C.size else A - lam * np.eye(len(A))
            if np.linalg.svd(M, compute_uv=False)[-1] <= 1e-7 * scale:
                return True
    return False


def _ric(A, M, Q):
    """The stabilizing solution of ``A^T X + X A + X M X + Q = 0`` with its error estimate, or None,
    and the frequencies of the Hamiltonian's eigenvalues near the imaginary axis (:func:`_near_axis`)."""
    H = np.block([[A, M], [-Q, -A.T]])
    ev = np.linalg.eigvals(H)
    near = _near_axis(ev)
    if np.min(np.abs(ev.real)) <= _AXIS * max(np.linalg.norm(H, 1), 1.0):
        return None, near
    return _stable_solution(A, M, Q, H), near


def stabilizing_solution(A: np.ndarray, M: np.ndarray, Q: np.ndarray):
    """The stabilizing solution of ``A^T X + X A + X M X + Q = 0`` from the ordered Schur form.

    Unlike :func:`scipy.linalg.solve_continuous_are` it does not refuse a Hamiltonian with
    eigenvalues close to (but off) the imaginary axis, e.g. from a slow weight pole; callers check
    what they use the solution for.

    Parameters
    ----------
    A, M, Q : ndarray, shape (n, n)
        ``M`` and ``Q`` symmetric.

    Returns
    -------
    tuple or None
        ``(X, e_X)``: ``X`` (symmetric) and its first-order error estimate times :data:`SAFETY`
        (2-norm); None when no stabilizing solution was found.
    """
    return _stable_solution(A, M, Q, np.block([[A, M], [-Q, -A.T]]))


def _stable_solution(A, M, Q, H):
    """``X`` from the ordered Schur form of ``H`` and its first-order error (x :data:`SAFETY`), or None."""
    n = len(A)
    try:
        _, Z, k = sla.schur(H, output="real", sort="lhp")
    except (np.linalg.LinAlgError, sla.LinAlgError, ValueError):   # eigenvalues could not be ordered
        return None
    if k != n:
        return None
    Z1, Z2 = Z[:n, :n], Z[n:, :n]
    if np.linalg.cond(Z1) > 1e10:
        return None
    X = np.linalg.solve(Z1.T, Z2.T).T
    X = 0.5 * (X + X.T)
    Res = A.T @ X + X @ A + X @ M @ X + Q
    Ac = A + M @ X
    if np.max(np.linalg.eigvals(Ac).real) >= 0:
        return None
    with warnings.catch_warnings():
        warnings.simplefilter("error")         # an ill-posed Lyapunov equation: no error estimate
        try:
            dX = sla.solve_continuous_lyapunov(Ac.T, -Res)
        except (RuntimeWarning, np.linalg.LinAlgError, sla.LinAlgError):
            return None
    err = SAFETY * (np.linalg.norm(dX, 2) + n * np.finfo(float).eps * np.linalg.norm(X, 2))
    return X, err


class RiccatiTest:
    """The DGKF existence test of a plant at any level, with checked refutations.

    Where ``D21`` is rank deficient (no noise on a measurement) but the ``X`` side's assumptions
    hold, the test is that of the *full-information* problem (the controller sees ``x`` and
    ``w``: conditions (i) on ``[D1111, D1112]`` and (ii)); where ``D12`` is, that of the
    *full-control* problem (its dual: (i) on ``[D1111; D1121]`` and (iii)). Every output-feedback
    controller is a full-information (full-control) one, so a level refuted there is refuted for
    output feedback too: a valid, if looser, bound.

    Parameters
    ----------
    plant : GeneralizedPlant
        The plant; see :attr:`applies` and :attr:`sides` for what the test can decide.

    Attributes
    ----------
    applies : str
        Empty when the assumptions of the output-feedback test hold, else the reason it does not apply.
    sides : str
        ``"XY"`` (output feedback), ``"X"`` (full information), ``"Y"`` (full control) or ``""``
        (nothing applies).
    problem : str
        The problem tested: ``"output feedback"``, ``"full information"``, ``"full control"`` or ``""``.
    d_bound : float
        The level below which condition (i) fails (the Parrott bound at infinite frequency).
    """

    def __init__(self, plant: GeneralizedPlant):
        fails = {side: _side_fails(plant, side) for side in "XY"}       # each side's assumptions, once
        self.sides = "".join(side for side in "XY" if not fails[side])     # "XY", "X", "Y" or ""
        self.applies = "; ".join(r for r in fails.values() if r) if not self.sides else fails["X"] or fails["Y"]
        self.problem = {"XY": "output feedback", "X": "full information", "Y": "full control", "": ""}[self.sides]
        if not self.sides:
            self.d_bound = 0.0
            return
        A, B1, B2, C1, C2, D11 = _normalized(plant, self.sides)
        self.mats = (A, B1, B2, C1, C2, D11)
        nr, nc = plant.nz - plant.nu, plant.nw - plant.ny
        tops = ([D11[:nr, :]] if "X" in self.sides else []) + ([D11[:, :nc]] if "Y" in self.sides else [])
        self.d_bound = max((np.linalg.norm(M, 2) for M in tops if M.size), default=0.0)

    def _solutions(self, g: float):
        """``[(X, e_X) or None, near-axis frequencies]`` for ``H``, then the same for ``J``, at ``g``
        (``(None, [])`` for a side the test does not use)."""
        A, B1, B2, C1, C2, D11 = self.mats
        nz, nw, nu, ny = C1.shape[0], B1.shape[1], B2.shape[1], C2.shape[0]
        out = [(None, np.zeros(0)), (None, np.zeros(0))]
        if "X" in self.sides:
            D1 = np.hstack([D11, np.vstack([np.zeros((nz - nu, nu)), np.eye(nu)])])
            B = np.hstack([B1, B2])
            Ri = np.linalg.inv(D1.T @ D1 - sla.block_diag(g * g * np.eye(nw), np.zeros((nu, nu))))
            out[0] = _ric(A - B @ Ri @ D1.T @ C1, -B @ Ri @ B.T, C1.T @ C1 - C1.T @ D1 @ Ri @ D1.T @ C1)
        if "Y" in self.sides:
            Dc = np.vstack([D11, np.hstack([np.zeros((ny, nw - ny)), np.eye(ny)])])
            C = np.vstack([C1, C2])
            Rti = np.linalg.inv(Dc @ Dc.T - sla.block_diag(g * g * np.eye(nz), np.zeros((ny, ny))))
            out[1] = _ric(A.T - C.T @ Rti @ Dc @ B1.T, -C.T @ Rti @ C, B1 @ B1.T - B1 @ Dc.T @ Rti @ Dc @ B1.T)
        return out

    @staticmethod
    def _riccati_fails(g: float, sx, sy) -> bool:
        """True when a Riccati solution is not >= 0, or (iv) fails, beyond the error estimates."""
        for s in (sx, sy):
            if s is not None and np.linalg.eigvalsh(s[0])[0] < -s[1]:
                return True                        # (ii) or (iii): the solution is not >= 0
        if sx is None or sy is None:
            return False
        (X, ex), (Y, ey) = sx, sy
        X1, Y1 = X - ex * np.eye(len(X)), Y - ey * np.eye(len(Y))
        for F, M in ((Y1, X1), (X1, Y1)):
            if np.linalg.eigvalsh(F)[0] > 0:
                L = np.linalg.cholesky(F)
                return bool(np.linalg.eigvalsh(L.T @ M @ L)[-1] >= g * g * (1.0 + 1e-8))
        return _rho_from_vector(X, ex, Y, ey) >= g * g * (1.0 + 1e-8)

    def _axis_crossing(self, g: float, near_axis) -> bool:
        """True when the Popov function of ``H`` or of ``J`` changes inertia along the frequency axis.

        ``Phi(jw) = G(jw)^* G(jw) - diag(g^2 I, 0)`` with ``G = [C1 (sI - A)^-1 B1 + D11, ...]`` (and
        its dual for ``J``) tends to ``R`` as ``w -> inf``; an inertia at a finite ``w`` other than
        ``R``'s, each eigenvalue clear of zero by more than its rounding bound, means an eigenvalue of
        ``Phi`` crossed zero in between: ``H`` (or ``J``) has an eigenvalue on the imaginary axis and
        no stabilizing Riccati solution exists, so (ii) (or (iii)) fails. ``near_axis``: per side, the
        frequencies of the Hamiltonian's eigenvalues near the axis (checked besides the grid).
        """
        A, B1, B2, C1, C2, D11 = self.mats
        nz, nw, nu, ny = C1.shape[0], B1.shape[1], B2.shape[1], C2.shape[0]
        if "X" in self.sides:
            D12 = np.vstack([np.zeros((nz - nu, nu)), np.eye(nu)])
            if _inertia_changes(A, np.hstack([B1, B2]), C1, np.hstack([D11, D12]), nw, g, False, near_axis[0]):
                return True
        if "Y" in self.sides:
            D21 = np.hstack([np.zeros((ny, nw - ny)), np.eye(ny)])
            if _inertia_changes(A, B1, np.vstack([C1, C2]), np.vstack([D11, D21]), nz, g, True, near_axis[1]):
                return True
        return False

    def refuted(self, g: float) -> bool:
        """True when no controller of any order reaches ``||T_zw|| < g`` (checked, see the module).

        Parameters
        ----------
        g : float
            The level.

        Returns
        -------
        bool
            True only for a refutation whose margin exceeds the error estimate; False means
            "reachable or not decided".
        """
        if not self.sides:
            return False
        if g <= self.d_bound * (1.0 - 1e-12):
            return True                                # (i) fails
        if g <= self.d_bound * (1.0 + 1e-9):
            return False                               # too close to decide (R nearly singular)
        (sx, fx), (sy, fy) = self._solutions(g)
        return self._riccati_fails(g, sx, sy) or self._axis_crossing(g, (fx, fy))


def _inertia(M: np.ndarray, tol: float):
    w = np.linalg.eigvalsh(M)
    if np.min(np.abs(w)) <= tol:
        return None
    return int(np.sum(w > 0))


def _rho_from_vector(X, ex, Y, ey) -> float:
    """A lower bound on ``rho(X Y)`` for every ``X, Y >= 0`` within ``ex, ey`` (2-norm) of the given ones.

    ``rho(X Y) = max_v (v^T X Y X v) / (v^T X v)`` (the Rayleigh quotient of ``X^(1/2) Y X^(1/2)``);
    ``v`` is the computed top eigenvector of ``Y X``, and the quotient is bounded below over the
    perturbations (``X`` may be singular, where the Cholesky route does not apply).
    """
    w, V = np.linalg.eig(Y @ X)
    v = np.real(V[:, np.argmax(np.abs(w))])
    v = v / np.linalg.norm(v)
    a = X @ v
    na, d, ny = np.linalg.norm(a), ex, np.linalg.norm(Y, 2)
    num = a @ Y @ a - (2 * d * ny * na + d * d * ny + ey * (na + d) ** 2)
    den = v @ X @ v + ex
    return float(num / den) if den > 0 and num > 0 else 0.0


def _near_axis(ev: np.ndarray) -> np.ndarray:
    """Frequencies (rad/s) of the eigenvalues ``ev`` near the imaginary axis, and their midpoints."""
    near = np.sort(np.abs(ev.imag[np.abs(ev.real) <= 1e-5 * max(1.0, np.max(np.abs(ev)))]))
    return np.r_[near, 0.5 * (near[1:] + near[:-1])] if near.size else near


def _inertia_changes(A, B, C, D, k: int, g: float, dual: bool, extra=()) -> bool:
    """Whether ``Phi(jw) = G^* G - diag(g^2 I_k, 0)`` (``G G^*`` when ``dual``) has, at a grid, pole or
    ``extra`` frequency, an inertia other than at infinity (decided with rounding margins)."""
    n = len(A)
    ev = np.linalg.eigvals(A)
    if np.min(np.abs(ev.real)) <= _AXIS * max(1.0, np.max(np.abs(ev))):
        return False                        # G has poles on the axis: not decided here
    m = D.shape[0] if dual else D.shape[1]
    Jg = -g * g * np.diag(np.r_[np.ones(k), np.zeros(m - k)])
    gram = (lambda G: G @ G.conj().T) if dual else (lambda G: G.conj().T @ G)
    scale = g * g + np.linalg.norm(D, 2) ** 2
    at_inf = _inertia(gram(D) + Jg, 1e-9 * scale)
    if at_inf is None:
        return False
    mags = np.abs(ev)
    lo, hi = max(np.min(mags), 1e-6) / 100, np.max(mags) * 100
    omegas = np.r_[0.0, np.asarray(extra, dtype=float), np.abs(ev.imag), np.geomspace(lo, hi, 200)]
    eps = np.finfo(float).eps
    size = np.linalg.norm(C, 2) * np.linalg.norm(B, 2) + np.linalg.norm(D, 2)     # the same at every w
    for w in omegas:
        Mw = 1j * w * np.eye(n) - A
        G = C @ np.linalg.solve(Mw, B) + D
        err = 1e3 * n * eps * np.linalg.cond(Mw) * size
        Gn = np.linalg.norm(G, 2)
        inertia = _inertia(gram(G) + Jg, 1e-9 * (g * g + Gn * Gn) + 2 * (Gn + err) * err)
        if inertia is not None and inertia != at_inf:
            return True
    return False


def riccati_bound(plant: GeneralizedPlant, *, upper: float, lower: float = 0.0, rtol: float = 1e-4,
                  max_steps: int = 60) -> tuple[float, str]:
    """Largest level refuted by :class:`RiccatiTest`, by bisection between ``lower`` and ``upper``.

    Parameters
    ----------
    plant : GeneralizedPlant
    upper : float
        A reachable level (e.g. a certified closed-loop norm); if the test refutes it, the test is
        inconsistent on this plant and no bound is returned.
    lower : float
        A known lower bound to start from.
    rtol : float
        Relative bracket width at which to stop.
    max_steps : int
        Most levels tried.

    Returns
    -------
    lower : float
        The largest refuted level (``>= lower``), or ``lower`` where the test does not apply.
    status : str
        What was done, in words.
    """
    test = RiccatiTest(plant)
    if not test.sides:
        return lower, f"Riccati test: does not apply ({test.applies})"
    if not (np.isfinite(upper) and upper > 0):
        return lower, "Riccati test: no reachable level to start from"
    if test.refuted(upper):
        return lower, f"Riccati test: inconsistent (refutes the reachable level {upper:.6g}); not used"
    lo = max(lower, test.d_bound * (1.0 - 1e-12) if test.d_bound < upper else 0.0)
    hi, steps = upper, 0
    # the test may leave levels undecided far below the optimum: search down from the reachable level
    # in growing steps until a level is refuted (every level below it is then refuted too), then bisect
    gap = rtol
    while steps < max_steps and hi * (1.0 - gap) > lo and hi > 1e-6 * upper:   # (below: nothing to bound)
        steps += 1
        g = hi * (1.0 - gap)
        if test.refuted(g):
            lo = g
            break
        hi, gap = g, min(2.0 * gap, 0.5)
    while steps < max_steps and hi - lo > rtol * hi and lo > 0:
        steps += 1
        mid = np.sqrt(lo * hi)
        if test.refuted(mid):
            lo = mid
        else:
            hi = mid
    what = "" if test.sides == "XY" else f" ({test.problem} problem: {test.applies})"
    return lo, f"Riccati test{what}: {steps} levels, refuted {lo:.6g}, not refuted {hi:.6g}"
