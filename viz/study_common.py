"""Helpers shared by the sweep and Pareto reports (:mod:`viz.sweep_report`, :mod:`viz.pareto_report`)."""

from __future__ import annotations

from viz import report as R

__all__ = ["finish", "pct"]


def pct(a: float, b: float) -> str:
    """``b`` relative to ``a`` as ``+x %`` (``n/a`` when ``a`` is 0).

    Parameters
    ----------
    a, b : float
        Reference and new value.

    Returns
    -------
    str
    """
    return f"{100 * (b / a - 1):+.0f} %" if a else "n/a"


def finish(fig, ax, xlabel: str, ylabel: str, title: str, caption: str) -> R.Figure:
    """Label, grid and legend one axes; the figure as a report item.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
    ax : matplotlib.axes.Axes
    xlabel, ylabel, title : str
        Axis labels and title.
    caption : str
        Caption under the figure.

    Returns
    -------
    viz.report.Figure
    """
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(True, alpha=0.35)
    ax.legend(loc="best", fontsize="small")
    return R.Figure(fig, caption)
