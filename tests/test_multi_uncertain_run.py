"""A quick design run with two uncertain parameters, end to end (``pipelines/*_multi.toml``).

The run takes longer than the default test run's budget for one test (150 s), so it runs
with ``IROD_MULTI_RUN=1`` only; the file checks run always.
"""

from __future__ import annotations

import math
import os
import pathlib

import numpy as np
import pytest

from irod_mb.cases.pipeline import run_case
from irod_mb.cli import main
from irod_mb.control.sensitivity import sensitivity_closed_loop
from irod_mb.parallel import SerialExecutor

ROOT = pathlib.Path(__file__).resolve().parents[1]
CASE = "excavator_multi"
needs_time = pytest.mark.skipif(os.environ.get("IROD_MULTI_RUN") != "1",
                                reason="a quick multi-parameter run (minutes): set IROD_MULTI_RUN=1")


@pytest.mark.parametrize("case", ["harvester_multi", "excavator_multi"])
def test_multi_pipelines_pass_the_checks(tmp_path, capsys, case):
    assert main(["run", case, "--quick", "--check", "--out", str(tmp_path / "out")]) == 0
    assert "nothing computed" in capsys.readouterr().out


@pytest.fixture(scope="module")
def run():
    return run_case(CASE, quick=True, executor=SerialExecutor(), progress=False)


def _sigma_max_on_grid(sys, freqs) -> float:
    A, B, C, D = (np.asarray(getattr(sys, k)) for k in "ABCD")
    n = A.shape[0]
    return max(np.linalg.svd(C @ np.linalg.solve(1j * w * np.eye(n) - A, B) + D, compute_uv=False)[0]
               for w in freqs)


@needs_time
@pytest.mark.slow
def test_quick_multi_run_end_to_end(run):
    res, spec = run.results, run.spec
    names = list(spec.uncertain_parameters)
    assert names == ["MB", "IB"]
    assert [u["name"] for u in res["uncertain_parameters"]] == names
    assert res["uncertain_parameter"]["name"] == "MB"
    assert [u["sensitivity_weight"] for u in res["uncertain_parameters"]] == list(spec.sensitivity_weights)
    assert res["settings"]["grid_design"] == [2, 2] and res["settings"]["grid_check"] == [3, 3]
    for key, d in res["designs"].items():
        m = d["metrics"]
        by = m["max_abs_sensitivity_by_parameter"]
        assert list(by) == names and all(math.isfinite(v) and v > 0 for v in by.values()), key
        assert m["max_abs_sensitivity"] == by["MB"]
        assert d["certified"], key
        for name in names[1:]:                      # the second parameter's own +- runs
            assert f"{key}+{name}" in run.simulations and f"{key}-{name}" in run.simulations
    aug = {k: d["gamma_augmented"] for k, d in res["designs"].items()}
    assert aug["irod"] <= min(aug.values()) * (1 + 1e-6)        # IROD minimizes the augmented norm
    assert "MB x IB" in res["designs"]["robust"]["objective"] and " 4 " in res["designs"]["robust"]["objective"]


@needs_time
@pytest.mark.slow
def test_irod_gamma_is_the_three_block_loops_norm(run):
    """Independent check: a dense frequency grid of the augmented loop with both blocks."""
    d = run.designs["irod"]
    cm = run.models["irod"]
    assert len(cm.dplants) == 2
    loop = sensitivity_closed_loop(cm.plant, cm.dplants, d.controller, weights=list(run.spec.sensitivity_weights))
    assert loop.noutputs == 3 * cm.plant.nz
    poles = np.abs(np.linalg.eigvals(np.asarray(loop.A)))
    freqs = np.unique(np.concatenate([np.logspace(-3, 4, 1500), poles[(poles > 1e-3) & (poles < 1e4)]]))
    peak = _sigma_max_on_grid(loop, freqs)
    assert peak <= d.gamma_augmented * (1 + 1e-6)
    assert peak >= 0.97 * d.gamma_augmented
    one_block = sensitivity_closed_loop(cm.plant, cm.dplants[:1], d.controller, weights=[run.spec.sensitivity_weight])
    assert _sigma_max_on_grid(one_block, freqs) <= peak * (1 + 1e-9)   # a block more can only raise the norm
