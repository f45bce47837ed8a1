"""Pipeline files: parsing, checks against the mechanism, and the CLI's refusal of bad ones."""

import pathlib

import pytest

from irod_mb.cli import main
from irod_mb.cases.pipeline_spec import PipelineError, read_pipeline


def _write(tmp_path: pathlib.Path, root: pathlib.Path, text: str) -> pathlib.Path:
    base = (root / "pipelines" / "harvester.toml").read_text()
    base = base.replace('mechanism = "../urdf/harvester.toml"', f'mechanism = "{root / "urdf" / "harvester.toml"}"')
    p = tmp_path / "case.toml"
    p.write_text(text(base) if callable(text) else text)
    return p


@pytest.mark.parametrize("case", ["harvester", "excavator"])
def test_shipped_pipelines_parse(root, case):
    spec = read_pipeline(root / "pipelines" / f"{case}.toml")
    assert spec.name == case
    lo, hi = spec.design_bounds
    assert lo < hi and spec.grid_check >= spec.grid_design


@pytest.mark.parametrize("edit, message", [
    (lambda s: s + "\n[[[broken", "malformed TOML"),
    (lambda s: s.replace('controls = ["F_cyl"]', 'controls = ["F_nope"]'), "unknown actuator 'F_nope'"),
    (lambda s: s.replace('sensor = "header_tip_z"', 'sensor = "tip_zz"', 1), "unknown sensor 'tip_zz'"),
    (lambda s: s.replace('minus = "terrain"', 'minus = "terain"', 1), "unknown signal 'terain'"),
    (lambda s: s.replace("bounds = [1.30, 1.75]", "bounds = [1.60, 1.75]"), "exclude the nominal LB"),
    (lambda s: s.replace('parameter = "LB"\nbounds', 'parameter = "LX"\nbounds'), "unknown parameter 'LX'"),
    (lambda s: s.replace("steady_after = 30.0", "steady_after = 90.0"), "steady_after"),
])
def test_bad_pipeline_files_are_refused(tmp_path, root, edit, message):
    p = _write(tmp_path, root, edit)
    with pytest.raises(PipelineError, match=message):
        read_pipeline(p)


def test_cli_refuses_bad_pipeline_and_writes_nothing(tmp_path, root, capsys):
    p = _write(tmp_path, root, lambda s: s.replace("bounds = [1.30, 1.75]", "bounds = [1.60, 1.75]"))
    out = tmp_path / "out"
    assert main(["run", str(p), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: ") and "exclude the nominal" in err[0]
    assert not out.exists()


def test_quick_overrides_keep_their_types(root):
    spec = read_pipeline(root / "pipelines" / "harvester.toml")
    full, quick = spec.settings(False), spec.settings(True)
    assert quick["duration"] == 25.0 and isinstance(quick["duration"], float)
    assert quick["grid_check"] == 9 and isinstance(quick["grid_check"], int)
    assert full["irod_bmi"] == "final" and quick["irod_bmi"] == "none"
    assert full["lower_bound"] == "nominal"      # a string setting is not turned into a bool
