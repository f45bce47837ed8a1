"""Certified H2 norm: closed forms, python-control, the frequency integral, refusals."""

from __future__ import annotations

import math

import control
import numpy as np
import pytest

from irod_mb.control.h2norm import h2_norm, h2_norm_certified, h2_norm_frequency
from irod_mb.errors import CertificateError, InputError


def _random_stable(rng: np.random.Generator, n: int, m: int, p: int, spread: float = 1.0):
    """A stable (A, B, C, 0) with poles at -10**U(-spread, spread) (+ imaginary parts), seeded."""
    re = -(10.0 ** rng.uniform(-spread, spread, n))
    T = rng.standard_normal((n, n)) + 3 * np.eye(n)
    L = np.diag(re)
    for k in range(0, n - 1, 2):  # some complex pairs
        if rng.random() < 0.5:
            w = abs(re[k]) * rng.uniform(0.5, 20)
            L[k:k + 2, k:k + 2] = [[re[k], w], [-w, re[k]]]
    A = T @ L @ np.linalg.inv(T)
    return A, rng.standard_normal((n, m)), rng.standard_normal((p, n)), np.zeros((p, m))


def test_first_order_closed_form():
    a, b, c = 3.0, 2.0, 0.5  # G = c b / (s + a): ||G||_2^2 = (b c)^2 / (2 a)
    r = h2_norm_certified(([[-a]], [[b]], [[c]], [[0.0]]), check_frequency=True)
    assert r.value == pytest.approx(b * c / math.sqrt(2 * a), rel=1e-12)
    assert r.frequency == pytest.approx(r.value, rel=1e-7)


@pytest.mark.parametrize("zeta", [0.7, 0.05, 1e-3])
def test_second_order_closed_form(zeta):
    w = 4.0  # G = w^2 / (s^2 + 2 zeta w s + w^2): ||G||_2^2 = w / (4 zeta)
    sys = control.tf([w * w], [1, 2 * zeta * w, w * w])
    r = h2_norm_certified(control.tf2ss(sys), check_frequency=True)
    assert r.value == pytest.approx(math.sqrt(w / (4 * zeta)), rel=1e-9)
    assert r.observability == pytest.approx(r.value, rel=1e-9)


@pytest.mark.parametrize("seed", range(12))
def test_agrees_with_python_control(seed):
    rng = np.random.default_rng(seed)
    n, m, p = int(rng.integers(1, 9)), int(rng.integers(1, 4)), int(rng.integers(1, 4))
    A, B, C, D = _random_stable(rng, n, m, p, spread=2.0)
    r = h2_norm_certified((A, B, C, D))
    ref = control.norm(control.ss(A, B, C, D), 2)
    assert r.value == pytest.approx(ref, rel=1e-8)
    assert h2_norm((A, B, C, D)) == pytest.approx(ref, rel=1e-8)
    assert h2_norm_frequency((A, B, C, D)) == pytest.approx(ref, rel=1e-6)


def test_feedthrough_refused():
    with pytest.raises(InputError, match="feedthrough"):
        h2_norm_certified(([[-1.0]], [[1.0]], [[1.0]], [[0.1]]))
    assert h2_norm(([[-1.0]], [[1.0]], [[1.0]], [[0.1]])) == math.inf


def test_unstable_and_margin_refused():
    with pytest.raises(CertificateError, match="stable"):
        h2_norm_certified(([[0.5]], [[1.0]], [[1.0]], [[0.0]]))
    with pytest.raises(CertificateError, match="stable"):  # hidden marginal mode: no margin
        h2_norm_certified((np.diag([-1.0, -1e-9]), [[1.0], [0.0]], [[1.0, 0.0]], [[0.0]]), min_decay=1e-6)
    assert h2_norm(([[0.5]], [[1.0]], [[1.0]], [[0.0]])) == math.inf


def test_bad_matrices_refused():
    with pytest.raises(InputError, match="NaN"):
        h2_norm_certified(([[math.nan]], [[1.0]], [[1.0]], [[0.0]]))
    with pytest.raises(InputError, match="shapes"):
        h2_norm_certified((np.eye(2), np.ones((3, 1)), np.ones((1, 2)), [[0.0]]))
