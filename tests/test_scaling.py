"""State scaling (irod_mb.control.scaling): known answers and what it is for."""

from __future__ import annotations

import pathlib

import numpy as np
import pytest
import scipy.linalg as sla

from irod_mb.control.norms import hinf_norm
from irod_mb.control.scaling import state_scaling
from irod_mb.control.synthesis.bmi import _riccati_candidates


def _scaled(A, B, C, d):
    return A * (d[None, :] / d[:, None]), B / d[:, None], C * d[None, :]


def test_a_badly_scaled_chain_is_balanced_exactly():
    """x1' = -x1 + u, x2' = x1 - x2, y = 1e6 x2: d = (2^k, 2^j) balances rows and columns."""
    A = np.array([[-1.0, 0.0], [1.0, -1.0]])
    B = np.array([[1.0], [0.0]])
    C = np.array([[0.0, 1e6]])
    d = state_scaling(A, B, C)
    assert np.all(np.log2(d) == np.round(np.log2(d)))  # powers of two: exact arithmetic
    A2, B2, C2 = _scaled(A, B, C, d)
    for i in range(2):
        row = np.hypot(np.linalg.norm(np.delete(A2[i], i)), np.linalg.norm(B2[i]))
        col = np.hypot(np.linalg.norm(np.delete(A2[:, i], i)), np.linalg.norm(C2[:, i]))
        assert 0.25 <= row / col <= 4.0, (i, row, col)
    assert np.linalg.norm(C2) < 1e-2 * np.linalg.norm(C)  # the 1e6 is spread over the chain


def test_scaling_keeps_the_transfer_function():
    rng = np.random.default_rng(3)
    n = 6
    A = np.diag([-1e-2, -0.3, -1.0, -3.0, -10.0, -300.0]) + 0.1 * np.triu(rng.standard_normal((n, n)), 1)
    B = rng.standard_normal((n, 2))
    C = np.diag([1e5, 1.0, 1.0]) @ rng.standard_normal((3, n))
    d = state_scaling(A, B, C)
    A2, B2, C2 = _scaled(A, B, C, d)
    for w in (1e-3, 0.7, 1e3):
        G = C @ np.linalg.solve(1j * w * np.eye(n) - A, B)
        G2 = C2 @ np.linalg.solve(1j * w * np.eye(n) - A2, B2)
        assert np.allclose(G, G2, rtol=1e-12, atol=1e-12 * np.abs(G).max()), w
    D = np.zeros((3, 2))
    assert hinf_norm((A2, B2, C2, D)) == pytest.approx(hinf_norm((A, B, C, D)), rel=1e-7)


def test_the_excavator_loop_gets_its_bounded_real_certificate():
    """The IROD excavator loop (32 states, weight poles at -1e-2, a sensitivity output of 6e4):
    scipy's CARE refuses its regularized Riccati equation at 1.001 gamma; in scaled coordinates the BMI's Lyapunov start exists,
    checked here on the raw loop by the bounded-real inequality (P > 0, M(P) < 0)."""
    z = np.load(pathlib.Path(__file__).parent / "data" / "excavator_irod_closed_loop.npz")
    A, B, C, D, g = z["A"], z["B"], z["C"], z["D"], float(z["gamma"])
    level = g * 1.001
    g1 = np.sqrt(g * level)
    R = g1**2 * np.eye(B.shape[1]) - D.T @ D
    Q0 = C.T @ C
    for dlt in (1e-6, 1e-9, 1e-3):  # the regularizations of the start, unscaled: all refused
        with pytest.raises(np.linalg.LinAlgError):
            sla.solve_continuous_are(A, B, Q0 + dlt * np.linalg.norm(Q0, 2) * np.eye(len(A)), -R, s=C.T @ D)
    X = next(iter(_riccati_candidates(A, B, C, D, g1)))
    P = 0.5 * (X + X.T) / level
    m, p = B.shape[1], C.shape[0]
    M = np.block(
        [[A.T @ P + P @ A, P @ B, C.T], [B.T @ P, -level * np.eye(m), D.T], [C, D, -level * np.eye(p)]]
    )
    assert np.linalg.eigvalsh(P)[0] > 0
    assert np.linalg.eigvalsh(0.5 * (M + M.T))[-1] < 0


def test_a_state_without_coupling_keeps_scale_one():
    A = np.diag([-1.0, -2.0])
    d = state_scaling(A, np.array([[1.0], [0.0]]), np.array([[0.0, 0.0]]))
    assert d[1] == 1.0
