"""HTML reports of design-space studies: sweeps (``irod sweep``) and Pareto fronts (``irod pareto``).

Plots are matplotlib PNGs embedded by :mod:`viz.report`; the Pareto front
also gets an interactive 3-D view: an inline ``<canvas>`` drawn by a small
self-contained script (no library, no network), rotated by dragging the
mouse. The canvas gets ``data-drawn="<points drawn>"`` once it has drawn
(checked by the browser test). The explanatory paragraphs are computed from
the numbers of the study (:func:`explain_sweep`, :func:`explain_pareto`).
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from viz import report as R
from viz._files import write_text_atomic
from viz.items import FIGSIZE

__all__ = ["explain_pareto", "explain_sweep", "scatter3d_html", "write_pareto_report", "write_sweep_report"]

METRICS = ("rms_tracking_error", "max_abs_sensitivity", "control_energy")
METRIC_LABELS = {"rms_tracking_error": "RMS tracking error", "max_abs_sensitivity": "max |sensitivity|",
                 "control_energy": "control energy [J]"}


def _ok(points: list) -> list:
    return [p for p in points if p.get("gamma_augmented") is not None]


def _pct(a: float, b: float) -> str:
    return f"{100 * (b / a - 1):+.0f} %" if a else "n/a"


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
def _finish(fig, ax, xlabel: str, ylabel: str, title: str, caption: str) -> R.Figure:
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(True, alpha=0.35)
    ax.legend(loc="best", fontsize="small")
    return R.Figure(fig, caption)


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
    ax.plot(x, [p["sensitivity_part"] for p in pts], "d--", color="C1", label="sensitivity part ||W T_wz_b||")
    ax.axvline(b0, color="0.5", ls="--", lw=1)
    ax.set_yscale("log")
    figs.append(_finish(fig, ax, a, "certified norm", "parts of the augmented norm (augmented design)",
                          "Which part drives the optimum: the larger part sets the augmented norm."))
    return figs


def _sweep_figures_2d(res: dict) -> list:
    from matplotlib.figure import Figure

    (a, b) = (res["axes"][0]["name"], res["axes"][1]["name"])
    pts = _ok(res["points"])
    xs = sorted({p["params"][a] for p in pts})
    ys = sorted({p["params"][b] for p in pts})
    figs = []
    for key, title in (("gamma_augmented", "best gamma, sensitivity-augmented loop"),
                       ("gamma_nominal", "best gamma, nominal loop"),
                       ("sensitivity_part", "sensitivity part of the augmented norm")):
        Z = np.full((len(ys), len(xs)), np.nan)
        for p in pts:
            Z[ys.index(p["params"][b]), xs.index(p["params"][a])] = p[key]
        fig = Figure(figsize=FIGSIZE)
        ax = fig.add_subplot(1, 1, 1)
        if len(xs) > 1 and len(ys) > 1:
            cs = ax.contourf(xs, ys, np.log10(Z), levels=12, cmap="viridis")
            fig.colorbar(cs, ax=ax, label=f"log10 {key}")
        else:
            ax.scatter([p["params"][a] for p in pts], [p["params"][b] for p in pts], c=[p[key] for p in pts])
        ax.plot([p["params"][a] for p in pts], [p["params"][b] for p in pts], "k.", ms=3, label="grid points",
                clip_on=False)
        ax.plot(res["nominal"][a], res["nominal"][b], "wx", ms=10, mew=2, label="nominal", clip_on=False)
        if res["optimum"]["params"]:
            ax.plot(res["optimum"]["params"][a], res["optimum"]["params"][b], "r*", ms=16, clip_on=False,
                    label="optimum (" + res["optimum"]["source"].split(" (")[0] + ")")
        figs.append(_finish(fig, ax, a, b, title, ""))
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
    names = [a["name"] for a in res["axes"]]
    rows = [{**{n: p["params"][n] for n in names}, "gamma nominal": p.get("gamma_nominal"),
             "lower bound (nominal)": p.get("gamma_nominal_lower"),
             "gamma augmented": p.get("gamma_augmented"),
             "performance part": p.get("performance_part"), "sensitivity part": p.get("sensitivity_part"),
             "seconds": p.get("seconds", {}).get("total"), "error": p.get("error") or ""}
            for p in res["points"]]
    why = explain_sweep(res)
    secs = [
        R.Section("Achievable performance", [
            (f"{res['title']}. Swept: {', '.join(names)}; sensitivity weight {res['sensitivity_weight']:g} "
             f"on d/d{res['uncertain_parameter']}. Quick settings: {res['quick']}."), *figs]),
        R.Section("Why the optimum is where it is", why),
        R.Section("Points", [R.Table(rows, caption="every grid point (gammas certified)")]),
        R.Section("Run", [R.Table({**res["cache"], **res["timing_seconds"]},
                                  caption="points and wall time [s]")]),
        R.Section("Closing note", [why[min(1, len(why) - 1)]]),
    ]
    return R.write_report(path, f"{res['case']}: design sweep", secs,
                          intro="irod_mb sweep: the best nominal and sensitivity-augmented gammas over a "
                                "grid of mechanism parameters.")


# ------------------------------------------------------------------------------------------ Pareto
def _wtext(w: dict) -> str:
    return ", ".join(f"{k} = {v:.3g}" for k, v in w.items())


def _change(a: dict, b: dict, key: str, unit: str = "") -> str:
    """``a -> b unit (+x %)`` for metric ``key`` of two designs."""
    return f"{a[key]:.4g} -> {b[key]:.4g}{unit} ({_pct(a[key], b[key])})"


def _at_file_weights(ok: list, fw: dict) -> list:
    return [p for p in ok if not p.get("irod")
            and all(abs(p["weights"][k] / v - 1) < 1e-9 for k, v in fw.items())]


def explain_pareto(res: dict) -> list[str]:
    """Sentences on the energy trade-off, computed from a Pareto study's results.

    Parameters
    ----------
    res : dict
        A Pareto study's ``results.json`` content.

    Returns
    -------
    list of str
    """
    ok = [p for p in res["points"] if not p.get("error")]
    front = [p for p in ok if p.get("pareto")]
    if not front:
        return ["No point succeeded: no front to explain."]
    E, S, T = "control_energy", "max_abs_sensitivity", "rms_tracking_error"
    out = [(f"{len(front)} of {len(ok)} designs are non-dominated (no other design is at least as good in "
            "RMS tracking error, max |sensitivity| and control energy, and better in one).")]
    lo_e, lo_s, lo_r = (min(front, key=lambda p, k=k: p[k]) for k in (E, S, T))
    if lo_s is not lo_e:
        out.append(f"The cheapest design on the front ({_wtext(lo_e['weights'])}) uses {lo_e[E]:.4g} J with "
                   f"max |sensitivity| {lo_e[S]:.4g}; the most insensitive one ({_wtext(lo_s['weights'])}) "
                   f"lowers max |sensitivity| to {lo_s[S]:.4g} ({_pct(lo_e[S], lo_s[S])}) for "
                   f"{lo_s[E]:.4g} J ({_pct(lo_e[E], lo_s[E])} energy): that is what insensitivity costs in "
                   "energy.")
    else:
        out.append(f"One design ({_wtext(lo_e['weights'])}) has both the lowest energy ({lo_e[E]:.4g} J) and "
                   f"the lowest max |sensitivity| ({lo_e[S]:.4g}): no energy trade-off for insensitivity "
                   "on this grid.")
    if lo_r is not lo_e:
        out.append(f"The best tracking ({lo_r[T]:.4g} RMS, {_wtext(lo_r['weights'])}) costs {lo_r[E]:.4g} J "
                   f"({_pct(lo_e[E], lo_r[E])} against the cheapest design).")
    fw = res.get("file_weights", {})
    same = _at_file_weights(ok, fw)
    q = next((p for p in ok if p.get("irod")), None)
    if q is not None and same:
        f = same[0]
        out.append(f"IROD at the file's weights moves the mechanism to {_wtext(q['params'])}: RMS "
                   f"{_change(f, q, T)}, max |sensitivity| {_change(f, q, S)}, control energy "
                   f"{_change(f, q, E, ' J')} against the fixed nominal mechanism.")
    if same:
        p = same[0]
        out.append(f"At the pipeline file's weights ({_wtext(fw)}) the design is "
                   f"{'on' if p.get('pareto') else 'off'} the front: RMS {p[T]:.4g}, "
                   f"max |sensitivity| {p[S]:.4g}, energy {p[E]:.4g} J.")
    ours = {m.get("design"): m for m in res.get("marks", []) if m["source"] == "ours"}
    irod, ref = ours.get("irod"), ours.get("robust") or ours.get("nominal")
    if irod and ref:
        out.append(f"In the irod run, IROD used {irod[E]:.4g} J against {ref[E]:.4g} J for {ref['design']} "
                   f"({_pct(ref[E], irod[E])}), with RMS {irod[T]:.4g} vs {ref[T]:.4g} and max "
                   f"|sensitivity| {irod[S]:.4g} vs {ref[S]:.4g}.")
    return out


def _pareto_figures(res: dict) -> list:
    from matplotlib.figure import Figure

    ok = [p for p in res["points"] if not p.get("error")]
    figs = []
    for a, b in ((0, 1), (0, 2), (1, 2)):
        ka, kb = METRICS[a], METRICS[b]
        fig = Figure(figsize=(5.6, 3.8))
        ax = fig.add_subplot(1, 1, 1)
        for front, style in ((False, {"color": "0.6", "alpha": 0.3, "label": "dominated"}),
                             (True, {"color": "C0", "alpha": 1.0, "label": "non-dominated"})):
            sel = [p for p in ok if bool(p.get("pareto")) == front]
            if sel:
                ax.scatter([p[ka] for p in sel], [p[kb] for p in sel], s=36, **style)
        for p in ok:
            if p.get("irod"):
                ax.scatter([p[ka]], [p[kb]], marker="*", s=160, facecolor="none", edgecolor="C1",
                           label=f"IROD ({_wtext(p['params'])})")
        for m in res.get("marks", []):
            ax.scatter([m[ka]], [m[kb]], marker="s" if m["source"] == "thesis" else "D", s=50,
                       color="C3" if m["source"] == "thesis" else "C2", label=m["label"])
        ax.set_xscale("log")
        ax.set_yscale("log")
        figs.append(_finish(fig, ax, METRIC_LABELS[ka], METRIC_LABELS[kb], f"{METRIC_LABELS[kb]} vs "
                            f"{METRIC_LABELS[ka]}", "faded: dominated designs; squares: the thesis's figures "
                            "(its own model and weights), diamonds: our irod run"))
    return figs


_SCATTER_JS = r"""
(function () {
  var cv = document.getElementById("%(id)s"), data = %(data)s, ctx = cv.getContext("2d");
  var yaw = 0.7, pitch = 0.45, drag = null;
  var m = /yaw=(-?[0-9.]+)/.exec(window.location.hash);     // #yaw=1.2: initial rotation (tests, links)
  if (m) yaw = parseFloat(m[1]);
  function proj(p) {
    var x = p[0], y = p[1], z = p[2], c = Math.cos(yaw), s = Math.sin(yaw);
    var x1 = c * x - s * y, y1 = s * x + c * y, cp = Math.cos(pitch), sp = Math.sin(pitch);
    var y2 = cp * y1 - sp * z, z2 = sp * y1 + cp * z, k = Math.min(cv.width, cv.height) * 0.3;
    return [cv.width / 2 + k * x1, cv.height / 2 - k * z2, y2];
  }
  function line(a, b, col) {
    var p = proj(a), q = proj(b);
    ctx.strokeStyle = col; ctx.beginPath(); ctx.moveTo(p[0], p[1]); ctx.lineTo(q[0], q[1]); ctx.stroke();
  }
  function draw() {
    ctx.fillStyle = "#ffffff"; ctx.fillRect(0, 0, cv.width, cv.height);
    ctx.lineWidth = 1;
    var c = [-1, 1];
    for (var i = 0; i < 2; i++) for (var j = 0; j < 2; j++) {
      line([-1, c[i], c[j]], [1, c[i], c[j]], "#d0d0d0");
      line([c[i], -1, c[j]], [c[i], 1, c[j]], "#d0d0d0");
      line([c[i], c[j], -1], [c[i], c[j], 1], "#d0d0d0");
    }
    ctx.lineWidth = 2;
    var ax = [[1, -1, -1], [-1, 1, -1], [-1, -1, 1]], o = [-1, -1, -1];
    ctx.font = "12px sans-serif"; ctx.fillStyle = "#333";
    for (var a = 0; a < 3; a++) {
      line(o, ax[a], "#555");
      var t = proj([ax[a][0] * 1.15, ax[a][1] * 1.15, ax[a][2] * 1.15]);
      ctx.fillText(data.axes[a], t[0] - 20, t[1]);
    }
    var pts = data.points.map(function (p) { var q = proj(p.xyz); return {p: p, q: q}; });
    pts.sort(function (u, v) { return v.q[2] - u.q[2]; });
    var n = 0;
    pts.forEach(function (e) {
      var p = e.p, q = e.q;
      ctx.globalAlpha = p.kind === "dominated" ? 0.25 : 1.0;
      ctx.fillStyle = {front: "#1f77b4", dominated: "#888888", thesis: "#d62728", ours: "#2ca02c"}[p.kind];
      ctx.beginPath();
      if (p.kind === "thesis" || p.kind === "ours") ctx.rect(q[0] - 5, q[1] - 5, 10, 10);
      else ctx.arc(q[0], q[1], 5, 0, 2 * Math.PI);
      ctx.fill();
      if (p.kind !== "dominated") { ctx.fillStyle = "#222"; ctx.fillText(p.label, q[0] + 7, q[1] - 6); }
      n++;
    });
    ctx.globalAlpha = 1.0;
    var img = ctx.getImageData(0, 0, cv.width, cv.height).data, ink = 0;
    for (var k = 0; k < img.length; k += 16) if (img[k] < 240 || img[k + 1] < 240 || img[k + 2] < 240) ink++;
    cv.setAttribute("data-drawn", String(n));
    cv.setAttribute("data-ink", String(ink / (img.length / 16)));
  }
  cv.addEventListener("mousedown", function (e) { drag = [e.clientX, e.clientY, yaw, pitch]; });
  window.addEventListener("mouseup", function () { drag = null; });
  window.addEventListener("mousemove", function (e) {
    if (!drag) return;
    yaw = drag[2] + (e.clientX - drag[0]) * 0.01;
    pitch = Math.max(-1.5, Math.min(1.5, drag[3] + (e.clientY - drag[1]) * 0.01));
    draw();
  });
  draw();
})();
"""


def scatter3d_html(points: list[dict], axes: list[str], *, element_id: str = "pareto3d",
                   size=(640, 480)) -> str:
    """An inline ``<canvas>`` 3-D scatter plot, rotated by mouse drag (no library, no network).

    The page fragment ``#yaw=<rad>`` sets the initial rotation about the vertical axis.
    After drawing, the canvas carries ``data-drawn`` (markers drawn) and
    ``data-ink`` (fraction of sampled pixels that are not background).

    Parameters
    ----------
    points : list of dict
        ``{"xyz": [x, y, z] in [-1, 1], "label": str, "kind": "front"|"dominated"|"thesis"|"ours"}``.
    axes : list of 3 str
        Axis labels.
    element_id : str
        The canvas's HTML id.
    size : tuple of int
        Canvas width and height, pixels.

    Returns
    -------
    str
        The HTML fragment.
    """
    data = json.dumps({"points": points, "axes": list(axes)}).replace("</", "<\\/")
    js = _SCATTER_JS % {"id": element_id, "data": data}
    return (f'<canvas id="{element_id}" width="{int(size[0])}" height="{int(size[1])}" '
            'style="border:1px solid #ccc;cursor:grab" title="drag to rotate"></canvas>\n'
            f"<script>{js}</script>")


def _scatter_points(res: dict) -> list[dict]:
    ok = [p for p in res["points"] if not p.get("error")]
    rows = [(p[METRICS[0]], p[METRICS[1]], p[METRICS[2]],
             f"IROD, {_wtext(p['params'])}" if p.get("irod") else _wtext(p["weights"]),
             "front" if p.get("pareto") else "dominated") for p in ok]
    rows += [(m[METRICS[0]], m[METRICS[1]], m[METRICS[2]], m["label"], m["source"])
             for m in res.get("marks", [])]
    L = np.log10(np.array([r[:3] for r in rows], dtype=float))
    lo, hi = L.min(axis=0), L.max(axis=0)
    span = np.where(hi > lo, hi - lo, 1.0)
    X = 2 * (L - lo) / span - 1
    return [{"xyz": [float(v) for v in X[i]], "label": r[3], "kind": r[4]} for i, r in enumerate(rows)]


def _weight_rows(res: dict) -> list[dict]:
    rows = []
    for p in res["points"]:
        row = {**p["weights"], "mechanism": _wtext(p["params"]) if p.get("params") else "nominal",
               "design": "IROD" if p.get("irod") else "fixed mechanism"}
        row.update({METRIC_LABELS[m]: p.get(m) for m in METRICS})
        row.update({"gamma augmented": p.get("gamma_augmented"), "error": p.get("error", ""),
                    "front": "" if p.get("error") else ("yes" if p.get("pareto") else "no")})
        rows.append(row)
    return rows


def write_pareto_report(res: dict, path: str | os.PathLike) -> Path:
    """Write the Pareto report (3-D view, 2-D projections, explanation, table).

    Parameters
    ----------
    res : dict
        A Pareto study's ``results.json`` content.
    path : str or os.PathLike
        The HTML file to write (atomically).

    Returns
    -------
    Path
    """
    if res.get("variable") == "mixed_level":    # irod pareto --levels: over the mixed design's level
        from viz.pareto_levels import explain_levels, level_figures, level_rows

        why, rows, figs = explain_levels(res), level_rows(res), level_figures(res)
        intro = (f"{res['title']}. Mixed H2/H-infinity designs at the reference design's mechanism "
                 f"({res['mechanism']}), one per H-infinity level, each run on the nonlinear model; axes of the "
                 "3-D view are log10 of the metrics, scaled to the box.")
    else:
        why, rows, figs = explain_pareto(res), _weight_rows(res), []
        intro = (f"{res['title']}. Designs at a fixed mechanism ({res['mechanism']}), one per weight "
                 "combination, each run on the nonlinear model; axes of the 3-D view are log10 of the metrics, "
                 "scaled to the box.")
    secs = [
        R.Section("Trade-off", [intro, *why]),
        *([R.Section("Against the level", figs)] if figs else []),
        R.Section("2-D projections", _pareto_figures(res)),
        R.Section("Designs", [R.Table(rows, caption="every design of the study")]),
        R.Section("Run", [R.Table({**res["cache"], **res["timing_seconds"]},
                                  caption="points and wall time [s]")]),
        R.Section("Closing note", [why[1] if len(why) > 1 else why[0]]),
    ]
    page = R.render_report(f"{res['case']}: Pareto front", secs,
                           intro="irod_mb Pareto study: RMS tracking error, max |sensitivity| and control "
                                 "energy of designs over a grid of weights (drag the 3-D view to rotate it).")
    view = ('<section id="view3d"><h2>3-D view (drag to rotate)</h2>'
            + scatter3d_html(_scatter_points(res), [METRIC_LABELS[m] for m in METRICS]) + "</section>")
    page = page.replace("<nav>", view + "\n<nav>", 1)
    return write_text_atomic(Path(path), page)
