"""The generic robust feedback linearization tool (irod_mb.rfl) on textbook systems.

Known answers:
* damped pendulum with torque input, y = theta: r = 2,
  u = m l^2 (nu + (g/l) sin(theta) + c/(m l^2) omega) (any FL text, e.g.
  Khalil, Nonlinear Systems, 3rd ed., sec. 13.1);
* single-link arm with a flexible joint (Khalil, Example 13.? / Spong 1987):
  x1' = x2, x2' = -a sin x1 - b (x1 - x3), x3' = x4, x4' = c (x1 - x3) + d u,
  y = x1: r = 4, L_g L_f^3 h = b d and
  L_f^4 h = a x2^2 sin x1 + (a cos x1 + b)(a sin x1 + b (x1 - x3)) + b c (x1 - x3)
  (derived by hand from z4 = -a x2 cos x1 - b (x2 - x4)).
"""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp
from scipy.integrate import solve_ivp

from irod_mb.errors import InputError, IrodError
from irod_mb.rfl import (
    NotInputAffineError,
    OutputNotStateDependentError,
    RelativeDegreeError,
    augment,
    build_closed_loop,
    check_theorem1,
    from_expressions,
    lie_derivative,
    linearizing_law,
    relative_degree,
    simulate,
    total_derivative,
)

M, G0, CDAMP = 1.0, 9.81, 0.2


def pendulum():
    th, om, u, l = sp.symbols("theta omega u l", real=True)
    xdot = [om, -(G0 / l) * sp.sin(th) - CDAMP / (M * l ** 2) * om + u / (M * l ** 2)]
    return from_expressions(xdot, th, [th, om], u, l)


def flexible_joint():
    x1, x2, x3, x4, u, a = sp.symbols("x1 x2 x3 x4 u a", real=True)
    b, c, d = 4.0, 2.0, 0.5
    xdot = [x2, -a * sp.sin(x1) - b * (x1 - x3), x4, c * (x1 - x3) + d * u]
    return from_expressions(xdot, x1, [x1, x2, x3, x4], u, a), (b, c, d)


def _num(expr, syms, vals):
    return float(sp.lambdify(syms, expr, "numpy")(*vals))


def test_pendulum_linearizing_input_is_the_closed_form():
    sys = pendulum()
    law = linearizing_law(sys, [0.3, 0.0], 1.0)
    th, om = sys.x
    nu = sp.Symbol("nu")
    closed = M * sys.b ** 2 * (nu + (G0 / sys.b) * sp.sin(th) + CDAMP / (M * sys.b ** 2) * om)
    assert law.r == 2
    diff = sp.expand(law.u_nominal(nu, 0) - closed)
    assert all(abs(float(c)) < 1e-14 for c in sp.Poly(diff, nu, th, om, sp.sin(th)).coeffs()) or diff == 0
    rng = np.random.default_rng(1)
    for _ in range(3):
        vals = list(rng.normal(size=2)) + [rng.uniform(0.5, 2.0), rng.normal()]
        got = _num(law.u_nominal(nu, 0), [th, om, sys.b, nu], vals)
        assert got == pytest.approx(_num(closed, [th, om, sys.b, nu], vals), rel=1e-12)


def test_flexible_joint_normal_form_matches_hand_derivation():
    sys, (b, c, d) = flexible_joint()
    law = linearizing_law(sys, [0.1, 0.0, 0.1, 0.0], 10.0)
    x1, x2, x3, x4 = sys.x
    a = sys.b
    assert law.r == 4
    lf4 = a * x2 ** 2 * sp.sin(x1) + (a * sp.cos(x1) + b) * (a * sp.sin(x1) + b * (x1 - x3)) + b * c * (x1 - x3)
    rng = np.random.default_rng(2)
    syms = [x1, x2, x3, x4, a]
    for _ in range(4):
        vals = list(rng.normal(size=4)) + [rng.uniform(1.0, 20.0)]
        assert _num(law.a, syms, vals) == pytest.approx(_num(lf4, syms, vals), rel=1e-10, abs=1e-10)
        assert _num(law.C[0], syms, vals) == pytest.approx(b * d, rel=1e-12)


@pytest.mark.parametrize("make, r", [(pendulum, 2), (lambda: flexible_joint()[0], 4)])
def test_theorem1_relative_degree_r_r(make, r):
    sys = make()
    rng = np.random.default_rng(3)
    pts = [rng.normal(scale=0.5, size=2 * sys.n) for _ in range(3)]
    assert check_theorem1(sys, pts, 1.3) == (r, r)


def test_total_derivative_product_rules_5_9_and_5_10():
    sys = pendulum()
    aug = augment(sys)
    x, xb, b = sys.x, aug.xb, sys.b
    h, f, g = sys.h, sys.f, sys.g[0]
    Lfh = lie_derivative(h, f, x)
    # (5.9): d/db L_f h = L_{f_b} h + L_f h_b, with L_{f_b} h = dh/dx f_b (5.12)
    lhs = total_derivative(Lfh, x, xb, b)
    rhs = lie_derivative(h, aug.fb, x) + lie_derivative(aug.hb, f, x)
    # (5.10): d/db L_g L_f h = L_{g_b} L_f h + L_g L_{f_b} h + L_g L_f h_b
    lhs2 = total_derivative(lie_derivative(Lfh, g, x), x, xb, b)
    rhs2 = (lie_derivative(Lfh, aug.gb[0], x) + lie_derivative(lie_derivative(h, aug.fb, x), g, x)
            + lie_derivative(lie_derivative(aug.hb, f, x), g, x))
    rng = np.random.default_rng(4)
    syms = list(x) + list(xb) + [b]
    for _ in range(4):
        vals = list(rng.normal(size=4)) + [rng.uniform(0.5, 2)]
        assert _num(lhs, syms, vals) == pytest.approx(_num(rhs, syms, vals), rel=1e-10, abs=1e-12)
        assert _num(lhs2, syms, vals) == pytest.approx(_num(rhs2, syms, vals), rel=1e-10, abs=1e-12)
    # identity (5.14): d f_b / d x_b = d f / d x
    assert sp.simplify(aug.fb.jacobian(list(xb)) - f.jacobian(list(x))) == sp.zeros(2, 2)


def _pendulum_loop(K2):
    sys = pendulum()
    law = linearizing_law(sys, [0.3, 0.0], 1.0)
    t = sp.Symbol("t", real=True)
    th, om = sys.x
    ref = 0.5 * sp.sin(t)
    nu = sp.diff(ref, t, 2) - 25.0 * (th - ref) - 10.0 * (om - sp.diff(ref, t))
    return law, build_closed_loop(law, 1.0, t, nu, K2=K2, k_b=[25.0, 10.0], outputs={"y": th})


@pytest.mark.parametrize("K2", [None, 0.2])
def test_closed_loop_sensitivity_matches_central_differences(K2):
    _, cl = _pendulum_loop(K2)
    model = cl.compile()
    X0 = np.zeros(model.n)
    X0[0] = 0.1
    tr = simulate(model, 4.0, 1e-2, X0, 1.0, sensitivity=True)
    d = 1e-4
    fd = (simulate(model, 4.0, 1e-2, X0, 1 + d).X - simulate(model, 4.0, 1e-2, X0, 1 - d).X) / (2 * d)
    scale = np.max(np.abs(tr.S[:, :2]))
    assert scale > 1e-2  # the sensitivity is not trivially zero
    assert np.max(np.abs(fd - tr.S)) <= 1e-6 * scale


def test_integrator_agrees_with_scipy_radau_and_robust_reduces_sensitivity():
    peaks = {}
    for K2 in (None, 0.2):
        _, cl = _pendulum_loop(K2)
        model = cl.compile()
        n = model.n
        X0 = np.zeros(n)
        X0[0] = 0.1
        tr = simulate(model, 4.0, 5e-3, X0, 1.0, sensitivity=True)

        def aug(t, y):
            X, S = y[:n], y[n:]
            return np.concatenate([model.rhs(t, X, 1.0), model.jac(t, X, 1.0) @ S + model.rhs_b(t, X, 1.0)])
        ref = solve_ivp(aug, (0, 4.0), np.concatenate([X0, np.zeros(n)]), method="Radau",
                        rtol=1e-10, atol=1e-12, t_eval=tr.t)
        assert np.max(np.abs(ref.y[:n].T - tr.X)) < 2e-5  # O(h^3) local error, h = 5 ms
        assert np.max(np.abs(ref.y[n:].T - tr.S)) < 2e-5
        peaks[K2] = np.sqrt(np.mean(tr.S[:, 0] ** 2))
    assert peaks[0.2] < peaks[None]


def test_robust_law_makes_modelled_sensitivity_a_linear_chain():
    """On the closed loop (b = b0) the model's zeta_b obeys zeta_b' = A zeta_b + B nu_b (5.36)."""
    law, cl = _pendulum_loop(0.2)
    X = list(cl.X)
    zb = [z.subs(law.sys.b, 1.0) for z in law.zeta_b]  # functions of x and xi (= x_b symbols)
    F = cl.vector_field(0).subs(law.sys.b, 1.0)
    dz = [sum(sp.diff(z, s) * Fi for s, Fi in zip(X, F)) for z in zb]
    rng = np.random.default_rng(5)
    args = [cl.t] + X
    for _ in range(3):
        vals = [0.3] + list(rng.normal(scale=0.3, size=len(X)))
        z0, z1 = (_num(z, args, vals) for z in zb)
        assert _num(dz[0], args, vals) == pytest.approx(z1, rel=1e-9, abs=1e-12)
        assert _num(dz[1], args, vals) == pytest.approx(-25.0 * z0 - 10.0 * z1, rel=1e-9, abs=1e-12)


def test_sign_branches_of_a_valve_like_input():
    x, u, b = sp.symbols("x u b", real=True)
    xdot = [-x + b * u * sp.Piecewise((2, u > 0), (1, True))]
    sys = from_expressions(xdot, x, [x], u, b)
    assert set(sys.branches) == {1, -1}
    assert sp.simplify(sys.g[1][0] - 2 * b) == 0 and sp.simplify(sys.g[-1][0] - b) == 0
    law = linearizing_law(sys, [0.5], 1.0)
    assert law.r == 1


# ------------------------------------------------------------------ bad input

def test_output_that_never_reaches_the_input():
    x1, x2, u, b = sp.symbols("x1 x2 u b", real=True)
    sys = from_expressions([u, -b * x2], x2, [x1, x2], u, b)
    with pytest.raises(RelativeDegreeError, match="never reaches the input"):
        relative_degree(sys)


def test_input_gain_vanishing_at_the_operating_point():
    x, u, b = sp.symbols("x u b", real=True)
    sys = from_expressions([b * x * u], x, [x], u, b)
    with pytest.raises(RelativeDegreeError, match="vanishes at the operating point"):
        relative_degree(sys, [0.0], 1.0)
    assert relative_degree(sys, [1.0], 1.0) == 1


def test_output_without_state():
    x, u, b = sp.symbols("x u b", real=True)
    with pytest.raises(OutputNotStateDependentError, match="does not depend on the state"):
        from_expressions([-x + u], 2 * b, [x], u, b)


@pytest.mark.parametrize("rhs", ["u**2", "sin(u)", "x*exp(u)"])
def test_non_input_affine_dynamics(rhs):
    x, u, b = sp.symbols("x u b", real=True)
    with pytest.raises(NotInputAffineError, match="not affine"):
        from_expressions([sp.sympify(rhs, locals={"x": x, "u": u})], x, [x], u, b)


def test_output_depending_on_input_and_error_hierarchy():
    x, u, b = sp.symbols("x u b", real=True)
    with pytest.raises(NotInputAffineError) as info:
        from_expressions([-x + u], x + u, [x], u, b)
    assert isinstance(info.value, ValueError) and isinstance(info.value, IrodError)


def test_singular_correction_step_is_refused():
    sys = pendulum()
    law = linearizing_law(sys, [0.3, 0.0], 1.0)
    t = sp.Symbol("t")
    # C + K2 E = 1/l^2 - 2 K2 / l^3 = 0 at l = 1, K2 = 0.5
    with pytest.raises(InputError, match="K2"):
        build_closed_loop(law, 1.0, t, -sys.x[0], K2=0.5, k_b=[1.0, 1.0])


def test_theorem3_sensitivity_equilibrium_5_31_corrected():
    """eta_b0 = -[df0/deta]^-1 df0/db is d(eta*)/db, checked against FD of the equilibrium."""
    from scipy.optimize import fsolve

    from irod_mb.rfl import sensitivity_equilibrium
    e1, e2, b = sp.symbols("e1 e2 b", real=True)
    f0 = sp.Matrix([-b * e1 + sp.sin(e2) + 1, -2 * e2 + e1 ** 2 - b])
    fn = sp.lambdify([e1, e2, b], list(f0), "numpy")
    eq = lambda bv: fsolve(lambda e: fn(*e, bv), [0.5, 0.0], xtol=1e-14)  # noqa: E731
    b0, d = 1.5, 1e-6
    eta0 = eq(b0)
    got = sensitivity_equilibrium(f0, [e1, e2], b, eta0, b0)
    fd = (eq(b0 + d) - eq(b0 - d)) / (2 * d)
    assert got == pytest.approx(fd, rel=1e-6)
    # the order printed in (5.31), df0/db [df0/deta]^-1 without the minus, is not it
    J = np.array(f0.jacobian([e1, e2]).subs({e1: eta0[0], e2: eta0[1], b: b0}), float)
    Fb = np.array(f0.diff(b).subs({e1: eta0[0], e2: eta0[1], b: b0}), float).reshape(-1)
    assert not np.allclose(Fb @ np.linalg.inv(J), fd, rtol=1e-3)
    # (5.34): the augmented zero-dynamics Jacobian repeats the eigenvalues of df0/deta
    aug = augment(from_expressions(list(f0 + sp.Matrix([0, sp.Symbol("u")])), e1, [e1, e2],
                                   sp.Symbol("u"), b))
    X = [e1, e2] + list(aug.xb)
    Jaug = np.array(sp.Matrix.vstack(f0, aug.fb).jacobian(X).subs(
        {e1: eta0[0], e2: eta0[1], b: b0, aug.xb[0]: got[0], aug.xb[1]: got[1]}), float)
    assert np.sort_complex(np.linalg.eigvals(Jaug)) == pytest.approx(
        np.sort_complex(np.repeat(np.linalg.eigvals(J), 2)), rel=1e-6)  # defective: sqrt(eps)
