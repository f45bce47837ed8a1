"""Lower bounds only from certificates (issue 14, item 3).

AC7 at order 0 reported a "lower bound" 0.06246 above its own certified LMI
design (0.04359) and above a Riccati design closed on the plant (0.0386,
measured in the issue); and over COMPleib every reported bound must be below
the certified gamma of the same call. The full COMPleib sweep (117 plants)
runs with ``IROD_COMPLEIB_ALL=1`` (slow); the default run takes a seeded subset.
"""

from __future__ import annotations

import json
import os

import numpy as np
import pytest
from test_synthesis_plants import DATA, dc_motor

from irod_mb.control.plant import GeneralizedPlant
from irod_mb.control.synthesis import synthesize
from irod_mb.control.synthesis.bounds import _EliminationLMIs, full_order_bound
from irod_mb.control.synthesis.comparators import hinfsyn_reference
from irod_mb.control.synthesis.objective import HINF
from irod_mb.errors import IrodError

RICCATI_AC7 = 0.0386  # hinfsyn after adding 1e-3 measurement noise, closed on the original AC7 (issue 14)


def _plant(name):
    return GeneralizedPlant.from_compleib(DATA / f"{name}.json")


def test_ac7_order0_bound_below_every_certified_gamma():
    res = synthesize(_plant("AC7"), order=0)
    assert res.gamma_lower <= res.gamma
    assert np.isnan(res.gamma_lmi_upper) or res.gamma_lower <= res.gamma_lmi_upper
    assert res.gamma_lower <= RICCATI_AC7
    for v in res.lower_bounds.values():
        assert v <= res.gamma and (np.isnan(res.gamma_lmi_upper) or v <= res.gamma_lmi_upper)


def test_bound_is_below_hinfsyn_and_close_on_a_regular_plant():
    """dc motor (D12, D21 full rank): the certified bound is below SB10AD's optimum and within 15 %.

    (Levels whose solver duals fail the exact check count as not refuted, so the
    bracket can close below the optimum: valid, not always tight.)"""
    pl = dc_motor()[0]
    ref = hinfsyn_reference(pl, 1.0).gamma
    lb, status = full_order_bound(pl, upper=1.01 * ref)
    assert 0.85 * ref <= lb <= ref, status


def test_certificate_check_rejects_a_feasible_level():
    """At a level above the optimum the solver's duals cannot pass the exact check."""
    pl = dc_motor()[0]
    ref = hinfsyn_reference(pl, 1.0).gamma
    lmis = _EliminationLMIs(pl, HINF)
    assert not lmis.refuted(1.05 * ref, {"solver": "CLARABEL"})
    assert lmis.refuted(0.9 * ref, {"solver": "CLARABEL"})


def _names():
    names = sorted(p.stem for p in DATA.glob("*.json"))
    if os.environ.get("IROD_COMPLEIB_ALL"):
        return names
    small = [n for n in names if len(json.loads((DATA / f"{n}.json").read_text())["A"]) <= 8]
    rng = np.random.default_rng(14)
    return sorted(rng.choice(small, size=min(6, len(small)), replace=False).tolist())


@pytest.mark.slow
@pytest.mark.parametrize("name", _names())
def test_compleib_order0_bound_below_gamma(name):
    try:
        res = synthesize(_plant(name), order=0, bmi=False, polish_iter=100)
    except IrodError as exc:  # no stabilizing static controller, bad model: nothing is claimed
        pytest.skip(f"{name}: {type(exc).__name__}")
    assert 0 <= res.gamma_lower <= res.gamma
    assert all(v <= res.gamma for v in res.lower_bounds.values())
