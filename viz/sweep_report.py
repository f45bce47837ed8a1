"""HTML reports of design-space studies: sweeps (``irod sweep``) and Pareto fronts (``irod pareto``).

Plots are matplotlib PNGs embedded by :mod:`viz.report`; the Pareto front
also gets an interactive 3-D view: an inline ``<canvas>`` drawn by a small
self-contained script (no library, no network), rotated by dragging the
mouse. The canvas gets ``data-drawn="<points drawn>"`` once it has drawn
(checked by the browser test). The explanatory paragraphs are computed from
the numbers of the study (:func:`explain_sweep`, :func:`explain_pareto`).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from viz import report as R
from viz.items import FIGSIZE
from viz.study_common import finish as _finish
from viz.study_common import pct as _pct

__all__ = ["explain_pareto", "explain_sweep", "scatter3d_html", "write_pareto_report", "write_sweep_report"]


def _ok(points: list) -> list:
    return [p for p in points if p.get("gamma_augmented") is not None]


def explain_sweep(res: dict) -> list[str]:
    """Sentences on why the optimum sits where it does, computed from a sweep's results.

    Compares the two parts of the augmented norm (performance and
    sensitivity) at the nominal parameter value and at the optimum.

    Parameters
    ----------
    res : dict
        A sweep's ``results.json`` content.

    Returns
    -------
    list of str
    """
    pts = _ok(res["points"])
    if len(pts) < 2:
        return ["Fewer than two points succeeded: no trend to explain."]
    opt = res["optimum"]
    out = []
    for a in res["axes"]:
        name = a["name"]
        other = ""
        if len(res["axes"]) == 1:
            line = sorted(pts, key=lambda p: p["params"][name])
        else:
            other = next(b["name"] for b in res["axes"] if b["name"] != name)
            ov = opt["params"].get(other)
            near = min({p["params"][other] for p in pts}, key=lambda v: abs(v - ov))
            line = sorted([p for p in pts if p["params"][other] == near], key=lambda p: p["params"][name])
            if len(line) < 2:
                continue
        x = np.array([p["params"][name] for p in line])
        b0, bs = res["nominal"][name], opt["params"].get(name, x[0])
        f = {k: (lambda v, k=k, x=x, line=line: float(np.interp(v, x, [p[k] for p in line])))
             for k in ("performance_part", "sensitivity_part", "gamma_augmented", "gamma_nominal")}
        p0, s0, g0 = f["performance_part"](b0), f["sensitivity_part"](b0), f["gamma_augmented"](b0)
        ps, ss, gs = f["performance_part"](bs), f["sensitivity_part"](bs), f["gamma_augmented"](bs)
        dom0 = "sensitivity" if s0 > p0 else "performance"
        notes = [] if not other else [f"along {name}, {other} at its grid value nearest the optimum"]
        if not np.any(np.isclose(x, b0)):
            notes.append("values interpolated between grid points")
        where = f" ({'; '.join(notes)})" if notes else ""
        out.append(f"At the nominal {name} = {b0:.4g}{where} the {dom0} part sets the augmented norm: "
                   f"sensitivity part {s0:.4g}, performance part {p0:.4g}, augmented {g0:.4g}.")
        if abs(bs - b0) <= 1e-12 * max(1.0, abs(b0)):
            out.append(f"The optimum stays at the nominal {name}: moving it raises the augmented norm.")
            continue
        direction = "up" if bs > b0 else "down"
        falls = "sensitivity" if (ss - s0) / max(s0, 1e-300) < (ps - p0) / max(p0, 1e-300) else "performance"
        verb = "falls" if gs < g0 else "changes"
        who = (f"IROD moves {name} {direction}" if name == res.get("design_parameter")
               else f"The grid optimum has {name} {direction}")
        out.append(f"Moving {name} {direction} to {bs:.4g} ({opt['source']}) changes the sensitivity part "
                   f"{s0:.4g} -> {ss:.4g} ({_pct(s0, ss)}) and the performance part {p0:.4g} -> {ps:.4g} "
                   f"({_pct(p0, ps)}); the augmented norm {verb} {g0:.4g} -> {gs:.4g} ({_pct(g0, gs)}). "
                   f"{who} because the {falls} part falls faster that way.")
        n0, ns = f["gamma_nominal"](b0), f["gamma_nominal"](bs)
        nom = f"{n0:.4g} -> {ns:.4g} ({_pct(n0, ns)})"
        if abs(ns / n0 - 1) < abs(gs / g0 - 1) / 2:
            out.append(f"The nominal-loop optimum changes only {nom} over the same move: the gain is in "
                       "insensitivity, not in nominal tracking.")
        else:
            out.append(f"The nominal-loop optimum changes {nom} as well.")
        if bs in (float(x.min()), float(x.max())):
            g = [p["gamma_augmented"] for p in line]
            falling = g[-1] < g[-2] if bs == x.max() else g[0] < g[1]
            out.append(f"The optimum lies at the {'upper' if bs == x.max() else 'lower'} end of the swept "
                       f"range of {name}" + (": the augmented norm is still falling there, so the optimum is "
                                             "set by the bound of the range." if falling else "."))
    th = res.get("thesis") or {}
    name = res["axes"][0]["name"]
    if name == res.get("design_parameter"):
        if "delta_design_parameter" in th:
            d = th["delta_design_parameter"]
            out.append(f"The thesis moved {name} by {d:+.4g} (its model and weights differ from ours: "
                       "compare directions, not values).")
        elif "design_parameter_irod" in th:
            out.append(f"The thesis's IROD put {name} at {th['design_parameter_irod']:.4g}.")
    return out


# ------------------------------------------------------------------------------------------ figures
def _sweep_figures_1d(res: dict) -> list:
    from matplotlib.figure import Figure

    a = res["axes"][0]["name"]
    pts = sorted(_ok(res["points"]), key=lambda p: p["params"][a])
    x = [p["params"][a] for p in pts]
    opt, b0 = res["optimum"], res["nominal"][a]
    figs = []
    fig = Figure(figsize=FIGSIZE)
    ax = fig.add_subplot(1, 1, 1)
    ax.plot(x, [p["gamma_augmented"] for p in pts], "o-", label="best gamma, sensitivity-augmented loop")
    ax.plot(x, [p["gamma_nominal"] for p in pts], "s-", label="best gamma, nominal loop")
    for key, lab in (("gamma_augmented_lower", "lower bound (augmented)"),
                     ("gamma_nominal_lower", "lower bound (nominal)")):
        lb = [(p["params"][a], p[key]) for p in pts if p.get(key) is not None]
        if lb:
            ax.plot(*zip(*lb), "v", mfc="none", label=lab)
    ax.axvline(b0, color="0.5", ls="--", lw=1, label=f"nominal {a} = {b0:.4g}")
    if opt["params"]:
        ax.plot([opt["params"][a]], [opt["gamma_augmented"]], "*", ms=16, color="C3",
                label=f"optimum: {opt['source']}")
    ax.set_yscale("log")
    figs.append(_finish(fig, ax, a, "certified gamma", "achievable gamma along the sweep",
                          "Each point's designs are warm-started from its neighbour's; gammas are certified "
                          "H-infinity norms of the returned controllers."))
    fig = Figure(figsize=FIGSIZE)
    ax = fig.add_subplot(1, 1, 1)
    ax.plot(x, [p["gamma_augmented"] for p in pts], "o-", color="C0", label="augmented norm")
    ax.plot(x, [p["performance_part"] for p in pts], "^--", color="C2", label="performance part ||T_wz||")
    several = res.get("uncertain_parameters") or []
    ax.plot(x, [p["sensitivity_part"] for p in pts], "d--", color="C1",
            label="sensitivity part ||W T_wz_b||" + (" (all blocks)" if several else ""))
    for i, name in enumerate(several):     # one curve per uncertain parameter's block
        ax.plot(x, [p["sensitivity_part_by_parameter"][name] for p in pts], ":", marker="d", mfc="none",
                color=f"C{3 + i}", label=f"sensitivity part of {name} ||W_{name} T_wz_{name}||")
    ax.axvline(b0, color="0.5", ls="--", lw=1)
    ax.set_yscale("log")
    figs.append(_finish(fig, ax, a, "certified norm", "parts of the augmented norm (augmented design)",
                          "Which part drives the optimum: the larger part sets the augmented norm."))
    return figs


def _value(p: dict, key: str) -> float:
    """A point's ``key``; ``sensitivity_part[NAME]`` is NAME's entry of ``sensitivity_part_by_parameter``."""
    if key.startswith("sensitivity_part["):
        return p["sensitivity_part_by_parameter"][key[len("sensitivity_part["):-1]]
    return p[key]


def _sweep_figures_2d(res: dict) -> list:
    from matplotlib.figure import Figure

    (a, b) = (res["axes"][0]["name"], res["axes"][1]["name"])
    pts = _ok(res["points"])
    xs = sorted({p["params"][a] for p in pts})
    ys = sorted({p["params"][b] for p in pts})
    figs = []
    maps = [("gamma_augmented", "best gamma, sensitivity-augmented loop"),
            ("gamma_nominal", "best gamma, nominal loop"),
            ("sensitivity_part", "sensitivity part of the augmented norm")]
    maps += [(f"sensitivity_part[{n}]", f"sensitivity part of {n}'s block") for n in res.get("uncertain_parameters") or []]
    for key, title in maps:
        Z = np.full((len(ys), len(xs)), np.nan)
        for p in pts:
            Z[ys.index(p["params"][b]), xs.index(p["params"][a])] = _value(p, key)
        fig = Figure(figsize=FIGSIZE)
        ax = fig.add_subplot(1, 1, 1)
        if len(xs) > 1 and len(ys) > 1:
            cs = ax.contourf(xs, ys, np.log10(Z), levels=12, cmap="viridis")
            fig.colorbar(cs, ax=ax, label=f"log10 {key}")
        else:
            ax.scatter([p["params"][a] for p in pts], [p["params"][b] for p in pts], c=[_value(p, key) for p in pts])
        ax.plot([p["params"][a] for p in pts], [p["params"][b] for p in pts], "k.", ms=3, label="grid points",
                clip_on=False)
        ax.plot(res["nominal"][a], res["nominal"][b], "wx", ms=10, mew=2, label="nominal", clip_on=False)
        if res["optimum"]["params"]:
            ax.plot(res["optimum"]["params"][a], res["optimum"]["params"][b], "r*", ms=16, clip_on=False,
                    label="optimum (" + res["optimum"]["source"].split(" (")[0] + ")")
        figs.append(_finish(fig, ax, a, b, title, ""))
    return figs


def _weights_text(res: dict) -> str:
    several = res.get("sensitivity_weights")
    if not several:
        return f"sensitivity weight {res['sensitivity_weight']:g} on d/d{res['uncertain_parameter']}"
    return ("one sensitivity block per uncertain parameter, weights "
            + ", ".join(f"{w:g} on d/d{n}" for n, w in several.items())
            + " (the sensitivity part is the norm of all blocks together)")


_NL_LABELS = {"rms_tracking_error": "RMS tracking error", "max_abs_sensitivity": "max |sensitivity|",
              "control_energy": "control energy [J]"}


def _nl_columns(res: dict) -> list[str]:
    """The nonlinear metrics of a ``--nonlinear`` sweep (``metric_best``'s keys), else none."""
    return list(res.get("metric_best") or [])


def _nl_value(p: dict, res: dict, col: str):
    """A point's nonlinear metric ``col`` in the ranked scenario (None where it has none)."""
    m = p.get("scenarios", {}).get(res["ranked_scenario"], {}) if res.get("ranked_scenario") else p
    if col.startswith("max_abs_sensitivity["):
        return (m.get("max_abs_sensitivity_by_parameter") or {}).get(col[len("max_abs_sensitivity["):-1])
    return m.get(col)


def _nl_label(col: str) -> str:
    if col.startswith("max_abs_sensitivity["):
        return f"max |sensitivity to {col[len('max_abs_sensitivity['):-1]}|"
    return _NL_LABELS[col]


def _nonlinear_figures(res: dict) -> list:
    """One figure of the ranked scenario's nonlinear metrics along the grid (1-D: a panel each; 2-D: a map each)."""
    from matplotlib.figure import Figure

    cols = _nl_columns(res)
    pts = [p for p in _ok(res["points"]) if _nl_value(p, res, cols[0]) is not None] if cols else []
    if not pts:
        return []
    where = f"scenario {res['ranked_scenario']}" if res.get("ranked_scenario") else "the pipeline's scenario"
    a = res["axes"][0]["name"]
    if len(res["axes"]) == 1:
        pts = sorted(pts, key=lambda p: p["params"][a])
        fig = Figure(figsize=(FIGSIZE[0], 1.0 + 1.8 * len(cols)))
        for i, c in enumerate(cols):
            ax = fig.add_subplot(len(cols), 1, i + 1)
            ax.plot([p["params"][a] for p in pts], [_nl_value(p, res, c) for p in pts], "o-", color=f"C{i}")
            ax.axvline(res["nominal"][a], color="0.5", ls="--", lw=1)
            ax.set_ylabel(_nl_label(c), fontsize="small")
            ax.grid(True, alpha=0.35)
        ax.set_xlabel(a)
        fig.axes[0].set_title(f"the augmented design on the nonlinear model, {where}")
        return [R.Figure(fig, "Each point's augmented design run on the nonlinear model (irod sweep --nonlinear).")]
    b = res["axes"][1]["name"]
    figs = []
    for c in cols:
        fig = Figure(figsize=FIGSIZE)
        ax = fig.add_subplot(1, 1, 1)
        sc = ax.scatter([p["params"][a] for p in pts], [p["params"][b] for p in pts],
                        c=[_nl_value(p, res, c) for p in pts], s=60, cmap="viridis", label="grid points")
        fig.colorbar(sc, ax=ax, label=_nl_label(c))
        figs.append(_finish(fig, ax, a, b, f"{_nl_label(c)}, {where}", ""))
    return figs


def write_sweep_report(res: dict, path: str | os.PathLike) -> Path:
    """Write the sweep report (figures, explanation, table, timing).

    Parameters
    ----------
    res : dict
        A sweep's ``results.json`` content.
    path : str or os.PathLike
        The HTML file to write (atomically).

    Returns
    -------
    Path
    """
    figs = _sweep_figures_1d(res) if len(res["axes"]) == 1 else _sweep_figures_2d(res)
    figs += _nonlinear_figures(res)
    names = [a["name"] for a in res["axes"]]
    rows = [{**{n: p["params"][n] for n in names}, "gamma nominal": p.get("gamma_nominal"),
             "lower bound (nominal)": p.get("gamma_nominal_lower"),
             "gamma augmented": p.get("gamma_augmented"),
             "performance part": p.get("performance_part"), "sensitivity part": p.get("sensitivity_part"),
             **{f"sensitivity part, {n}": (p.get("sensitivity_part_by_parameter") or {}).get(n)
                for n in res.get("uncertain_parameters") or []},
             **{_nl_label(c): _nl_value(p, res, c) for c in _nl_columns(res)},
             "seconds": p.get("seconds", {}).get("total"), "error": p.get("error") or p.get("nonlinear_error") or ""}
            for p in res["points"]]
    why = explain_sweep(res)
    secs = [
        R.Section("Achievable performance", [
            (f"{res['title']}. Swept: {', '.join(names)}; {_weights_text(res)}. Quick settings: {res['quick']}."),
            *figs]),
        R.Section("Why the optimum is where it is", why),
        R.Section("Points", [R.Table(rows, caption="every grid point (gammas certified)")]),
        R.Section("Run", [R.Table({**res["cache"], **res["timing_seconds"]},
                                  caption="points and wall time [s]")]),
        R.Section("Closing note", [why[min(1, len(why) - 1)]]),
    ]
    return R.write_report(path, f"{res['case']}: design sweep", secs,
                          intro="irod_mb sweep: the best nominal and sensitivity-augmented gammas over a "
                                "grid of mechanism parameters.")


from viz.pareto_report import explain_pareto, scatter3d_html, write_pareto_report  # noqa: E402  (the Pareto half)
