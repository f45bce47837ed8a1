"""Mixed H2/H-infinity design: the level holds (certified), the trade-off moves the right way."""

from __future__ import annotations

import numpy as np
import pytest

from irod_mb.control.norms import hinf_norm
from irod_mb.control.plant import GeneralizedPlant
from irod_mb.control.sensitivity import closed_loop
from irod_mb.control.synthesis.h2_local import affine_loop, h2_fixed_order
from irod_mb.control.synthesis.mixed import Channels, hinf_cost, mixed_design
from irod_mb.errors import InputError, SolverError
from irod_mb.parallel import SerialExecutor

EX = SerialExecutor()


@pytest.fixture(scope="module")
def nn14(compleib_dir):
    P = GeneralizedPlant.from_compleib(compleib_dir / "NN14.json")
    return P, h2_fixed_order(P, P.n, executor=EX)


def test_hinf_gradient_matches_finite_differences(nn14):
    P, h2d = nn14
    loop = affine_loop(P, P.n)
    theta = loop.theta(h2d.controller)
    g0, grad = hinf_cost(loop, theta, 1e-9)
    assert g0 == pytest.approx(hinf_norm(closed_loop(P, h2d.controller)), rel=1e-6)
    d = np.random.default_rng(5).standard_normal(theta.size)
    d /= np.linalg.norm(d)
    h = 1e-6  # one-sided: the norm is only directionally differentiable at a kink
    fd = (hinf_cost(loop, theta + h * d, 1e-9)[0] - g0) / h
    assert fd == pytest.approx(grad @ d, rel=1e-3, abs=1e-6 * g0)


def test_weighted_trade_off(nn14):
    P, h2d = nn14
    lo = mixed_design(P, P.n, [h2d.controller], mode="weighted", weight=0.1, executor=EX)
    hi = mixed_design(P, P.n, [h2d.controller], mode="weighted", weight=10.0, executor=EX)
    assert hi.hinf.value < lo.hinf.value and hi.h2.value > lo.h2.value  # measured 11.26 < 14.36, 37.43 > 35.19
    assert lo.h2.value >= h2d.norm.value * (1 - 1e-9)  # nothing beats the H2 optimum on H2


def test_constrained_meets_the_level(nn14):
    P, h2d = nn14
    hinf_h2 = hinf_norm(closed_loop(P, h2d.controller))  # 14.87
    strong = mixed_design(P, P.n, [h2d.controller], mode="weighted", weight=10.0, executor=EX)
    level = 0.5 * (hinf_h2 + strong.hinf.value)
    r = mixed_design(P, P.n, [h2d.controller, strong.controller], mode="constrained", level=level, executor=EX)
    assert r.hinf.value <= level
    assert hinf_norm(closed_loop(P, r.controller)) <= level * (1 + 1e-6)  # recomputed independently
    assert h2d.norm.value * (1 - 1e-9) <= r.h2.value < strong.h2.value  # measured 35.22 in [35.18, 37.43)


def test_infeasible_starts_and_bad_arguments(nn14):
    P, h2d = nn14
    with pytest.raises(SolverError, match="level"):
        mixed_design(P, P.n, [h2d.controller], mode="constrained", level=1.0, executor=EX)
    with pytest.raises(InputError, match="level"):
        mixed_design(P, P.n, [h2d.controller], mode="constrained", executor=EX)
    with pytest.raises(InputError, match="mode"):
        mixed_design(P, P.n, [h2d.controller], mode="h3", executor=EX)
    with pytest.raises(InputError, match="out of range"):
        mixed_design(P, P.n, [h2d.controller], mode="weighted", weight=1.0, h2_channels=Channels(z=(7,)))
