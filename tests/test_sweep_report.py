"""Sweep and Pareto reports from synthetic results: computed explanations, 1-D and 2-D figures.

The explanation sentences must follow the numbers: with a sensitivity part
that falls as the parameter grows, the sweep report says the optimum moves
up because the sensitivity part falls; reversing the trend reverses the
sentence. The Pareto explanation quotes the energy of the cheapest and of the
most insensitive front design.
"""

from __future__ import annotations

import re

import numpy as np
import pytest

from viz.sweep_report import (
    explain_pareto,
    explain_sweep,
    scatter3d_html,
    write_pareto_report,
    write_sweep_report,
)


def _sweep(trend: float, two_d: bool = False) -> dict:
    xs = np.linspace(1.3, 1.75, 6)
    ys = [0.5, 1.0] if two_d else [None]
    pts = []
    for y in ys:
        for x in xs:
            s = 10.0 * np.exp(trend * (x - 1.3)) * (1 if y is None else y)
            p = 2.0 + 0.1 * (x - 1.3)
            params = {"LB": float(x)} if y is None else {"LB": float(x), "MB": y}
            pts.append({"params": params, "key": str(params), "gamma_nominal": p - 0.05, "gamma_nominal_lower": None,
                        "gamma_augmented": float(np.hypot(p, s)), "performance_part": p, "sensitivity_part": float(s),
                        "seconds": {"total": 1.0}, "error": ""})
    best = min(pts, key=lambda q: q["gamma_augmented"])
    axes = [{"name": "LB", "lo": 1.3, "hi": 1.75, "n": 6, "spacing": "lin"}]
    nominal = {"LB": 1.541}
    if two_d:
        axes.append({"name": "MB", "lo": 0.5, "hi": 1.0, "n": 2, "spacing": "lin"})
        nominal["MB"] = 1.0
    return {"kind": "sweep", "case": "toy", "title": "toy sweep", "quick": True, "design_parameter": "LB",
            "uncertain_parameter": "LB", "sensitivity_weight": 1.0, "axes": axes, "nominal": nominal, "points": pts,
            "optimum": {"source": "grid minimum of gamma_augmented", "params": dict(best["params"]),
                        "gamma_augmented": best["gamma_augmented"]},
            "thesis": {"delta_design_parameter": -0.0636}, "cache": {"computed": len(pts), "reused": 0, "stale": 0},
            "timing_seconds": {"wall": 1.0}, "failed": []}


def test_explain_sweep_follows_the_numbers():
    up = " ".join(explain_sweep(_sweep(-4.0)))
    assert "IROD moves LB up because the sensitivity part falls" in up
    assert "upper end of the swept range" in up and "still falling" in up
    assert "-0.0636" in up
    down = " ".join(explain_sweep(_sweep(+4.0)))
    assert "IROD moves LB down" in down and "lower end" in down
    # the quoted optimum is the grid minimum, formatted from the data
    r = _sweep(-4.0)
    assert f"{r['optimum']['gamma_augmented']:.4g}" in up


@pytest.mark.parametrize("two_d", [False, True])
def test_write_sweep_report(tmp_path, two_d):
    out = write_sweep_report(_sweep(-4.0, two_d), tmp_path / "report.html")
    html = out.read_text()
    n_img = len(re.findall(r'<img [^>]*src="data:image/png;base64,', html))
    assert n_img == (3 if two_d else 2)
    assert "Why the optimum is where it is" in html and "Closing note" in html


def _pareto() -> dict:
    w = [10.0, 100.0, 1000.0, 100.0]
    metrics = [(0.02, 6e-5, 1.0e4), (0.01, 2e-5, 1.2e4), (0.005, 1e-5, 1.5e4), (0.03, 7e-5, 1.3e4)]
    pts = [{"key": f"k{i}", "weights": {"sensitivity_weight": w[i]}, "rms_tracking_error": m[0],
            "max_abs_sensitivity": m[1], "control_energy": m[2], "gamma_augmented": 1.0, "error": "",
            "pareto": i < 3} for i, m in enumerate(metrics)]
    return {"kind": "pareto", "case": "toy", "title": "toy", "quick": True, "axes": [], "mechanism": "nominal",
            "file_weights": {"sensitivity_weight": 100.0}, "points": pts,
            "marks": [{"label": "thesis irod", "source": "thesis", "design": "irod", "rms_tracking_error": 1.3,
                       "max_abs_sensitivity": 8e-5, "control_energy": 6e5},
                      {"label": "ours (robust, irod run)", "source": "ours", "design": "robust", "rms_tracking_error": 0.02,
                       "max_abs_sensitivity": 3e-5, "control_energy": 1.0e4},
                      {"label": "ours (irod, irod run)", "source": "ours", "design": "irod", "rms_tracking_error": 0.01,
                       "max_abs_sensitivity": 1e-5, "control_energy": 1.21e4}],
            "cache": {"computed": 4, "reused": 0, "stale": 0}, "timing_seconds": {"wall": 1.0}, "failed": []}


def test_explain_pareto_quotes_the_trade_off():
    text = " ".join(explain_pareto(_pareto()))
    assert "3 of 4 designs are non-dominated" in text
    assert "uses 1e+04 J" in text and "1.5e+04 J (+50 % energy)" in text and "(-83 %)" in text
    assert "At the pipeline file's weights (sensitivity_weight = 100) the design is on the front" in text
    assert "IROD used 1.21e+04 J against 1e+04 J for robust (+21 %)" in text


def test_write_pareto_report_and_canvas(tmp_path):
    html = write_pareto_report(_pareto(), tmp_path / "p.html").read_text()
    assert len(re.findall(r'src="data:image/png;base64,', html)) == 3
    m = re.search(r'var cv = document.getElementById\("pareto3d"\), data = (\{.*?\}), ctx', html, re.DOTALL)
    import json

    data = json.loads(m.group(1).replace("<\\/", "</"))
    kinds = [p["kind"] for p in data["points"]]
    assert kinds == ["front", "front", "front", "dominated", "thesis", "ours", "ours"]
    xyz = np.array([p["xyz"] for p in data["points"]])
    assert xyz.min() == pytest.approx(-1) and xyz.max() == pytest.approx(1)
    assert "</script>" not in scatter3d_html([{"xyz": [0, 0, 0], "label": "</script>", "kind": "front"}],
                                             ["a", "b", "c"]).split("<script>")[1][:-len("</script>")]


@pytest.mark.parametrize("two_d", [False, True])
def test_write_sweep_report_of_two_uncertain_parameters(tmp_path, two_d):
    res = _sweep(-4.0, two_d)
    res.update(uncertain_parameters=["LB", "k_tire"], sensitivity_weights={"LB": 1.0, "k_tire": 3.2e5})
    for p in res["points"]:
        s = p["sensitivity_part"]
        p["sensitivity_part_by_parameter"] = {"LB": 0.8 * s, "k_tire": 0.5 * s}
    html = write_sweep_report(res, tmp_path / "report.html").read_text()
    n_img = len(re.findall(r'<img [^>]*src="data:image/png;base64,', html))
    assert n_img == (5 if two_d else 2)          # 2-D: a map of each block's part besides the three
    assert "sensitivity part, k_tire" in html and "320000 on d/dk_tire" in html


@pytest.mark.parametrize("two_d", [False, True])
def test_write_sweep_report_with_nonlinear_metrics_of_a_ranked_scenario(tmp_path, two_d):
    res = _sweep(-4.0, two_d)
    cols = ("rms_tracking_error", "max_abs_sensitivity", "control_energy")
    for k, p in enumerate(res["points"]):
        first = dict(zip(cols, (1.0 + k, 2.0 + k, 3.0 + k)))
        p.update(first, scenarios={"a": first, "b": dict(zip(cols, (100.0 + k, 200.0, 300.0)))})
    res.update(metric_best={c: res["points"][0]["key"] for c in cols}, scenario_names=["a", "b"],
               ranked_scenario="b")
    html = write_sweep_report(res, tmp_path / "report.html").read_text()
    n_img = len(re.findall(r'<img [^>]*src="data:image/png;base64,', html))
    assert n_img == (3 + 3 if two_d else 2 + 1)      # 2-D: a map per metric; 1-D: one figure of panels
    for k in range(len(res["points"])):                # the table shows scenario b's RMS values
        assert f'<td class="num">{100 + k}</td>' in html
