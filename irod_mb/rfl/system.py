"""Input-affine SISO systems with a parameter, and their sensitivity dynamics.

The systems are those of thesis eq. (5.1),

    x' = f(x, b) + g(x, b) u,      y = h(x, b),

given as sympy expressions. ``g`` may depend on the sign of ``u`` (a spool
valve's flow, eqs. 5.43-5.45): such a system is affine on each branch
``u > 0`` and ``u < 0`` and is stored as one ``g`` per branch.

This module provides the Lie derivatives and the relative degree r, the total
parameter derivative (.)_b = d(.)/db + d(.)/dx x_b (eqs. 5.2, 5.8-5.13), the
sensitivity-augmented system (5.5) and the numerical check of Theorem 1
(relative degree [r, r] of the augmented system).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import sympy as sp

from irod_mb.rfl.errors import NotInputAffineError, OutputNotStateDependentError, RelativeDegreeError

__all__ = [
    "AffineSystem",
    "AugmentedSystem",
    "from_expressions",
    "lie_derivative",
    "total_derivative",
    "relative_degree",
    "sensitivity_symbols",
    "augment",
    "check_theorem1",
    "sensitivity_equilibrium",
]

#: Branch keys: 0 = one g for every u; +1 / -1 = g on u > 0 / u < 0.
BRANCHES = (0, 1, -1)


@dataclass(frozen=True)
class AffineSystem:
    """x' = f(x, b) + g_s(x, b) u, y = h(x, b) (thesis eq. 5.1).

    Attributes
    ----------
    x : tuple of sympy.Symbol
        State, length n.
    u : sympy.Symbol
        Input (scalar).
    b : sympy.Symbol
        Uncertain parameter (scalar).
    f : sympy.Matrix
        Drift, shape (n, 1).
    g : dict
        Input vector field per branch: ``{0: g}`` when g does not depend on the
        sign of u, else ``{1: g_plus, -1: g_minus}``; each shape (n, 1).
    h : sympy.Expr
        Output.
    """

    x: tuple
    u: sp.Symbol
    b: sp.Symbol
    f: sp.Matrix
    g: Mapping[int, sp.Matrix]
    h: sp.Expr

    @property
    def n(self) -> int:
        """State dimension."""
        return len(self.x)

    @property
    def branches(self) -> tuple[int, ...]:
        """Branch keys of ``g`` (``(0,)`` or ``(1, -1)``)."""
        return tuple(self.g)

    def xdot(self, branch: int = 0) -> sp.Matrix:
        """f + g_branch u, shape (n, 1).

        Parameters
        ----------
        branch : int
            Plant branch (+1, -1, or 0 when unbranched).
        """
        return self.f + self.g[branch if branch in self.g else self.branches[0]] * self.u


@dataclass(frozen=True)
class AugmentedSystem:
    """The sensitivity-augmented system (5.5) with state (x, x_b), inputs (u, u_b).

    Attributes
    ----------
    base : AffineSystem
        The system (5.1).
    xb : tuple of sympy.Symbol
        Sensitivity states x_b = dx/db, length n.
    ub : sympy.Symbol
        Input sensitivity u_b = du/db.
    fb : sympy.Matrix
        f_b = df/db + df/dx x_b, shape (n, 1).
    gb : dict
        g_b per branch, shape (n, 1) each.
    hb : sympy.Expr
        y_b = dh/db + dh/dx x_b.
    """

    base: AffineSystem
    xb: tuple
    ub: sp.Symbol
    fb: sp.Matrix
    gb: Mapping[int, sp.Matrix]
    hb: sp.Expr

    @property
    def X(self) -> tuple:
        """Augmented state (x, x_b), length 2n."""
        return tuple(self.base.x) + tuple(self.xb)

    def drift(self) -> sp.Matrix:
        """[f; f_b], shape (2n, 1)."""
        return sp.Matrix.vstack(self.base.f, self.fb)

    def input_matrix(self, branch: int = 0) -> sp.Matrix:
        """[[g, 0], [g_b, g]] for the inputs (u, u_b), shape (2n, 2).

        Parameters
        ----------
        branch : int
            Plant branch (+1, -1, or 0 when unbranched).
        """
        g = self.base.g[branch]
        gb = self.gb[branch]
        zero = sp.zeros(len(g), 1)
        return sp.Matrix.vstack(sp.Matrix.hstack(g, zero), sp.Matrix.hstack(gb, g))


def _as_column(expr, name: str, n: int | None = None) -> sp.Matrix:
    m = sp.Matrix(expr) if not isinstance(expr, sp.MatrixBase) else sp.Matrix(expr)
    if m.shape[1] != 1:
        m = m.reshape(len(m), 1)
    if n is not None and m.shape[0] != n:
        from irod_mb.errors import DimensionError
        raise DimensionError(name, (n, 1), m.shape, "give one expression per state")
    return m


def _branch_substitute(expr: sp.Expr, u: sp.Symbol, sign: int) -> sp.Expr:
    """Evaluate the sign-dependent parts of ``expr`` on the branch sign(u) = sign."""
    us = sp.Symbol(u.name + "_branch", positive=True)
    val = us if sign > 0 else -us
    out = expr.subs(u, val)
    out = out.replace(sp.Heaviside, lambda *a: sp.Heaviside(*a))  # re-evaluate
    out = sp.piecewise_fold(out)
    return out.subs(us, u if sign > 0 else -u)


def _depends_on_sign(expr: sp.Expr, u: sp.Symbol) -> bool:
    return any(u in node.free_symbols for node in expr.atoms(sp.Piecewise, sp.Heaviside, sp.sign,
                                                              sp.Abs))


def from_expressions(xdot: Sequence[sp.Expr], y: sp.Expr, x: Sequence[sp.Symbol],
                     u: sp.Symbol, b: sp.Symbol) -> AffineSystem:
    """Split x' = xdot(x, u, b), y = y(x, b) into f + g u (per sign branch of u).

    Parameters
    ----------
    xdot : sequence of sympy.Expr
        Right-hand side, one expression per state (length n). It may contain
        ``Piecewise``/``Heaviside``/``sign`` of ``u`` (a dead band, a valve).
    y : sympy.Expr
        Output h(x, b); must not depend on u.
    x : sequence of sympy.Symbol
        State symbols, length n.
    u, b : sympy.Symbol
        Input and parameter.

    Returns
    -------
    AffineSystem

    Raises
    ------
    NotInputAffineError
        If a branch of xdot is not affine in u, or y depends on u.
    OutputNotStateDependentError
        If y does not depend on x.
    """
    x = tuple(x)
    F = _as_column(xdot, "xdot", len(x))
    h = sp.sympify(y)
    if u in h.free_symbols:
        raise NotInputAffineError(
            f"the output y = {h} depends on the input {u}: feedback linearization needs y = h(x, b); "
            "move the input into the dynamics")
    if not any(xi in h.free_symbols for xi in x):
        raise OutputNotStateDependentError(
            f"the output y = {h} does not depend on the state {x}: its relative degree is "
            "undefined; choose an output that is a function of the state")
    signs = (1, -1) if any(_depends_on_sign(e, u) for e in F) else (0,)
    f_by, g_by = {}, {}
    for s in signs:
        Fs = F.applyfunc(lambda e: _branch_substitute(e, u, s)) if s else F  # noqa: B023 - applied at once
        if any(_depends_on_sign(e, u) for e in Fs):
            raise NotInputAffineError(
                f"xdot depends on u through a nonsmooth function other than its sign: {list(Fs)}; "
                "write it with Piecewise/Heaviside on the sign of u")
        g = Fs.diff(u)
        if any(sp.simplify(gi.diff(u)) != 0 for gi in g):
            bad = [i for i, gi in enumerate(g) if sp.simplify(gi.diff(u)) != 0]
            raise NotInputAffineError(
                f"xdot is not affine in {u} (row(s) {bad} have a nonzero second derivative in {u}); "
                "the tool needs x' = f(x, b) + g(x, b) u, e.g. add an integrator on the input")
        f_by[s] = sp.simplify(Fs.subs(u, 0))
        g_by[s] = g
    f = f_by[signs[0]]
    if any(sp.simplify(fi - fj) != 0 for fi, fj in zip(f, f_by[signs[-1]])):
        raise NotInputAffineError("the drift f(x, b) = xdot(u = 0) differs between the branches u > 0 "
                                  "and u < 0; the sign dependence must multiply u")
    return AffineSystem(x=x, u=u, b=b, f=f, g=g_by, h=h)


def lie_derivative(phi: sp.Expr, v: sp.Matrix, x: Sequence[sp.Symbol]) -> sp.Expr:
    """L_v phi = (d phi / dx) v (scalar).

    Parameters
    ----------
    phi : sympy.Expr
        Scalar function of x.
    v : sympy.Matrix, shape (n, 1)
        Vector field.
    x : sequence of sympy.Symbol
        The state.
    """
    return sum((sp.diff(phi, xi) * vi for xi, vi in zip(x, v)), sp.Integer(0))


def sensitivity_symbols(x: Sequence[sp.Symbol], b: sp.Symbol) -> tuple:
    """Symbols x_b for dx/db, named ``<x>_<b>`` (e.g. ``P_A_rho``).

    Parameters
    ----------
    x : sequence of sympy.Symbol
        The state.
    b : sympy.Symbol
        The parameter.
    """
    return tuple(sp.Symbol(f"{xi.name}_{b.name}", real=True) for xi in x)


def total_derivative(phi, x: Sequence[sp.Symbol], xb: Sequence[sp.Symbol], b: sp.Symbol,
                     extra: Mapping[sp.Symbol, sp.Expr] | None = None):
    """The total b-derivative (.)_b = d(.)/db + d(.)/dx x_b (eq. 5.2, 5.8).

    ``phi`` may be a scalar or a Matrix. ``extra`` maps further symbols (an
    input u) to their sensitivities (u_b).

    Parameters
    ----------
    phi : sympy.Expr or sympy.Matrix
        Expression in x and b.
    x, xb : sequence of sympy.Symbol
        The state and its sensitivity symbols.
    b : sympy.Symbol
        The parameter.
    extra : dict, optional
        Other symbols with known b-derivatives, ``symbol -> derivative``.
    """
    def one(e):
        e = sp.sympify(e)
        out = sp.diff(e, b) + sum((sp.diff(e, xi) * xbi for xi, xbi in zip(x, xb)), sp.Integer(0))
        for s, sb in (extra or {}).items():
            out += sp.diff(e, s) * sb
        return out
    if isinstance(phi, sp.MatrixBase):
        return phi.applyfunc(one)
    return one(phi)


def _is_zero(expr: sp.Expr, sys: AffineSystem, points) -> bool:
    """Identically zero: symbolic simplification, confirmed at sample points."""
    if expr == 0:
        return True
    e = sp.simplify(expr)
    if e == 0:
        return True
    syms = list(sys.x) + [sys.b]
    fn = sp.lambdify(syms, e, "numpy")
    for p in points:
        with np.errstate(all="ignore"):
            val = complex(fn(*p))
        if np.isfinite(val) and abs(val) > 1e-12:
            return False
    return not points


def _sample_points(sys: AffineSystem, x0, b0, count: int = 4, seed: int = 0) -> list:
    if x0 is None:
        return []
    rng = np.random.default_rng(seed)
    x0 = np.asarray(x0, float)
    scale = np.maximum(np.abs(x0), 1.0) * 1e-2
    return [tuple(x0 + scale * rng.standard_normal(x0.size)) + (float(b0),) for _ in range(count)]


def relative_degree(sys: AffineSystem, x0: Sequence[float] | None = None, b0: float | None = None) -> int:
    """The relative degree r: L_g L_f^k h = 0 for k < r - 1, L_g L_f^(r-1) h != 0.

    Parameters
    ----------
    sys : AffineSystem
    x0 : sequence of float, optional
        Operating point (length n). When given, L_g L_f^(r-1) h must be nonzero
        there on every branch (the relative degree is a local notion), and
        "identically zero" is also confirmed at random points near x0.
    b0 : float, optional
        Parameter value at the operating point (required with x0).

    Raises
    ------
    RelativeDegreeError
        No L_g L_f^k h, k < n, is nonzero, or it vanishes at x0.
    """
    if x0 is not None and len(x0) != sys.n:
        from irod_mb.errors import DimensionError
        raise DimensionError("x0", (sys.n,), np.shape(x0))
    points = _sample_points(sys, x0, b0)
    phi = sys.h
    for k in range(sys.n):
        gains = {s: sp.simplify(lie_derivative(phi, g, sys.x)) for s, g in sys.g.items()}
        if not all(_is_zero(v, sys, points) for v in gains.values()):
            if x0 is not None:
                subs = dict(zip(sys.x, x0)) | {sys.b: b0}
                for s, v in gains.items():
                    val = complex(sp.N(v.subs(subs)))
                    if abs(val) < 1e-12 or not np.isfinite(val):
                        raise RelativeDegreeError(
                            f"L_g L_f^{k} h = {v} vanishes at the operating point x0 = {list(x0)} "
                            f"(branch {s}): the relative degree is not defined there; choose another "
                            "operating point or output")
            return k + 1
        phi = sp.simplify(lie_derivative(phi, sys.f, sys.x))
    raise RelativeDegreeError(
        f"L_g L_f^k h is identically zero for every k < n = {sys.n}: the output {sys.h} never "
        "reaches the input, so the relative degree is not defined; choose another output")


def augment(sys: AffineSystem) -> AugmentedSystem:
    """The sensitivity-augmented system (5.5): x_b' = f_b + g_b u + g u_b, y_b = h_b.

    Parameters
    ----------
    sys : AffineSystem
        The plant.
    """
    xb = sensitivity_symbols(sys.x, sys.b)
    ub = sp.Symbol(f"{sys.u.name}_{sys.b.name}", real=True)
    fb = total_derivative(sys.f, sys.x, xb, sys.b)
    gb = {s: total_derivative(g, sys.x, xb, sys.b) for s, g in sys.g.items()}
    hb = total_derivative(sys.h, sys.x, xb, sys.b)
    return AugmentedSystem(base=sys, xb=xb, ub=ub, fb=fb, gb=gb, hb=hb)


def check_theorem1(sys: AffineSystem, points: Iterable[Sequence[float]], b0: float,
                   *, rtol: float = 1e-9) -> tuple[int, int]:
    """Relative degree vector of the augmented system (5.5), computed numerically.

    For each output Y_i in (y, y_b) find the smallest k with
    L_G L_F^(k-1) Y_i != 0 (G = [[g, 0], [g_b, g]] the input matrix of (u, u_b)),
    evaluating the Lie derivatives at the given augmented points
    (each of length 2n: x then x_b). Theorem 1 says the answer is (r, r).

    Parameters
    ----------
    sys : AffineSystem
        The plant.
    points : iterable of sequence of float
        Augmented points ``(x, x_b)``, each of length 2n.
    b0 : float
        Parameter value at which the derivatives are evaluated.
    rtol : float
        A Lie derivative counts as zero below ``rtol`` times the largest seen.

    Returns
    -------
    r_y : int
        Relative degree of y.
    r_yb : int
        Relative degree of y_b.
    """
    aug = augment(sys)
    X = aug.X
    F = aug.drift()
    pts = [tuple(p) + (b0,) for p in points]
    out = []
    for Y in (sys.h, aug.hb):
        phi, found = Y, None
        for k in range(sys.n):
            row = []
            for s in sys.branches:
                G = aug.input_matrix(s)
                for j in range(2):
                    e = lie_derivative(phi, G[:, j], X)
                    fn = sp.lambdify(list(X) + [sys.b], e, "numpy")
                    row.extend(abs(float(fn(*p))) for p in pts)
            ref = max(1.0, max(abs(float(sp.lambdify(list(X) + [sys.b], phi, "numpy")(*p)))
                               for p in pts))
            if max(row) > rtol * ref:
                found = k + 1
                break
            phi = lie_derivative(phi, F, X)
        if found is None:
            raise RelativeDegreeError("the augmented system has no defined relative degree at the "
                                      "given points")
        out.append(found)
    return out[0], out[1]


def sensitivity_equilibrium(f0: sp.Matrix, eta: Sequence[sp.Symbol], b: sp.Symbol,
                            eta0: Sequence[float], b0: float) -> np.ndarray:
    """Steady state eta_b0 of the sensitivity zero dynamics (Theorem 3, eq. 5.31 corrected).

    At an equilibrium f0(eta0, b0) = 0 of the zero dynamics eta' = f0(eta, b),
    differentiating f0(eta*(b), b) = 0 gives

        eta_b0 = -[d f0 / d eta]^-1 d f0 / d b,

    the derivative of the equilibrium w.r.t. b (the thesis prints the factors
    in the other order and without the minus sign).

    Parameters
    ----------
    f0 : sympy.Matrix, shape (m, 1)
    eta : sequence of sympy.Symbol, length m
    b : sympy.Symbol
    eta0 : sequence of float, length m
        The equilibrium.
    b0 : float

    Returns
    -------
    ndarray, shape (m,)
    """
    subs = dict(zip(eta, eta0)) | {b: b0}
    F = sp.Matrix(f0)
    J = np.array(F.jacobian(list(eta)).subs(subs), dtype=float)
    Fb = np.array(F.diff(b).subs(subs), dtype=float).reshape(-1)
    return -np.linalg.solve(J, Fb)
