"""Pipeline weights convert to control.StateSpace (as every linear object of irod_mb does)."""

from __future__ import annotations

import control
import numpy as np

from irod_mb.cases.pipeline_records import Weight


def test_weight_to_statespace_matches_its_transfer_function():
    W = Weight((1.0, 1.0), (1.0, 0.01))  # (s + 1)/(s + 0.01), the excavator's W_p
    ss = W.to_statespace()
    assert isinstance(ss, control.StateSpace) and ss.nstates == 1
    for w in (0.0, 0.1, 1.0, 100.0):
        expected = (1j * w + 1) / (1j * w + 0.01)
        assert np.isclose(complex(ss(1j * w)[0, 0] if np.ndim(ss(1j * w)) else ss(1j * w)), expected)
    assert Weight((2e-5,), (1.0,)).to_statespace().nstates == 0
