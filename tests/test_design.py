"""Integrated design (eq. 3.35) on a plant whose best parameter is known in closed form.

Plant: x' = -x + w0 + u, z = (c(b) x, u), y = x + 0.1 w1 with
c(b) = 1 + (b - 0.3)^2. For any fixed controller ||T|| is nondecreasing in
|c| (z1 = c x is scaled, z2 = u is not), so gamma_min(b) is minimal where
|c| is, at b* = 0.3; dc/db = 2 (b - 0.3) vanishes there too, so the
sensitivity-augmented gamma_min has the same minimizer.
"""

from __future__ import annotations

import numpy as np
import pytest

from irod_mb.control.design import integrated_design
from irod_mb.control.plant import GeneralizedPlant
from irod_mb.errors import InputError
from irod_mb.parallel import SerialExecutor

B_STAR = 0.3


def scalar_plant(b):
    c = 1 + (b - B_STAR) ** 2
    pl = GeneralizedPlant([[-1.0]], [[1.0, 0.0]], [[1.0]], [[c], [0.0]], [[1.0]], None, [[0.0], [1.0]],
                          [[0.0, 0.1]])
    d = GeneralizedPlant([[0.0]], [[0.0, 0.0]], [[0.0]], [[2 * (b - B_STAR)], [0.0]], [[0.0]])
    return pl, [d]


def plane_plant(b):
    b = np.atleast_1d(b)
    c = 1 + (b[0] - B_STAR) ** 2 + (b[1] + 0.2) ** 2
    return GeneralizedPlant([[-1.0]], [[1.0, 0.0]], [[1.0]], [[c], [0.0]], [[1.0]], None, [[0.0], [1.0]],
                            [[0.0, 0.1]])


FAST = {"lower_bound": False}


def test_grid_then_bounded_search_finds_the_known_optimum():
    res = integrated_design(scalar_plant, (0.0, 1.0), grid=6, executor=SerialExecutor(), xatol=1e-3,
                            synth_kw=FAST, progress=False)
    assert res.b[0] == pytest.approx(B_STAR, abs=5e-3)
    bs = np.array([h.b[0] for h in res.history])
    gs = np.array([h.gamma for h in res.history])
    # the grid's best point is a closest grid point to b* (0.2 and 0.4 tie), and the search improved on it
    grid = bs[:6]
    assert abs(grid[np.argmin(gs[:6])] - B_STAR) == pytest.approx(0.1)
    assert res.gamma <= gs[:6].min()
    # gamma_min is nondecreasing in |b - b*| along the history (monotone problem)
    order = np.argsort(np.abs(bs - B_STAR))
    assert np.all(np.diff(gs[order]) >= -1e-6 * gs.max())
    assert all(np.isfinite(h.gamma) and h.seconds > 0 for h in res.history)


@pytest.mark.slow
def test_two_parameters_powell():
    res = integrated_design(plane_plant, [(0.0, 1.0), (-1.0, 1.0)], x0=[0.8, 0.5], synth_kw=FAST,
                            maxiter=6, progress=False)
    assert res.b == pytest.approx([B_STAR, -0.2], abs=0.02)


def test_bad_bounds():
    with pytest.raises(InputError, match="lo < hi"):
        integrated_design(scalar_plant, (1.0, 0.0))


def test_x0_is_honoured_for_one_parameter():
    # the bounded scalar search has no start point of its own: x0 is evaluated first, so the
    # result is never worse than the design at x0 (it was ignored before)
    res = integrated_design(scalar_plant, (0.0, 1.0), x0=0.31, executor=SerialExecutor(), xatol=1e-2,
                            maxiter=3, synth_kw=FAST, progress=False)
    assert res.history[0].b == (0.31,)
    assert res.gamma <= res.history[0].gamma
