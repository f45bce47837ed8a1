"""Four-bar linearizations against independent sympy.physics.mechanics derivations.

The sympy models (tests/sympy_fourbar.py) are written from the geometry, with
Kane's method and holonomic loop constraints; sympy's implicit (M, A, B)
linearization is solved at 60 digits. Two topologies: the loop closing to
ground, and closing between two moving links (coupler and rocker on a sprung
carriage). Both the nominal point and a perturbed parameter value are checked.
"""

from __future__ import annotations

import numpy as np
import pytest
import sympy_fourbar as sf
from mech_helpers import FOURBAR, FOURBAR_FLOATING

from irod_mb.multibody.linearize import linearize
from irod_mb.multibody.mechanism import load_mechanism
from irod_mb.multibody.operating import find_operating_point

RTOL = 1e-8


def _rel(X, Y):
    return np.max(np.abs(X - Y)) / np.max(np.abs(Y))


@pytest.mark.parametrize("params", [{}, {"d": 0.75, "m_coupler": 2.6}], ids=["nominal", "perturbed"])
def test_fourbar_closing_to_ground(params):
    mech = load_mechanism(FOURBAR)
    for k, v in params.items():
        mech.set_parameter(k, v)
    op = find_operating_point(mech)
    lm = linearize(mech, op)
    km, q, u, r = sf.fourbar_ground(lm.partition.names[0], d=mech.parameters["d"],
                                    m_coupler=mech.parameters["m_coupler"])
    A, B, fr, phi = sf.linearize_sympy(km, q, u, r, op.q, [op.u["tau_crank"]])
    # sympy confirms the operating point: loop closed and generalized active force zero
    assert phi <= 1e-12 and fr <= 1e-10
    assert _rel(lm.A, A) <= RTOL
    assert _rel(lm.B, B) <= RTOL


def test_fourbar_closing_between_moving_links():
    mech = load_mechanism(FOURBAR_FLOATING)
    op = find_operating_point(mech)
    lm = linearize(mech, op)
    assert lm.input_names == ("tau_crank", "ground", "ground_rate")
    km, q, u, r = sf.fourbar_floating(lm.partition.names)
    A, B, fr, phi = sf.linearize_sympy(km, q, u, r, op.q, [op.u["tau_crank"], 0.0, 0.0])
    assert phi <= 1e-12 and fr <= 1e-9
    assert _rel(lm.A, A) <= RTOL
    assert _rel(lm.B, B) <= RTOL


def test_oracle_detects_a_wrong_model():
    """The comparison can fail: a 1 % heavier coupler in sympy breaks the 1e-8 agreement."""
    mech = load_mechanism(FOURBAR)
    op = find_operating_point(mech)
    lm = linearize(mech, op)
    km, q, u, r = sf.fourbar_ground(lm.partition.names[0], m_coupler=2.02)
    A, B, fr, phi = sf.linearize_sympy(km, q, u, r, op.q, [op.u["tau_crank"]])
    assert _rel(lm.A, A) > 1e-4
