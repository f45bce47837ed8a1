"""End-to-end design runs (``irod run harvester|excavator --quick``).

Each case runs once per module through the command line. The tests check the
output files, recompute every reported gamma independently from the stored
controller, check the physics contracts (constraint drift, small-input
agreement with the linear model), compare the summary with the golden file
in ``tests/golden/<case>_quick.json`` and look at the pages in Chromium.
Set ``IROD_UPDATE_GOLDEN=1`` to rewrite a golden file (only in a commit that
says why the figures moved).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from irod_mb.cases.casestudy import CaseStudy
from irod_mb.cli import main
from irod_mb.control.norms import hinf_norm
from irod_mb.cases.pipeline_spec import read_pipeline
from irod_mb.control.sensitivity import Controller, closed_loop, sensitivity_closed_loop

CASES = ("harvester", "excavator")

#: Golden figures and their tolerances: (json path, relative tolerance, absolute tolerance).
GOLDEN_FIELDS = [
    *[(("designs", d, "gamma"), 0.03, 0.0) for d in ("nominal", "robust", "irod")],
    *[(("designs", d, "gamma_augmented"), 0.03, 0.0) for d in ("nominal", "robust", "irod")],
    *[(("designs", d, "metrics", "rms_tracking_error"), 0.10, 0.0) for d in ("nominal", "robust", "irod")],
    *[(("designs", d, "metrics", "max_abs_sensitivity"), 0.15, 0.0) for d in ("nominal", "robust", "irod")],
    *[(("designs", d, "metrics", "control_energy"), 0.10, 0.0) for d in ("nominal", "robust", "irod")],
    (("designs", "irod", "design_value"), 0.0, 0.03),
]


@pytest.fixture(scope="module", params=CASES)
def run(request, tmp_path_factory):
    case = request.param
    out = tmp_path_factory.mktemp(case) / "out"
    assert main(["run", case, "--quick", "--out", str(out)]) == 0
    res = json.loads((out / "results.json").read_text())
    return case, out, res


def _get(d, path):
    for k in path:
        d = d[k]
    return d


def _summary(res: dict) -> dict:
    p = res["design_parameter"]["name"]
    out = {"designs": {}}
    for k, d in res["designs"].items():
        out["designs"][k] = {"gamma": d["gamma"], "gamma_augmented": d["gamma_augmented"],
                             "design_value": d["parameters"][p], "metrics": d["metrics"]}
    return out


def test_outputs_are_written(run):
    case, out, res = run
    assert {p.name for p in out.iterdir()} >= {"results.json", "report.html", "animation.html"}
    assert set(res["designs"]) == {"nominal", "robust", "irod"}
    assert res["thesis"]["table"], "the thesis table is printed beside ours"
    for k, d in res["designs"].items():
        assert d["certified"] and d["spectral_abscissa"] < 0, k
        assert d["gamma_lower"] <= d["gamma"] * (1 + 1e-6), k


def test_irod_is_at_least_as_good_in_the_augmented_gamma(run):
    _, _, res = run
    g = {k: d["gamma_augmented"] for k, d in res["designs"].items()}
    assert g["irod"] <= min(g["nominal"], g["robust"]) * (1 + 1e-6), g
    lo, hi = res["design_parameter"]["bounds"]
    assert lo <= res["designs"]["irod"]["parameters"][res["design_parameter"]["name"]] <= hi


def test_gammas_recomputed_from_the_controllers(root, run):
    """Independent check: rebuild each design's plant and closed loop from results.json alone."""
    case, _, res = run
    spec = read_pipeline(root / "pipelines" / f"{case}.toml")
    study = CaseStudy(spec)
    for key, d in res["designs"].items():
        cm = study.model_at(d["parameters"])
        K = Controller(**{k: np.array(v) for k, v in d["controller"].items()})
        T = sensitivity_closed_loop(cm.plant, [cm.dplant], K, [spec.sensitivity_weight])
        assert hinf_norm(T) == pytest.approx(d["gamma_augmented"], rel=1e-5), key
        assert hinf_norm(closed_loop(cm.plant, K)) == pytest.approx(d["gamma_nominal_loop"], rel=1e-5), key


def test_nonlinear_runs_keep_the_loops_closed_and_match_the_linear_model(run):
    _, _, res = run
    for k, d in res["designs"].items():
        assert d["metrics"]["constraint_drift"] < 1e-6, k
    assert res["linear_check"]["max_relative_error"] < 1e-2


def test_golden_summary(root, run):
    case, _, res = run
    path = root / "tests" / "golden" / f"{case}_quick.json"
    summary = _summary(res)
    if os.environ.get("IROD_UPDATE_GOLDEN") == "1":
        path.write_text(json.dumps(summary, indent=2) + "\n")
    golden = json.loads(path.read_text())
    moved = []
    for field, rtol, atol in GOLDEN_FIELDS:
        a, b = _get(summary, field), _get(golden, field)
        if not abs(a - b) <= atol + rtol * abs(b):
            moved.append(f"{'/'.join(field)}: {a:.6g} vs golden {b:.6g} (rtol {rtol}, atol {atol})")
    assert not moved, "figures moved beyond tolerance:\n" + "\n".join(moved)


def test_golden_check_can_fail(root):
    """The comparison is real: a summary with one figure moved by 20 % is refused."""
    golden = json.loads((root / "tests" / "golden" / "harvester_quick.json").read_text())
    moved = json.loads(json.dumps(golden))
    moved["designs"]["irod"]["gamma"] *= 1.2
    field, rtol, atol = GOLDEN_FIELDS[2]
    a, b = _get(moved, field), _get(golden, field)
    assert not abs(a - b) <= atol + rtol * abs(b)


@pytest.mark.browser
def test_pages_render_in_chromium(run, tmp_path):
    from viz import browser

    if browser.find_chromium() is None:
        pytest.skip("Chromium is not installed (sh viz/install_browser.sh)")
    case, out, _ = run
    frames = browser.animation_frames(out / "animation.html", [0.5, 4.0], tmp_path)
    a, b = (browser.load_image(f) for f in frames)
    assert not browser.is_blank(browser.center_region(a)), "the scene is drawn"
    assert browser.changed_fraction(browser.center_region(a), browser.center_region(b)) > 0.002
    dom = browser.dump_dom(out / "report.html")
    assert 'data-images-ok="' in dom
    ok = dom.split('data-images-ok="')[1].split('"')[0]
    n_ok, n_all = map(int, ok.split("/"))
    assert n_all >= 5 and n_ok == n_all


def test_library_never_imports_viz():
    code = ("import sys, irod_mb.cases.pipeline, irod_mb.cases.casestudy, irod_mb.cases.simulate, irod_mb.control.design, "
            "irod_mb.cli.run; bad = [m for m in sys.modules if m == 'viz' or m.startswith('viz.')]; "
            "sys.exit(1 if bad else 0)")
    assert subprocess.run([sys.executable, "-c", code], check=False).returncode == 0


def test_scenario_out_of_range_is_refused_and_writes_nothing(root, tmp_path, capsys):
    text = (root / "pipelines" / "harvester.toml").read_text()
    text = text.replace('mechanism = "../urdf/harvester.toml"', f'mechanism = "{root / "urdf" / "harvester.toml"}"')
    text = text.replace("amplitude = 1.0 ", "amplitude = 30.0 ")
    p = tmp_path / "big.toml"
    p.write_text(text)
    out = tmp_path / "out"
    assert main(["run", str(p), "--quick", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: ") and "range" in err[0]
    assert not out.exists()
