"""The Pareto report of a study over the mixed design's H-infinity level (``irod pareto --levels``).

:func:`viz.sweep_report.write_pareto_report` uses these for a results.json with
``variable = "mixed_level"``: the metrics against the level (dominated
designs faded, the reference starred), the certified augmented norm against
its bound, and sentences computed from the numbers (:func:`explain_levels`).
"""

from __future__ import annotations

from viz import report as R

__all__ = ["explain_levels", "level_figures", "level_rows"]

_LABELS = {"rms_tracking_error": "RMS tracking error", "max_abs_sensitivity": "max |sensitivity|",
           "control_energy": "control energy [J]"}


def _pct(a: float, b: float) -> str:
    return f"{100 * (b / a - 1):+.1f} %" if a else "n/a"


def _split(res: dict):
    ok = [p for p in res["points"] if not p.get("error")]
    ref = next((p for p in ok if p.get("reference")), None)
    levels = sorted((p for p in ok if not p.get("reference")), key=lambda p: p["level"])
    return ok, ref, levels


def explain_levels(res: dict) -> list[str]:
    """Sentences on what a higher H-infinity level buys, computed from a level study's results.

    Parameters
    ----------
    res : dict
        The study's ``results.json`` content.

    Returns
    -------
    list of str
    """
    ok, ref, levels = _split(res)
    if ref is None:
        why = (res.get("reference") or {}).get("error") or "it failed"
        return [f"The reference design did not succeed ({why}): no level was designed."]
    where = ", ".join(f"{k} = {v:.4g}" for k, v in ref["params"].items()) or "the nominal mechanism"
    out = [f"Reference ({ref.get('source', 'reference')}, {where}): augmented H-infinity norm "
           f"{ref['gamma_augmented']:.4g}, RMS tracking error {ref['rms_tracking_error']:.4g}, max |sensitivity| "
           f"{ref['max_abs_sensitivity']:.4g}, control energy {ref['control_energy']:.4g} J."]
    if not levels:
        return out + ["No mixed design succeeded."]
    E, T, S = "control_energy", "rms_tracking_error", "max_abs_sensitivity"
    lo, hi = levels[0], levels[-1]
    out.append(f"Allowing the augmented norm {lo['level']:g} to {hi['level']:g} x the reference's, the mixed "
               f"designs (minimum H2 norm from {', '.join(res['objective']['h2_signals'])} to "
               f"{', '.join(res['objective']['h2_outputs'])}) use {lo[E]:.4g} to {hi[E]:.4g} J of control "
               f"energy ({_pct(ref[E], lo[E])} to {_pct(ref[E], hi[E])} against the reference), at RMS "
               f"tracking error {lo[T]:.4g} to {hi[T]:.4g} ({_pct(ref[T], lo[T])} to {_pct(ref[T], hi[T])}) "
               f"and max |sensitivity| {lo[S]:.4g} to {hi[S]:.4g}.")
    active = [p for p in levels if p["gamma_augmented"] >= p["level_absolute"] * (1 - 1e-3)]
    out.append(f"The level is active (certified norm within 0.1 % of it) for {len(active)} of {len(levels)} "
               "designs" + (": each level is spent." if len(active) == len(levels) else "; where it is not, "
                            "the H2 optimum lies inside the level and a higher level buys nothing."))
    front = [p for p in ok if p.get("pareto")]
    out.append(f"{len(front)} of {len(ok)} designs (the reference included) are non-dominated in RMS tracking "
               "error, max |sensitivity| and control energy; the faded points are beaten in all three.")
    file_level = res.get("file_weights", {}).get("mixed_level")
    same = [p for p in levels if file_level is not None and abs(p["level"] / file_level - 1) < 1e-9]
    if same:
        p = same[0]
        out.append(f"At the pipeline file's level ({file_level:g}) the design uses {p[E]:.4g} J "
                   f"({_pct(ref[E], p[E])}) at RMS {p[T]:.4g} ({_pct(ref[T], p[T])}).")
    return out


def level_figures(res: dict) -> list:
    """The metrics against the level (front solid, dominated faded) and the norm against its bound.

    Parameters
    ----------
    res : dict
        The study's ``results.json`` content.

    Returns
    -------
    list of viz.report.Figure
    """
    from matplotlib.figure import Figure

    ok, ref, levels = _split(res)
    fig = Figure(figsize=(6.4, 7.6))
    axes = fig.subplots(3, 1, sharex=True)
    for ax, key in zip(axes, _LABELS):
        if levels:
            ax.plot([p["level"] for p in levels], [p[key] for p in levels], "-", color="0.75", lw=1, zorder=1)
        for front, style in ((False, {"color": "0.6", "alpha": 0.3, "label": "dominated"}),
                             (True, {"color": "C0", "alpha": 1.0, "label": "non-dominated"})):
            sel = [p for p in levels if bool(p.get("pareto")) == front]
            if sel:
                ax.scatter([p["level"] for p in sel], [p[key] for p in sel], s=36, zorder=2, **style)
        if ref is not None:
            ax.scatter([1.0], [ref[key]], marker="*", s=160, zorder=3, alpha=1.0 if ref.get("pareto") else 0.35,
                       facecolor="none", edgecolor="C1", label=f"reference ({ref.get('source', '')})")
        ax.set_ylabel(_LABELS[key])
        ax.grid(True, alpha=0.35)
    axes[0].legend(loc="best", fontsize="small")
    axes[0].set_title("mixed designs on the nonlinear model vs the level", fontsize="medium")
    axes[-1].set_xlabel("level: allowed augmented H-infinity norm / the reference's")
    figs = [R.Figure(fig, "faded: dominated designs (another design is at least as good in all three metrics); "
                          "star: the reference design, at level 1")]
    fig = Figure(figsize=(6.4, 3.8))
    ax = fig.add_subplot(1, 1, 1)
    if levels:
        x = [p["level"] for p in levels]
        ax.plot(x, [p["level_absolute"] for p in levels], "k--", lw=1, zorder=3, label="level (bound)")
        ax.plot(x, [p["gamma_augmented"] for p in levels], "o-", color="C0", label="certified augmented norm")
    if ref is not None:
        ax.scatter([1.0], [ref["gamma_augmented"]], marker="*", s=160, color="C1", label="reference")
    ax.set_xlabel("level factor")
    ax.set_ylabel("augmented H-infinity norm")
    ax.grid(True, alpha=0.35)
    ax.legend(loc="best", fontsize="small")
    figs.append(R.Figure(fig, "the constraint of each mixed design and the certified norm it reached"))
    return figs


def level_rows(res: dict) -> list[dict]:
    """One table row per design of a level study.

    Parameters
    ----------
    res : dict
        The study's ``results.json`` content.

    Returns
    -------
    list of dict
    """
    rows = []
    for p in res["points"]:
        row = {"design": "reference (" + p.get("source", "") + ")" if p.get("reference") else "mixed",
               "level": p.get("level"), "level (absolute)": p.get("level_absolute"),
               "gamma augmented": p.get("gamma_augmented"), "H2 norm": p.get("h2")}
        row.update({_LABELS[m]: p.get(m) for m in _LABELS})
        row.update({"best start": p.get("best_start", ""), "error": p.get("error", ""),
                    "front": "" if p.get("error") else ("yes" if p.get("pareto") else "no")})
        rows.append(row)
    return rows
