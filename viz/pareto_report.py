"""HTML report of a Pareto study (``irod pareto``): explanation, 2-D projections, a rotatable 3-D view.

The 3-D view is an inline ``<canvas>`` drawn by a small self-contained script (no
library, no network), rotated by dragging the mouse; the canvas gets
``data-drawn="<points drawn>"`` once it has drawn (checked by the browser test).
With several scenarios the figures and the table show the scenario the front ranks
by (``ranked_scenario``); with several uncertain parameters there is one max
|sensitivity| column per parameter and the projections pair every two objectives.
"""

from __future__ import annotations

import itertools
import json
import os
from pathlib import Path

import numpy as np

from viz import report as R
from viz._files import write_text_atomic
from viz.study_common import finish as _finish
from viz.study_common import pct as _pct

__all__ = ["explain_pareto", "ranked_view", "scatter3d_html", "write_pareto_report"]

METRICS = ("rms_tracking_error", "max_abs_sensitivity", "control_energy")
METRIC_LABELS = {"rms_tracking_error": "RMS tracking error", "max_abs_sensitivity": "max |sensitivity|",
                 "control_energy": "control energy [J]"}
_BY = "max_abs_sensitivity_by_parameter"


def _columns(res: dict) -> list[str]:
    """The front's objectives (``front_columns``; one uncertain parameter: :data:`METRICS`)."""
    return list(res.get("front_columns") or METRICS)


def _label(col: str) -> str:
    if col.startswith("max_abs_sensitivity["):
        return f"max |sensitivity to {col[len('max_abs_sensitivity['):-1]}|"
    return METRIC_LABELS[col]


def _flat(m: dict) -> dict:
    """A metrics dict with ``max_abs_sensitivity[NAME]`` keys for each parameter's value."""
    return {**m, **{f"max_abs_sensitivity[{k}]": v for k, v in (m.get(_BY) or {}).items()}}


def ranked_view(res: dict) -> dict:
    """The results with each point's metrics those of the scenario the front ranks by.

    Parameters
    ----------
    res : dict
        A Pareto study's ``results.json`` content.

    Returns
    -------
    dict
        A copy whose points (and marks) carry the ranked scenario's metrics at the top level, with
        ``max_abs_sensitivity[NAME]`` keys per uncertain parameter (the input is not changed).
    """
    name = res.get("ranked_scenario")
    pts = []
    for p in res["points"]:
        m = p["scenarios"][name] if name and "scenarios" in p and not p.get("error") else {}
        pts.append(_flat({**p, **m}))
    return {**res, "points": pts, "marks": [_flat(m) for m in res.get("marks", [])]}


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
    cols = [_label(c) for c in _columns(res)]
    where = f" in scenario {res['ranked_scenario']}" if res.get("ranked_scenario") else ""
    out = [(f"{len(front)} of {len(ok)} designs are non-dominated{where} (no other design is at least as good "
            f"in {', '.join(cols[:-1])} and {cols[-1]}, and better in one).")]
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
    if len(cols) > 3:
        out.append(f"max |sensitivity| in these sentences is the first uncertain parameter's "
                   f"({res['uncertain_parameter']}); the table and the projections have every parameter's.")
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
    cols = _columns(res)
    for a, b in itertools.combinations(range(len(cols)), 2):
        ka, kb = cols[a], cols[b]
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
        for m in (m for m in res.get("marks", []) if ka in m and kb in m):
            ax.scatter([m[ka]], [m[kb]], marker="s" if m["source"] == "thesis" else "D", s=50,
                       color="C3" if m["source"] == "thesis" else "C2", label=m["label"])
        ax.set_xscale("log")
        ax.set_yscale("log")
        figs.append(_finish(fig, ax, _label(ka), _label(kb), f"{_label(kb)} vs {_label(ka)}",
                            "faded: dominated designs; squares: the thesis's figures "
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
        row.update({_label(m): p.get(m) for m in _columns(res)})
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
        res = ranked_view(res)
        why, rows, figs = explain_pareto(res), _weight_rows(res), []
        intro = (f"{res['title']}. Designs at a fixed mechanism ({res['mechanism']}), one per weight "
                 "combination, each run on the nonlinear model; axes of the 3-D view are log10 of the metrics, "
                 "scaled to the box.")
        if res.get("ranked_scenario"):
            intro += (f" Every design ran in each scenario ({', '.join(res['scenario_names'])}); the front, the "
                      f"figures and the table are scenario {res['ranked_scenario']}'s (irod pareto --scenario).")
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
