"""Figure helpers of the report: time responses, sensitivities, gamma curves, Bode diagrams.

Each returns a :class:`viz.items.Figure`; the frequency response is computed
here as ``C (j w I - A)^{-1} B + D`` (singular values for MIMO loops).
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from viz.errors import VizInputError
from viz.items import FIGSIZE, Figure

__all__ = ["frequency_response", "time_plot", "tracking_plot", "sensitivity_plot", "gamma_plot", "bode_plot"]


def time_plot(
    t,
    series: Mapping[str, object],
    *,
    ylabel: str = "",
    xlabel: str = "time [s]",
    title: str = "",
    reference: tuple | None = None,
    caption: str = "",
) -> Figure:
    """Time responses of several designs on one axes (Figs. 4.5, 4.8, 4.9).

    Parameters
    ----------
    t : array_like, shape (N,), or None
        Common time vector [s]; None when every series is a pair ``(t_i, y_i)``.
    series : dict label -> y or (t_i, y_i)
        ``y`` of shape (N,) (or (N, k): k lines labelled ``label[i]``).
    ylabel, xlabel : str
        Axis labels.
    title : str
        Axes title.
    reference : (t_r, r), optional
        A reference signal drawn dashed in black.
    caption : str
        Caption under the figure in the report.
    """
    fig, (ax,) = _new_figure()
    if reference is not None:
        tr, r = (np.asarray(x, dtype=float) for x in reference)
        ax.plot(tr, r, "k--", lw=1.0, label="reference")
    for label, ti, yi in _series(t, series, "time_plot"):
        if yi.ndim == 1:
            ax.plot(ti, yi, lw=1.3, label=label)
        else:
            for k in range(yi.shape[1]):
                ax.plot(ti, yi[:, k], lw=1.3, label=f"{label}[{k}]")
    return _finish(fig, ax, xlabel, ylabel, title, caption)


def tracking_plot(
    series: Mapping[str, tuple],
    *,
    ylabel: str = "",
    xlabel: str = "time [s]",
    title: str = "",
    caption: str = "",
) -> Figure:
    """A tracked output against its reference, one axes per design (shared time axis).

    Parameters
    ----------
    series : dict label -> (t, measured, reference)
        Arrays of shape (N,): times [s], the output and its reference (same units).
    ylabel, xlabel : str
        Axis labels (``ylabel`` on every axes).
    title : str
        Title of the first axes.
    caption : str
        Caption under the figure in the report.

    Returns
    -------
    Figure
        The plot; each axes also shows the error ``measured - reference`` (thin, grey).

    Raises
    ------
    VizInputError
        Empty ``series``, or arrays of different lengths.
    """
    if not isinstance(series, Mapping) or not series:
        raise VizInputError("tracking_plot: series must be a non-empty dict label -> (t, measured, reference)")
    rows = []
    for label, value in series.items():
        try:
            t, y, r = (np.asarray(x, dtype=float) for x in value)
        except (TypeError, ValueError):
            raise VizInputError(f"tracking_plot: series {label!r} must be (t, measured, reference)") from None
        if t.ndim != 1 or y.shape != t.shape or r.shape != t.shape:
            raise VizInputError(f"tracking_plot: series {label!r} has shapes {t.shape}, {y.shape}, {r.shape}; "
                                "expected three arrays of one length")
        rows.append((str(label), t, y, r))
    fig, axes = _new_figure(len(rows), figsize=(FIGSIZE[0], 1.0 + 1.9 * len(rows)), sharex=True)
    for ax, (label, t, y, r) in zip(axes, rows):
        ax.plot(t, r, "k--", lw=1.0, label="reference")
        ax.plot(t, y, lw=1.3, label=f"{label}: measured")
        ax.plot(t, y - r, color="0.55", lw=0.8, label="error")
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.35)
        ax.legend(loc="upper right", fontsize="x-small", ncol=3)
    axes[-1].set_xlabel(xlabel)
    if title:
        axes[0].set_title(title)
    return Figure(fig, caption)


def sensitivity_plot(
    t,
    series: Mapping[str, object],
    *,
    output: str = "y",
    parameter: str = "p",
    unit: str = "",
    title: str = "",
    caption: str = "",
) -> Figure:
    """Output sensitivity to the uncertain parameter against time (Fig. 4.6).

    ``series`` as in :func:`time_plot`, values ``d output / d parameter``.

    Parameters
    ----------
    t : array_like, shape (N,), or None
        As in :func:`time_plot`.
    series : dict label -> y or (t_i, y_i)
        As in :func:`time_plot`, values ``d output / d parameter``.
    output, parameter : str
        Names used in the axis label ``d output / d parameter``.
    unit : str
        Unit of the sensitivity, appended to the label.
    title : str
        Axes title.
    caption : str
        Caption under the figure in the report.
    """
    ylabel = f"\u2202{output}/\u2202{parameter}" + (f" [{unit}]" if unit else "")
    return time_plot(t, series, ylabel=ylabel, title=title or "parametric sensitivity",
                     caption=caption)


def gamma_plot(
    p,
    gamma,
    *,
    xlabel: str = "design parameter",
    ylabel: str = "\u03b3_min",
    lower=None,
    marks: Mapping[str, tuple[float, float]] | None = None,
    title: str = "",
    caption: str = "",
) -> Figure:
    """Optimal H-infinity level against a design parameter.

    Parameters
    ----------
    p, gamma : array_like, shape (M,)
        Parameter values and gamma_min at each (NaN where infeasible: gap).
    xlabel, ylabel : str
        Axis labels.
    lower : array_like, shape (M,), optional
        A certified lower bound, drawn dotted.
    marks : dict label -> (p_i, gamma_i), optional
        Designs to mark (e.g. nominal, robust, IROD).
    title : str
        Axes title.
    caption : str
        Caption under the figure in the report.
    """
    p = np.asarray(p, dtype=float)
    g = np.asarray(gamma, dtype=float)
    if p.ndim != 1 or g.shape != p.shape:
        raise VizInputError(f"gamma_plot: p has shape {p.shape}, gamma {g.shape}; they must match")
    fig, (ax,) = _new_figure()
    ax.plot(p, g, "-o", ms=3, lw=1.3, label=ylabel)
    if lower is not None:
        lo = np.asarray(lower, dtype=float)
        if lo.shape != p.shape:
            raise VizInputError(f"gamma_plot: lower has shape {lo.shape}, expected {p.shape}")
        ax.plot(p, lo, ":", lw=1.2, label="lower bound")
    for i, (label, (pi, gi)) in enumerate((marks or {}).items()):
        ax.plot([pi], [gi], marker="D", ms=7, ls="none", color=f"C{i + 1}", label=label)
    return _finish(fig, ax, xlabel, ylabel, title, caption)


def frequency_response(sys, omega) -> np.ndarray:
    """Frequency response ``G(j w) = C (j w I - A)^{-1} B + D``.

    Parameters
    ----------
    sys : control.StateSpace, control.TransferFunction or (A, B, C, D)
        Continuous-time LTI system.
    omega : array_like, shape (K,)
        Angular frequencies [rad/s].

    Returns
    -------
    numpy.ndarray, shape (K, p, m), complex
    """
    A, B, C, D = _abcd(sys)
    w = np.asarray(omega, dtype=float).reshape(-1)
    n = A.shape[0]
    out = np.empty((w.shape[0], D.shape[0], D.shape[1]), dtype=complex)
    eye = np.eye(n)
    for k, wk in enumerate(w):
        if n:
            out[k] = C @ np.linalg.solve(1j * wk * eye - A, B) + D
        else:
            out[k] = D
    return out


def bode_plot(
    systems: Mapping[str, object],
    *,
    omega=None,
    title: str = "",
    caption: str = "",
) -> Figure:
    """Bode diagram of several loops (magnitude [dB] and phase [deg] vs rad/s).

    SISO systems get magnitude and phase; MIMO systems their largest and
    smallest singular values (magnitude axes only).

    Parameters
    ----------
    systems : dict label -> control.StateSpace, TransferFunction or (A, B, C, D)
        The loops to draw.
    omega : array_like, optional
        Frequencies [rad/s]; default spans two decades beyond the poles.
    title : str
        Figure title.
    caption : str
        Caption under the figure in the report.
    """
    if not isinstance(systems, Mapping) or not systems:
        raise VizInputError("bode_plot: systems must be a non-empty dict label -> system")
    abcd = {str(k): _abcd(v) for k, v in systems.items()}
    w = _auto_omega(abcd.values()) if omega is None else np.asarray(omega, dtype=float)
    if w.ndim != 1 or np.any(w <= 0):
        raise VizInputError("bode_plot: omega must be a 1-D array of positive rad/s")
    any_siso = any(D.shape == (1, 1) for _, _, _, D in abcd.values())
    fig, axes = _new_figure(2 if any_siso else 1, figsize=(7.0, 5.2 if any_siso else 3.6),
                            sharex=True)
    for i, (label, m) in enumerate(abcd.items()):
        G = frequency_response(m, w)
        color = f"C{i}"
        if G.shape[1:] == (1, 1):
            g = G[:, 0, 0]
            axes[0].semilogx(w, 20 * np.log10(np.maximum(np.abs(g), 1e-300)), color=color,
                             label=label)
            axes[1].semilogx(w, np.degrees(np.unwrap(np.angle(g))), color=color, label=label)
        else:
            sv = np.linalg.svd(G, compute_uv=False)
            axes[0].semilogx(w, 20 * np.log10(np.maximum(sv[:, 0], 1e-300)), color=color,
                             label=f"{label} \u03c3_max")
            axes[0].semilogx(w, 20 * np.log10(np.maximum(sv[:, -1], 1e-300)), color=color,
                             ls="--", label=f"{label} \u03c3_min")
    axes[0].set_ylabel("magnitude [dB]")
    if any_siso:
        axes[1].set_ylabel("phase [deg]")
    axes[-1].set_xlabel("frequency [rad/s]")
    for ax in axes:
        ax.grid(True, which="both", alpha=0.3)
    axes[0].legend(loc="best", fontsize="small")
    if title:
        axes[0].set_title(title)
    return Figure(fig, caption)


def _finish(fig, ax, xlabel: str, ylabel: str, title: str, caption: str) -> Figure:
    """Labels, grid and legend of a single-axes plot, wrapped as a :class:`Figure`."""
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    if title:
        ax.set_title(title)
    ax.grid(True, alpha=0.35)
    ax.legend(loc="best", fontsize="small")
    return Figure(fig, caption)


def _new_figure(nrows: int = 1, figsize=FIGSIZE, sharex: bool = False):
    from matplotlib.figure import Figure as MplFigure

    fig = MplFigure(figsize=figsize, layout="constrained")
    axes = fig.subplots(nrows, 1, sharex=sharex, squeeze=False)[:, 0]
    return fig, axes


def _series(t, series: Mapping, what: str):
    if not isinstance(series, Mapping) or not series:
        raise VizInputError(f"{what}: series must be a non-empty dict label -> values")
    out = []
    for label, v in series.items():
        if isinstance(v, tuple) and len(v) == 2:
            ti, yi = np.asarray(v[0], dtype=float), np.asarray(v[1], dtype=float)
        else:
            if t is None:
                raise VizInputError(f"{what}: series {label!r} has no times; pass t or (t, y)")
            ti, yi = np.asarray(t, dtype=float), np.asarray(v, dtype=float)
        if ti.ndim != 1 or yi.shape[:1] != ti.shape:
            raise VizInputError(
                f"{what}: series {label!r} has {yi.shape} values for {ti.shape} times"
            )
        out.append((str(label), ti, yi))
    return out


def _abcd(sys):
    if isinstance(sys, tuple) and len(sys) == 4:
        A, B, C, D = (np.atleast_2d(np.asarray(x, dtype=float)) for x in sys)
    else:
        if not hasattr(sys, "A"):
            try:
                import control

                sys = control.ss(sys)
            except Exception as exc:
                raise VizInputError(
                    f"bode_plot: cannot read a state-space model from {type(sys).__name__} ({exc})"
                ) from None
        A, B, C, D = (np.atleast_2d(np.asarray(x, dtype=float)) for x in (sys.A, sys.B, sys.C, sys.D))
        if getattr(sys, "dt", 0) not in (0, None):
            raise VizInputError("bode_plot handles continuous-time systems only (dt = 0)")
    n = A.shape[0] if A.size else 0
    if A.size == 0:
        A = np.zeros((0, 0))
        B = np.zeros((0, D.shape[1]))
        C = np.zeros((D.shape[0], 0))
    if A.shape != (n, n) or B.shape[0] != n or C.shape[1] != n or D.shape != (C.shape[0], B.shape[1]):
        raise VizInputError(
            f"bode_plot: inconsistent shapes A {A.shape}, B {B.shape}, C {C.shape}, D {D.shape}"
        )
    return A, B, C, D


def _auto_omega(systems) -> np.ndarray:
    poles = []
    for A, _, _, _ in systems:
        if A.size:
            ev = np.abs(np.linalg.eigvals(A))
            poles.extend(ev[ev > 0])
    if poles:
        lo = math.floor(math.log10(min(poles))) - 2
        hi = math.ceil(math.log10(max(poles))) + 2
    else:
        lo, hi = -2, 3
    return np.logspace(lo, hi, 60 * (hi - lo) + 1)
