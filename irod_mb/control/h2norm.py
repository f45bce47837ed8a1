"""Certified H2 norms of stable, strictly proper continuous-time systems.

For ``G(s) = C (sI - A)^-1 B`` with ``A`` Hurwitz,

    ||G||_2^2 = trace(C P C^T) = trace(B^T Q B),

where ``A P + P A^T + B B^T = 0`` (controllability Gramian ``P``) and
``A^T Q + Q A + C^T C = 0`` (observability Gramian ``Q``), and by Parseval

    ||G||_2^2 = (1 / pi) * integral_0^inf ||G(j w)||_F^2 dw.

:func:`h2_norm_certified` computes the norm three ways -- SLICOT AB13BD
(through slycot), and each Gramian solved by Bartels-Stewart -- and returns
it only when they agree to ``rtol``; optionally the frequency integral is a
fourth, independent check. A loop that is not stable with a decay margin,
or that has a feedthrough ``D != 0`` (infinite H2 norm), is refused with a
clear error instead of a number.
"""

from __future__ import annotations

import dataclasses
import itertools
import math

import control
import numpy as np
import scipy.integrate
import scipy.linalg

from irod_mb.errors import CertificateError, InputError

__all__ = ["H2NormResult", "h2_norm", "h2_norm_certified", "h2_norm_frequency"]


@dataclasses.dataclass(frozen=True)
class H2NormResult:
    """A certified H2 norm and the values of its independent methods.

    Attributes
    ----------
    value : float
        The certified norm (the controllability-Gramian value), in the units
        of output per unit white-noise input intensity.
    controllability : float
        ``sqrt(trace(C P C^T))``.
    observability : float
        ``sqrt(trace(B^T Q B))``.
    ab13bd : float
        SLICOT AB13BD's value (``nan`` if slycot failed).
    frequency : float
        The frequency-domain integral's value (``nan`` if not computed).
    spread : float
        Largest relative difference between the methods that were compared.
    spectral_abscissa : float
        Largest real part of the poles, 1/s.
    """

    value: float
    controllability: float
    observability: float
    ab13bd: float
    frequency: float
    spread: float
    spectral_abscissa: float


def _matrices(sys) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(A, B, C, D) as float arrays of consistent shapes from a StateSpace or a tuple."""
    if isinstance(sys, control.TransferFunction):
        sys = control.tf2ss(sys)
    if isinstance(sys, control.StateSpace):
        if sys.dt not in (0, None):
            raise InputError(f"only continuous-time systems are supported, got dt={sys.dt}")
        n, m, p = sys.nstates, sys.ninputs, sys.noutputs
        mats = (sys.A, sys.B, sys.C, sys.D)
    else:
        try:
            mats = tuple(np.atleast_2d(np.asarray(M, dtype=float)) for M in sys)
            A, B, C, D = mats
        except (TypeError, ValueError):
            raise InputError("a system must be a control.StateSpace or a tuple (A, B, C, D)") from None
        n, m, p = A.shape[0], D.shape[1], D.shape[0]
    try:
        A, B, C, D = (np.asarray(M, dtype=float) for M in mats)
        A, B, C, D = A.reshape(n, n), B.reshape(n, m), C.reshape(p, n), D.reshape(p, m)
    except ValueError:
        raise InputError("system matrices have inconsistent shapes: A is n x n, B n x m, C p x n, D p x m") from None
    if not all(np.all(np.isfinite(M)) for M in (A, B, C, D)):
        raise InputError("system matrices contain NaN or infinite entries")
    return A, B, C, D


def _spectral_abscissa(A: np.ndarray) -> float:
    return float(np.max(np.linalg.eigvals(A).real)) if A.size else -math.inf


def _gramian_values(A: np.ndarray, B: np.ndarray, C: np.ndarray) -> tuple[float, float]:
    """The H2 norm from the controllability and from the observability Gramian."""
    P = scipy.linalg.solve_continuous_lyapunov(A, -B @ B.T)
    Q = scipy.linalg.solve_continuous_lyapunov(A.T, -C.T @ C)
    P, Q = 0.5 * (P + P.T), 0.5 * (Q + Q.T)
    vc = float(np.trace(C @ P @ C.T))
    vo = float(np.trace(B.T @ Q @ B))
    return math.sqrt(max(vc, 0.0)), math.sqrt(max(vo, 0.0))


def _ab13bd(A, B, C, D) -> float:
    try:
        import slycot

        n, m, p = A.shape[0], B.shape[1], C.shape[0]
        return float(slycot.ab13bd("C", "H", n, m, p, A.copy(), B.copy(), C.copy(), D.copy()))
    except Exception:  # noqa: BLE001 - a failed cross-check is reported as nan, the Gramians decide
        return math.nan


def h2_norm_frequency(sys, *, rtol: float = 1e-9) -> float:
    """H2 norm by the frequency integral ``(1/pi) int_0^inf ||G(jw)||_F^2 dw``.

    The integral is taken over ``theta`` in ``[0, pi/2)`` with ``w = s tan(theta)``
    (``s`` the geometric mean pole magnitude) and breakpoints at every pole's
    frequency, so lightly damped peaks are not stepped over.

    Parameters
    ----------
    sys : control.StateSpace or tuple of array_like
        A stable system with ``D = 0``.
    rtol : float
        Relative tolerance handed to the quadrature.

    Returns
    -------
    float
        The norm; an independent check of :func:`h2_norm_certified`.
    """
    A, B, C, _ = _matrices(sys)
    n = A.shape[0]
    if n == 0 or not B.size or not C.size:
        return 0.0
    poles = np.linalg.eigvals(A)
    mags = np.abs(poles[np.abs(poles) > 0])
    scale = float(np.exp(np.mean(np.log(mags)))) if mags.size else 1.0
    eye = np.eye(n)

    def integrand(theta: float) -> float:
        w = scale * math.tan(theta)
        G = C @ np.linalg.solve(1j * w * eye - A, B)
        return float(np.sum(np.abs(G) ** 2)) * scale / math.cos(theta) ** 2

    breaks = sorted({math.atan(abs(p.imag) / scale) for p in poles if abs(p.imag) > 0})
    edges = [0.0] + [b for b in breaks if 0.0 < b < math.pi / 2] + [math.pi / 2]
    total = 0.0
    for lo, hi in itertools.pairwise(edges):
        val, _ = scipy.integrate.quad(integrand, lo, hi, epsabs=0.0, epsrel=rtol, limit=500)
        total += val
    return math.sqrt(total / math.pi)


def h2_norm(sys) -> float:
    """H2 norm for use inside an optimizer: ``inf`` when unstable or ``D != 0``.

    Parameters
    ----------
    sys : control.StateSpace or tuple of array_like
        The system ``(A, B, C, D)``.

    Returns
    -------
    float
        The controllability-Gramian value, or ``inf``. Not certified: report
        only values from :func:`h2_norm_certified`.
    """
    A, B, C, D = _matrices(sys)
    if np.any(D != 0) and B.size and C.size:
        return math.inf
    if A.size and _spectral_abscissa(A) >= 0.0:
        return math.inf
    if A.size == 0:
        return 0.0
    return _gramian_values(A, B, C)[0]


def h2_norm_certified(sys, *, rtol: float = 1e-8, min_decay: float = 0.0,
                      check_frequency: bool = False) -> H2NormResult:
    """Certified H2 norm of a stable, strictly proper system.

    Parameters
    ----------
    sys : control.StateSpace or tuple of array_like
        The system ``(A, B, C, D)``, continuous time.
    rtol : float
        Largest relative disagreement allowed between the controllability
        Gramian, the observability Gramian and AB13BD.
    min_decay : float
        Required stability margin, 1/s: every pole must satisfy
        ``Re(p) <= -min_decay`` (0 accepts any strictly stable loop).
    check_frequency : bool
        Also compute the frequency integral and require it to agree to
        ``max(rtol, 1e-6)`` (quadrature accuracy).

    Returns
    -------
    H2NormResult
        The certified value and each method's value.

    Raises
    ------
    InputError
        ``D`` is not zero (the H2 norm is infinite), or the matrices are malformed.
    CertificateError
        The system is not stable with the margin, or the methods disagree.
    """
    A, B, C, D = _matrices(sys)
    if np.any(D != 0) and B.size and C.size:
        raise InputError(
            f"the H2 norm is infinite: the system has a feedthrough D != 0 (max |D| = {np.max(np.abs(D)):.3g});"
            " make the loop strictly proper (no direct term from w to z)")
    alpha = _spectral_abscissa(A)
    if alpha > -min_decay or alpha >= 0.0:
        raise CertificateError(
            f"the H2 norm needs a stable loop: largest pole real part {alpha:.6g} 1/s is not below"
            f" -{min_decay:g} 1/s")
    if A.size == 0 or not B.size or not C.size:
        return H2NormResult(0.0, 0.0, 0.0, 0.0, 0.0 if check_frequency else math.nan, 0.0, alpha)
    vc, vo = _gramian_values(A, B, C)
    vs = _ab13bd(A, B, C, D)
    compared = [vc, vo] + ([vs] if math.isfinite(vs) else [])
    vf = math.nan
    if check_frequency:
        vf = h2_norm_frequency((A, B, C, D))
    ref = max(compared)
    spread = (max(compared) - min(compared)) / ref if ref > 0 else 0.0
    if spread > rtol:
        raise CertificateError(
            f"H2 norm not certified: controllability {vc:.10g}, observability {vo:.10g}, AB13BD {vs:.10g}"
            f" disagree by {spread:.2g} (> rtol {rtol:g}); the loop is too badly conditioned, balance it")
    if check_frequency:
        fspread = abs(vf - vc) / ref if ref > 0 else 0.0
        if fspread > max(rtol, 1e-6):
            raise CertificateError(
                f"H2 norm not certified: frequency integral {vf:.10g} vs Gramian {vc:.10g}"
                f" (relative {fspread:.2g})")
        spread = max(spread, fspread)
    return H2NormResult(vc, vc, vo, vs, vf, spread, alpha)
