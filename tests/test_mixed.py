"""Mixed H2/H-infinity design: the level holds (certified), the trade-off moves the right way."""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

from irod_mb.control.norms import hinf_norm
from irod_mb.control.plant import GeneralizedPlant
from irod_mb.control.sensitivity import closed_loop
from irod_mb.control.synthesis.h2_local import affine_loop, h2_fixed_order
from irod_mb.control.synthesis.mixed import Channels, hinf_cost, mixed_design, mixed_multistart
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


def test_multistart_includes_the_single_start_run_and_is_never_worse(nn14):
    P, h2d = nn14
    kw = dict(mode="weighted", weight=10.0, maxiter=40, executor=EX)
    single = mixed_design(P, P.n, [h2d.controller], **kw)
    multi = mixed_multistart(P, P.n, [h2d.controller], n_random=3, seed=1, **kw)
    assert multi.start_labels == ("given 0", "h2 lmi", "random 0", "random 1", "random 2")
    assert multi.start_values[0] == single.start_values[0]          # the same deterministic run
    assert min(multi.start_values) <= min(single.start_values)
    assert multi.start_values[multi.best_start] == min(multi.start_values)
    J = multi.h2.value ** 2 + 10.0 * multi.hinf.value ** 2             # the certified objective
    assert J == pytest.approx(min(multi.start_values), rel=1e-5)
    assert J <= single.h2.value ** 2 + 10.0 * single.hinf.value ** 2 + 1e-6 * J


def test_multistart_same_seed_same_result(nn14):
    P, h2d = nn14
    kw = dict(mode="weighted", weight=10.0, n_random=2, h2_start=False, maxiter=30)
    a = mixed_multistart(P, P.n, [h2d.controller], seed=3, executor=EX, **kw)
    b = mixed_multistart(P, P.n, [h2d.controller], seed=3, executor=ThreadPoolExecutor(2), **kw)
    c = mixed_multistart(P, P.n, [h2d.controller], seed=4, executor=EX, **kw)
    for m in ("Ac", "Bc", "Cc", "Dc"):
        np.testing.assert_array_equal(getattr(a.controller, m), getattr(b.controller, m))
    assert a.start_values == b.start_values
    assert a.start_values[1:] != c.start_values[1:]                     # other random starts


@pytest.mark.slow
def test_multistart_constrained_random_starts_meet_the_level(nn14):
    P, h2d = nn14
    strong = mixed_design(P, P.n, [h2d.controller], mode="weighted", weight=10.0, executor=EX)
    level = 0.5 * (hinf_norm(closed_loop(P, h2d.controller)) + strong.hinf.value)
    r = mixed_multistart(P, P.n, [strong.controller], n_random=2, seed=0, mode="constrained", level=level,
                         maxiter=40, executor=EX)
    # the H2 LMI start misses the level (its H-infinity norm is 14.87 > level): infinite, not kept
    assert r.start_labels[:2] == ("given 0", "h2 lmi") and r.start_values[1] == float("inf")
    assert len(r.start_values) == 4 and all(np.isfinite(r.start_values[i]) for i in (0, 2, 3))
    assert r.hinf.value <= level and hinf_norm(closed_loop(P, r.controller)) <= level * (1 + 1e-6)
    with pytest.raises(InputError, match="n_random"):
        mixed_multistart(P, P.n, [strong.controller], n_random=-1, mode="constrained", level=level)
