"""Operating-point joint targets and guesses outside the URDF limits are refused when the spec is loaded."""

from __future__ import annotations

import json

import pytest
from mech_helpers import ALL_SPECS, ROOT, spec_ids
from pendulum_specs import write_pendulum

from irod_mb.cli import main
from irod_mb.multibody.errors import SpecError
from irod_mb.multibody.mechanism import load_mechanism
from irod_mb.multibody.operating import find_operating_point

_HOLD = 'free_inputs = ["tau"]\n'


def test_target_outside_limit_refused(tmp_path):
    """The issue's case: a target of 1.6 rad on a joint limited to [-1, 1]."""
    path = write_pendulum(tmp_path, limits=(-1.0, 1.0), op="targets = { hinge = 1.6 }\n" + _HOLD)
    with pytest.raises(SpecError, match=r"\[operating_point\] targets: joint 'hinge' = 1.6 is outside its URDF "
                                        r"limits \[-1, 1\] \(pendulum.urdf\); give a value inside") as exc:
        load_mechanism(path)
    assert exc.value.key == "hinge" and exc.value.path == path


def test_guess_outside_limit_refused(tmp_path):
    path = write_pendulum(tmp_path, limits=(-1.0, 1.0), op="targets = { hinge = 0.5 }\n" + _HOLD +
                          "guess = { hinge = -1.25 }\n")
    with pytest.raises(SpecError, match=r"guess: joint 'hinge' = -1.25 is outside its URDF limits \[-1, 1\]"):
        load_mechanism(path)


@pytest.mark.parametrize("value", [-1.0, 0.0, 1.0])
def test_targets_inside_or_on_the_limit_accepted(tmp_path, value):
    mech = load_mechanism(write_pendulum(tmp_path, limits=(-1.0, 1.0), op=f"targets = {{ hinge = {value} }}\n"
                                         + _HOLD))
    assert mech.joint_limits == {"hinge": (-1.0, 1.0)}
    assert find_operating_point(mech).joint_values["hinge"] == pytest.approx(value, abs=1e-12)


def test_joint_without_usable_limits_not_checked(tmp_path):
    """lower = upper = 0 (what a URDF gives when it omits them) means no limit."""
    mech = load_mechanism(write_pendulum(tmp_path, limits=(0.0, 0.0), op="targets = { hinge = 2.5 }\n" + _HOLD))
    assert mech.joint_limits == {}


def test_sensor_targets_not_checked_at_load(tmp_path):
    """A sensor target is not a joint value; only joint names are checked when the spec is read."""
    load_mechanism(write_pendulum(tmp_path, limits=(-1.0, 1.0), op="targets = { angle = 1.6 }\n" + _HOLD))


@pytest.mark.parametrize("spec", ALL_SPECS, ids=spec_ids(ALL_SPECS))
def test_shipped_specs_inside_their_limits(spec):
    mech = load_mechanism(spec)
    op = mech.spec.operating_point
    for name, value in {**op.guess, **op.targets}.items():
        if name in mech.joint_limits:
            lo, hi = mech.joint_limits[name]
            assert lo <= value <= hi


@pytest.mark.parametrize("pipeline", sorted((ROOT / "pipelines").glob("*.toml")), ids=lambda p: p.stem)
def test_shipped_pipelines_load(pipeline):
    from irod_mb.cases.pipeline_spec import read_pipeline

    read_pipeline(pipeline)


def test_cli_one_error_line(tmp_path, capsys):
    path = write_pendulum(tmp_path, limits=(-1.0, 1.0), op="targets = { hinge = 1.6 }\n" + _HOLD)
    assert main(["linearize", str(path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: ") and "outside its URDF limits [-1, 1]" in err[0]


def test_cli_notes_a_solved_joint_outside_its_limits(tmp_path, capsys):
    """A sensor target is not checked at load; the solved pose outside the limits is reported by irod linearize."""
    path = write_pendulum(tmp_path, limits=(-1.0, 1.0), damping=0.5, op="targets = { angle = 1.2 }\n" + _HOLD)
    assert main(["linearize", str(path), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)["operating_point"]["outside_limits"]
    assert out == {"hinge": [pytest.approx(1.2, abs=1e-12), -1.0, 1.0]}
    assert main(["linearize", str(path)]) == 0
    assert "note: joint hinge = 1.2 at the operating point is outside its URDF limits [-1, 1]" in capsys.readouterr().out
    assert main(["linearize", str(write_pendulum(tmp_path, damping=0.5, op="targets = { angle = 1.2 }\n" + _HOLD)),
                 "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["operating_point"]["outside_limits"] == {}
