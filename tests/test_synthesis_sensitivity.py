"""Sensitivity-augmented design (thesis ch. 3) on three plants with an uncertain parameter."""

from __future__ import annotations

import numpy as np
import pytest
from test_synthesis_plants import compleib_entry, dc_motor, two_mass

from irod_mb.control.norms import hamiltonian_test, hinf_norm
from irod_mb.control.sensitivity import sensitivity_closed_loop
from irod_mb.control.synthesis import synthesize

CASES = {
    "two-mass (stiffness k)": two_mass,
    "dc motor (inertia J)": dc_motor,
    "AC4 (A[0,0])": compleib_entry,
}


@pytest.mark.slow
@pytest.mark.parametrize("case", sorted(CASES))
def test_sensitivity_design_bounds_certificate_and_effect(case):
    pl, d = CASES[case]()
    res = synthesize(pl, [d], order="full")
    nominal = synthesize(pl, order="full")
    # bounds bracket the certified gamma
    assert res.gamma_lower <= res.gamma <= res.gamma_lmi_upper * (1 + 1e-9)
    assert res.gamma_lower_method.startswith("full-order LMI") or res.gamma_lower == 0.0
    assert all(v <= res.gamma for v in res.lower_bounds.values())
    assert res.controller_fastest_pole <= res.max_controller_pole
    # certificate: independent loop, stable, tight
    T = sensitivity_closed_loop(pl, [d], res.controller)
    assert res.spectral_abscissa < 0
    assert res.gamma == pytest.approx(hinf_norm(T), rel=1e-9)
    assert not hamiltonian_test(T, res.gamma * (1 - 1e-3))
    assert hamiltonian_test(T, res.gamma * (1 + 1e-6))
    # the sensitivity output z_b is visibly smaller than with the nominal design
    Tn = sensitivity_closed_loop(pl, [d], nominal.controller)
    sens = hinf_norm(T[pl.nz:, :])
    sens_nominal = hinf_norm(Tn[pl.nz:, :])
    assert sens <= 0.8 * sens_nominal
    # and the augmented objective itself improved on the nominal design
    assert res.gamma <= hinf_norm(Tn) * (1 + 1e-9)


def test_sensitivity_design_reduced_order_and_warm_start():
    pl, d = dc_motor()
    first = synthesize(pl, [d], order=1, lower_bound=False)
    again = synthesize(pl, [d], order=1, warm_start=first.controller, lmi_starts=False, lower_bound=False)
    assert again.controller.nc == 1
    assert again.gamma <= first.gamma * (1 + 1e-6)  # never worse than its warm start
    assert np.isfinite(again.gamma) and again.spectral_abscissa < 0
