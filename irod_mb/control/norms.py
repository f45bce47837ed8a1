"""Certified H-infinity norms of stable continuous-time systems.

Two independent methods are combined:

1. SLICOT AB13DD through slycot (with and without equilibration). Its
   reported value is not trusted as such (it has been seen to overestimate
   and to return a local peak): only ``sigma_max(G(j w_peak))`` re-evaluated
   at its reported peak frequency is used, which is a true lower bound.
2. A Hamiltonian bisection (Boyd and Balakrishnan 1990; Bruinsma and
   Steinbuch 1990): at a level gamma, the imaginary-axis eigenvalues of the
   Hamiltonian ``H(gamma)`` are the frequencies where a singular value of
   G equals gamma; evaluating ``sigma_max`` between them raises the lower
   bound until no crossing remains.

The result ``g`` is the largest ``sigma_max(G(jw))`` found by either method
(so ``g <= ||G||_inf``) and the Hamiltonian test proves
``||G||_inf < g (1 + rtol)``. :func:`hamiltonian_test` is the independent
check used by certificates and tests (e.g. ``gamma (1 - 1e-3)`` is refused).
"""

from __future__ import annotations

import dataclasses

import control
import numpy as np

from irod_mb.errors import CertificateError, InputError

__all__ = [
    "NormResult",
    "hinf_norm",
    "hinf_norm_certified",
    "hamiltonian_test",
    "sigma_max",
]

_IMAG_TOL = 1e-5  # relative real-part tolerance for "near the imaginary axis" (candidates are then checked by direct evaluation)


@dataclasses.dataclass(frozen=True)
class NormResult:
    """A certified H-infinity norm.

    Attributes
    ----------
    value : float
        ``sigma_max(G(j omega))`` at ``omega`` (a lower bound on the norm),
        with ``||G||_inf < value (1 + rtol)`` proven by the Hamiltonian test;
        ``inf`` for an unstable system.
    omega : float
        Peak frequency, rad/s.
    rtol : float
        Relative accuracy of the certificate.
    ab13dd : float
        AB13DD's own reported value (max over equilibration on/off), kept for
        diagnostics; ``nan`` if slycot failed.
    bisection : float
        The Hamiltonian bisection's value alone.
    spectral_abscissa : float
        Largest real part of the poles.
    """

    value: float
    omega: float
    rtol: float
    ab13dd: float
    bisection: float
    spectral_abscissa: float


def _abcd(sys):
    if isinstance(sys, control.TransferFunction):
        sys = control.tf2ss(sys)
    if isinstance(sys, control.StateSpace):
        if sys.dt not in (0, None):
            raise InputError(f"only continuous-time systems are supported, got dt={sys.dt}")
        A, B, C, D = (np.asarray(M, dtype=float) for M in (sys.A, sys.B, sys.C, sys.D))
        n = sys.nstates
        return A.reshape(n, n), B.reshape(n, sys.ninputs), C.reshape(sys.noutputs, n), \
            D.reshape(sys.noutputs, sys.ninputs)
    try:
        A, B, C, D = (np.atleast_2d(np.asarray(M, dtype=float)) for M in sys)
    except (TypeError, ValueError):
        raise InputError("a system must be a control.StateSpace or a tuple (A, B, C, D)") from None
    n = A.shape[0] if A.size else 0
    return A.reshape(n, n), B.reshape(n, -1) if n else B, C.reshape(-1, n) if n else C, D


def sigma_max(A, B, C, D, omega: float) -> float:
    """Largest singular value of ``G(j omega) = C (j omega I - A)^-1 B + D``."""
    n = A.shape[0]
    if n:
        G = C @ np.linalg.solve(1j * omega * np.eye(n) - A, B) + D
    else:
        G = D.astype(complex)
    if G.size == 0:
        return 0.0
    return float(np.linalg.svd(G, compute_uv=False)[0])


def _hamiltonian(A, B, C, D, gamma):
    """Hamiltonian of ``G / gamma`` at level 1 (scaled so tiny or huge gamma stay well conditioned).

    Its imaginary-axis eigenvalues ``j w`` are the frequencies where a
    singular value of ``G(j w)`` equals gamma.
    """
    m, p = B.shape[1], C.shape[0]
    sg = np.sqrt(gamma)
    B, C, D = B / sg, C / sg, D / gamma
    R = D.T @ D - np.eye(m)
    S = D @ D.T - np.eye(p)
    Ri = np.linalg.inv(R)
    H11 = A - B @ Ri @ D.T @ C
    H12 = -B @ Ri @ B.T
    H21 = C.T @ np.linalg.solve(S, C)
    H22 = -A.T + C.T @ D @ Ri @ B.T
    return np.block([[H11, H12], [H21, H22]])


def _crossings(A, B, C, D, gamma, imag_tol=_IMAG_TOL):
    """Non-negative frequencies of (near-)imaginary eigenvalues of H(gamma)."""
    ev = np.linalg.eigvals(_hamiltonian(A, B, C, D, gamma))
    scale = max(1.0, float(np.max(np.abs(ev)))) if ev.size else 1.0
    on = np.abs(ev.real) <= imag_tol * np.maximum(scale, np.abs(ev))
    w = np.sort(np.unique(np.round(np.abs(ev[on].imag), 14)))
    return w


def hamiltonian_test(sys, gamma: float, *, imag_tol: float = _IMAG_TOL,
                     validate_rtol: float = 1e-10) -> bool:
    """``True`` if ``||G||_inf < gamma`` is proven by the Hamiltonian test.

    The system must be stable (else ``False``) and ``gamma > sigma_max(D)``;
    ``H(gamma)`` must have no imaginary-axis eigenvalue at which
    ``sigma_max(G(jw)) >= gamma (1 - validate_rtol)`` at ``w``, ``w (1 +- 1e-6)``,
    the midpoints between candidates, 0, or just outside them (candidates
    with sigma below the level are rounding artefacts of lightly damped
    modes; the direct evaluation is independent of the eigenvalue solver).

    Parameters
    ----------
    sys : control.StateSpace or tuple (A, B, C, D)
    gamma : float
        Level to test, > 0.
    """
    A, B, C, D = _abcd(sys)
    if A.shape[0] and np.max(np.linalg.eigvals(A).real) >= 0:
        return False
    if D.size and np.linalg.norm(D, 2) >= gamma:
        return False
    if A.shape[0] == 0 or B.size == 0 or C.size == 0:
        return True
    ws = _crossings(A, B, C, D, gamma, imag_tol)
    if ws.size == 0:
        return True
    # probe the candidates, their neighbours and the midpoints between them: a true
    # crossing pair encloses frequencies where sigma_max > gamma even when rounding
    # has moved the computed crossings slightly outward
    probes = [0.0, 0.5 * ws[0], 2.0 * ws[-1]]
    for w in ws:
        probes += [w * (1 - 1e-6), w, w * (1 + 1e-6)]
    probes += list(0.5 * (ws[:-1] + ws[1:]))
    for w in probes:
        if sigma_max(A, B, C, D, w) >= gamma * (1 - validate_rtol):
            return False
    return True


def _ab13dd_peak(A, B, C, D, equils=("N", "S")):
    """Best re-evaluated AB13DD peak over equilibration on/off: (sigma, omega, reported)."""
    try:
        import slycot
    except ImportError:  # pragma: no cover - slycot is a dependency
        return 0.0, 0.0, float("nan")
    n, m, p = A.shape[0], B.shape[1], C.shape[0]
    best, wbest, reported = 0.0, 0.0, float("nan")
    for equil in equils:
        try:
            g, f = slycot.ab13dd("C", "I", equil, "D", n, m, p, A, np.eye(n), B, C, D)
        except Exception:  # noqa: BLE001 - slycot errors are diagnosed by the other method
            continue
        w = float(f[0] if np.ndim(f) else f)
        if not np.isfinite(w):
            w = 0.0
        reported = g if not np.isfinite(reported) else max(reported, g)
        s = sigma_max(A, B, C, D, w)
        if s > best:
            best, wbest = s, w
    return best, wbest, float(reported)


def _refine_peak(A, B, C, D, g, w):
    """Local maximization of sigma_max(G(jw)) in log w around w (Brent, bounded)."""
    import scipy.optimize as so
    if not np.isfinite(w):
        return g, w
    lw = np.log(max(w, 1e-8))
    r = so.minimize_scalar(lambda t: -sigma_max(A, B, C, D, np.exp(t)), bounds=(lw - 0.7, lw + 0.7),
                           method="bounded", options={"xatol": 1e-10})
    if -r.fun > g:
        return float(-r.fun), float(np.exp(r.x))
    return g, w


def _bisection(A, B, C, D, g0, w0, rtol, maxit=200, scan=True):
    """Boyd-Balakrishnan / Bruinsma-Steinbuch iteration from the lower bound g0 at w0."""
    ev = np.linalg.eigvals(A) if scan else np.zeros(0)
    cands = ([0.0] + [abs(l.imag) for l in ev] + [abs(l) for l in ev]) if scan else []
    g, wpk = g0, w0
    Dn = float(np.linalg.norm(D, 2)) if D.size else 0.0
    if Dn > g:
        g, wpk = Dn, np.inf
    for w in cands:
        s = sigma_max(A, B, C, D, w)
        if s > g:
            g, wpk = s, w
    if g == 0.0:
        g = 1e-300
    for _ in range(maxit):
        gt = g * (1 + 2 * rtol)
        ws = _crossings(A, B, C, D, gt)
        if ws.size == 0:
            return g, wpk
        probes = list(ws)
        if ws.size >= 2:
            probes += list(0.5 * (ws[:-1] + ws[1:]))
            probes += list(np.sqrt(np.maximum(ws[:-1], 1e-300) * ws[1:]))
        probes += [0.5 * ws[0], 2.0 * ws[-1]]
        gnew, wnew = g, wpk
        for w in probes:
            s = sigma_max(A, B, C, D, w)
            if s > gnew:
                gnew, wnew = s, w
        if gnew <= gt:
            # only spurious near-axis eigenvalues are left: nothing above gt there
            if all(sigma_max(A, B, C, D, w) < gt * (1 - 1e-6) for w in ws):
                return g, wpk
            return g, wpk
        g, wpk = gnew, wnew
    raise CertificateError(f"Hamiltonian bisection did not converge in {maxit} steps (norm >= {g:.6g})")


def hinf_norm_certified(sys, *, rtol: float = 1e-7, fast: bool = False) -> NormResult:
    """H-infinity norm by two methods, certified by the Hamiltonian test.

    Parameters
    ----------
    sys : control.StateSpace or tuple (A, B, C, D)
        Continuous-time system.
    rtol : float
        Relative accuracy: ``value <= ||G||_inf < value (1 + rtol)`` (the
        upper side up to :func:`hamiltonian_test`'s tolerance).
    fast : bool
        For optimizers' inner loops: AB13DD (with and without
        equilibration), its peak refined locally, then the Hamiltonian bisection from that
        value (with the scan of pole frequencies), accepted if the
        Hamiltonian test at ``value (1 + 4 rtol)`` confirms it; otherwise
        the full computation. (AB13DD alone has returned local peaks here,
        and the Hamiltonian eigenvalues of stiff loops can be inaccurate
        enough to miss a crossing, hence the scan.)

    Returns
    -------
    NormResult
        ``value = inf`` when the system is not stable.

    Raises
    ------
    CertificateError
        The Hamiltonian test does not confirm the value.
    """
    A, B, C, D = _abcd(sys)
    for nm, M in (("A", A), ("B", B), ("C", C), ("D", D)):
        if not np.all(np.isfinite(M)):
            raise InputError(f"system matrix {nm} has a non-finite entry")
    n = A.shape[0]
    alpha = float(np.max(np.linalg.eigvals(A).real)) if n else -np.inf
    if B.size == 0 or C.size == 0:
        return NormResult(0.0 if alpha < 0 else np.inf, 0.0, rtol, 0.0, 0.0, alpha)
    if n == 0:
        s = float(np.linalg.norm(D, 2))
        return NormResult(s, 0.0, rtol, s, s, alpha)
    if alpha >= 0:
        return NormResult(np.inf, 0.0, rtol, np.inf, np.inf, alpha)
    if fast:
        s_ab, w_ab, reported = _ab13dd_peak(A, B, C, D)
        if s_ab > 0:
            g, w = _refine_peak(A, B, C, D, s_ab, w_ab)
            g, w = _bisection(A, B, C, D, g, w, rtol, scan=True)
            if hamiltonian_test((A, B, C, D), g * (1 + 4 * rtol)):
                return NormResult(g, w, 4 * rtol, reported, float("nan"), alpha)
    s_ab, w_ab, reported = _ab13dd_peak(A, B, C, D)
    g_bb, w_bb = _bisection(A, B, C, D, 0.0, 0.0, rtol)
    g, w = (s_ab, w_ab) if s_ab > g_bb else (g_bb, w_bb)
    g, w = _refine_peak(A, B, C, D, g, w)
    # confirm the upper side independently; refine if AB13DD and the bisection both fell short
    for _ in range(5):
        if hamiltonian_test((A, B, C, D), g * (1 + 4 * rtol)):
            return NormResult(g, w, 4 * rtol, reported, g_bb, alpha)
        g, w = _bisection(A, B, C, D, g * (1 + 4 * rtol), w, rtol)
    raise CertificateError(f"H-infinity norm could not be certified (last value {g:.8g}); "
                           "the system may be nearly unstable or badly scaled")


def hinf_norm(sys, *, rtol: float = 1e-7, fast: bool = False) -> float:
    """Certified H-infinity norm (see :func:`hinf_norm_certified`); ``inf`` if unstable."""
    return hinf_norm_certified(sys, rtol=rtol, fast=fast).value
