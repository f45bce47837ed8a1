"""``irod linearize``: JSON contract and one-line errors."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from mech_helpers import FOURBAR, FOURBAR_FLOATING, ROOT, fourbar_variant

from irod_mb.cli import main
from irod_mb.multibody.linearize import linearize
from irod_mb.multibody.mechanism import load_mechanism
from irod_mb.multibody.operating import find_operating_point

KEYS = {"order", "A", "B", "C", "D", "state_names", "input_names", "output_names", "eigenvalues",
        "operating_point"}


def run_json(capsys, *args):
    assert main(["linearize", *map(str, args), "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_json_keys_and_values(capsys):
    doc = run_json(capsys, FOURBAR_FLOATING)
    assert KEYS <= set(doc)
    mech = load_mechanism(FOURBAR_FLOATING)
    lm = linearize(mech, find_operating_point(mech))
    assert doc["order"] == lm.order == 4
    assert np.allclose(doc["A"], lm.A, rtol=0, atol=0)
    assert doc["state_names"] == list(lm.state_names)
    assert doc["input_names"] == ["tau_crank", "ground", "ground_rate"]
    ev = np.array(doc["eigenvalues"])
    assert ev.shape == (4, 2)
    assert np.allclose(np.sort(ev[:, 0] + 1j * ev[:, 1]), np.sort(np.linalg.eigvals(lm.A)))
    op = doc["operating_point"]
    assert set(op["q"]) == set(mech.joint_names) and op["q"]["crank"] == pytest.approx(-1.2)
    assert set(op["u"]) == {"tau_crank"}
    assert {"constraint", "equilibrium"} <= set(op["residuals"])


def test_set_and_derivative(capsys):
    doc = run_json(capsys, FOURBAR, "--set", "d=0.75", "--derivative", "d", "--derivative", "m_coupler")
    assert doc["parameters"]["d"] == 0.75
    for name in ("d", "m_coupler"):
        der = doc["derivative"][name]
        assert {"A", "B", "C", "D", "error_estimate"} <= set(der)
        assert np.array(der["A"]).shape == (2, 2)
        assert set(der["error_estimate"]) == {"A", "B", "C", "D"}
    # --set really changed the model: compare with the library at d = 0.75
    mech = load_mechanism(FOURBAR)
    mech.set_parameter("d", 0.75)
    lm = linearize(mech, find_operating_point(mech))
    assert np.allclose(doc["A"], lm.A)


def test_lock_option(capsys):
    doc = run_json(capsys, FOURBAR_FLOATING, "--lock", "heave")
    assert doc["order"] == 2 and doc["lock"] == ["heave"]


def test_text_output(capsys):
    assert main(["linearize", str(FOURBAR)]) == 0
    out = capsys.readouterr().out
    assert "order 2" in out and "eigenvalues" in out and "tau_crank" in out


@pytest.mark.parametrize("args, match", [
    (["missing.toml"], "spec file not found"),
    ([FOURBAR, "--set", "d"], "--set expects NAME=VALUE"),
    ([FOURBAR, "--set", "d=abc"], "not a number"),
    ([FOURBAR, "--set", "d=5"], "outside its bounds"),
    ([FOURBAR, "--set", "d=nan"], "not finite"),
    ([FOURBAR, "--derivative", "LB"], "unknown parameter 'LB'"),
    ([FOURBAR, "--lock", "nope"], "joint 'nope'"),
])
def test_bad_input_exits_2_with_one_line(capsys, args, match):
    assert main(["linearize", *map(str, args)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and err.count("\n") == 1
    assert match in err


def test_malformed_urdf_via_subprocess(tmp_path):
    spec = fourbar_variant(tmp_path, urdf_edit=[("</robot>", "")])
    r = subprocess.run([sys.executable, "-m", "irod_mb", "linearize", str(spec)], capture_output=True,
                       text=True, cwd=ROOT, env={"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin"})
    assert r.returncode == 2
    assert r.stderr.startswith("error: ") and r.stderr.count("\n") == 1 and "malformed URDF" in r.stderr
    assert "Traceback" not in r.stderr
