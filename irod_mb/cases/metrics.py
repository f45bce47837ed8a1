"""Time-series figures of merit shared by the case studies (RMS, control energy).

One signature for every RMS in the project: ``rms(x, t, t_start=0.0)``,
the signal first, as :func:`numpy.trapezoid` takes it.
"""

from __future__ import annotations

import numpy as np

from irod_mb.errors import InputError

__all__ = ["rms", "control_energy"]


def rms(x: np.ndarray, t: np.ndarray, t_start: float = 0.0) -> float:
    """Root mean square of ``x(t)`` over ``t >= t_start`` (trapezoidal rule).

    Parameters
    ----------
    x : ndarray, shape (N,)
        Samples (any unit).
    t : ndarray, shape (N,)
        Sample times (s), increasing.
    t_start : float
        Start of the averaging window (s).

    Returns
    -------
    float
        ``sqrt(1/T int x^2 dt)`` over the window, in the unit of ``x``.

    Raises
    ------
    InputError
        Fewer than two samples in the window.
    """
    x, t = np.asarray(x, dtype=float), np.asarray(t, dtype=float)
    sel = t >= t_start
    if sel.sum() < 2:
        raise InputError(f"rms needs at least two samples after t = {t_start} s")
    T = t[sel][-1] - t[sel][0]
    return float(np.sqrt(np.trapezoid(x[sel] ** 2, t[sel]) / T))


def control_energy(force: np.ndarray, velocity: np.ndarray, t: np.ndarray, t_start: float = 0.0) -> float:
    """Total control energy ``integral |F * v| dt`` over ``t >= t_start``, summed over actuators.

    Parameters
    ----------
    force : ndarray, shape (N,) or (N, n)
        Actuator forces or torques (N, N m).
    velocity : ndarray, same shape as ``force``
        Actuator velocities (m/s, rad/s).
    t : ndarray, shape (N,)
        Sample times (s).
    t_start : float
        Start of the integration window (s).

    Returns
    -------
    float
        Energy (J).
    """
    P = np.abs(np.asarray(force) * np.asarray(velocity))
    if P.ndim == 1:
        P = P[:, None]
    sel = np.asarray(t) >= t_start
    return float(sum(np.trapezoid(P[sel, j], np.asarray(t)[sel]) for j in range(P.shape[1])))
