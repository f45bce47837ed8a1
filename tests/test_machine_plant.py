"""Generalized-plant assembly from a machine's linear model (irod_mb.cases.machine_plant).

Cross-checks: the assembled plant's frequency response against the same
block diagram built independently with python-control (``interconnect`` of
named transfer functions), and the plant derivative against central
differences of assembled plants at p +- h.
"""

import dataclasses

import control
import numpy as np
import pytest

from irod_mb.cases.casestudy import CaseStudy
from irod_mb.cases.machine_plant import control_scales, machine_plant
from irod_mb.cases.pipeline_spec import read_pipeline


@pytest.fixture(scope="module")
def harvester(root):
    spec = read_pipeline(root / "pipelines" / "harvester.toml")
    return spec, CaseStudy(spec)


def _frf(P, omega):
    M = P.matrices()
    A = M["A"]
    B = np.hstack([M["B1"], M["B2"]])
    C = np.vstack([M["C1"], M["C2"]])
    D = np.block([[M["D11"], M["D12"]], [M["D21"], M["D22"]]])
    return np.array([C @ np.linalg.solve(1j * w * np.eye(len(A)) - A, B) + D for w in omega])


def _reference_frf(spec, lm, omega):
    """The harvester's block diagram, built with python-control from its transfer functions."""
    sig = spec.signals[0]
    WT = control.tf(list(sig.weight.num), list(sig.weight.den))
    tau = spec.rate_filter_tau
    mech = lm.to_statespace()
    S = control_scales(spec)
    out = []
    for w in omega:
        jw = 1j * w
        wt = complex(WT(jw))
        G = np.asarray(control.evalfr(mech, jw))
        names = list(lm.input_names)
        col = np.zeros(len(names), dtype=complex)       # mechanism inputs per unit terrain w
        for f in spec.feeds:
            num, den = control.pade(f.delay, f.pade_order)
            pd = np.polyval(num, jw) / np.polyval(den, jw)
            col[names.index(f.input)] = pd * wt
            if f"{f.input}_rate" in names:
                col[names.index(f"{f.input}_rate")] = jw / (tau * jw + 1) * pd * wt
        ucol = np.zeros(len(names), dtype=complex)
        ucol[names.index(spec.controls[0])] = S[0]
        iy = list(lm.output_names).index("header_tip_z")
        y_w, y_u = (G @ col)[iy] - wt, (G @ ucol)[iy]
        We = spec.performance[0].weight
        we = np.polyval(We.num, jw) / np.polyval(We.den, jw)
        wf = spec.performance[1].weight.gain
        noise = spec.measurements[0].noise
        # columns: terrain, noise, control; rows: z_height, z_force, y
        out.append(np.array([[we * y_w, 0, we * y_u], [0, 0, wf * S[0]], [y_w, noise, y_u]]))
    return np.array(out)


def test_assembly_matches_independent_block_diagram(harvester):
    spec, study = harvester
    cm = study.model_at({})
    omega = np.logspace(-2, 3, 23)
    got, ref = _frf(cm.plant, omega), _reference_frf(spec, cm.lm, omega)
    assert got.shape == ref.shape
    np.testing.assert_allclose(got, ref, rtol=1e-8, atol=1e-10 * np.abs(ref).max())


def test_assembly_detects_a_wrong_delay(harvester):
    """The cross-check can fail: change one delay and the responses differ."""
    spec, study = harvester
    cm = study.model_at({})
    wrong = dataclasses.replace(spec, feeds=(dataclasses.replace(spec.feeds[0], delay=0.7),) + spec.feeds[1:])
    omega = np.logspace(-1, 1, 7)
    assert not np.allclose(_frf(machine_plant(wrong, cm.lm), omega), _reference_frf(spec, cm.lm, omega),
                           rtol=1e-3)


def test_plant_derivative_matches_central_differences(harvester):
    spec, study = harvester
    p = spec.uncertain_parameter
    p0 = study.nominal[p]
    h = 1e-3
    cm = study.model_at({})
    # the same state coordinates at p +- h (each plant's own balancing would add dT/dp terms)
    Pp = study.model_at({p: p0 + h}, transform=cm.transform).plant
    Pm = study.model_at({p: p0 - h}, transform=cm.transform).plant
    for key, val in cm.dplant.matrices().items():
        fd = (Pp.matrices()[key] - Pm.matrices()[key]) / (2 * h)
        scale = max(np.abs(fd).max(), 1e-12)
        assert np.abs(val - fd).max() <= 1e-4 * scale + 1e-9, key


def test_control_scale_is_inverse_force_weight(harvester):
    spec, _ = harvester
    assert control_scales(spec)[0] == pytest.approx(1.0 / spec.performance[1].weight.gain)
