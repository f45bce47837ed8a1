"""Closed loops under (robust) feedback linearization, compiled for simulation.

The closed-loop state is X = (x, w, xi): plant state x, the outer controller's
states w (an integrator, say) and, for the robust design, the controller's
internal sensitivity model xi (a copy of the sensitivity dynamics 5.5 driven
by the measured x and the applied u, evaluated at the nominal parameter b0):

    xi' = f_b(x, xi; b0) + g_b(x, xi; b0) u + g(x; b0) u_b.

The plant uses the true parameter b; the controller always uses b0. The
closed-loop sensitivity S = dX/db (w.r.t. the plant's b) obeys
S' = dF/dX S + dF/db, which is (5.5) applied to the closed loop; it is
compiled here with lambdify and common-subexpression elimination.

For a plant whose g depends on the sign of u, one smooth vector field is
compiled per branch; :meth:`CompiledClosedLoop.branch` picks the branch whose
input has the branch's sign (the thesis's "three continuous cases": with
u = 0 both branches give the same vector field).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Mapping, Sequence

import numpy as np
import sympy as sp

from irod_mb.errors import InputError
from irod_mb.rfl.law import LinearizingLaw

__all__ = ["ClosedLoop", "CompiledClosedLoop", "build_closed_loop"]


@dataclass(frozen=True)
class ClosedLoop:
    """Symbolic closed loop X' = F_s(t, X, b) on each branch s.

    Attributes
    ----------
    t : sympy.Symbol
        Time.
    X : tuple of sympy.Symbol
        Closed-loop state (x, w, xi).
    b : sympy.Symbol
        The plant's parameter.
    F : dict
        Branch -> sympy.Matrix (len(X), 1).
    u : dict
        Branch -> applied input expression.
    outputs : dict
        Name -> expression in (t, X, b) (also per branch if given as dict).
    names : tuple of str
        State names.
    """

    t: sp.Symbol
    X: tuple
    b: sp.Symbol
    F: Mapping[int, sp.Matrix]
    u: Mapping[int, sp.Expr]
    outputs: Mapping[str, sp.Expr]
    names: tuple

    def compile(self) -> "CompiledClosedLoop":
        """Lambdify F, dF/dX, dF/db, u and the outputs (with cse)."""
        args = (self.t, list(self.X), self.b)
        fns = {}
        for s, F in self.F.items():
            J = F.jacobian(list(self.X))
            Fb = F.diff(self.b)
            u = self.u[s]
            # each function returns (u, value) so that one call also decides the branch
            fns[s] = (sp.lambdify(args, (u, F), "numpy", cse=True),
                      sp.lambdify(args, (u, J), "numpy", cse=True),
                      sp.lambdify(args, (u, Fb), "numpy", cse=True))
        outs = {}
        for name, e in self.outputs.items():
            grad = sp.Matrix([e]).jacobian(list(self.X))
            outs[name] = (sp.lambdify(args, e, "numpy", cse=True),
                          sp.lambdify(args, grad, "numpy", cse=True),
                          sp.lambdify(args, sp.diff(e, self.b), "numpy", cse=True))
        return CompiledClosedLoop(n=len(self.X), names=self.names, _fns=fns, _outs=outs)


@dataclass
class CompiledClosedLoop:
    """Numerical closed loop: rhs, Jacobians and outputs as NumPy functions.

    All functions take ``(t, X, b)`` with t in s, X of shape (n,), b scalar.
    """

    n: int
    names: tuple
    _fns: dict = field(repr=False)
    _outs: dict = field(repr=False)

    def _eval(self, which: int, t: float, X: np.ndarray, b: float):
        """(branch, u, value) of function ``which`` (0 = F, 1 = dF/dX, 2 = dF/db)."""
        fns = self._fns
        if 0 in fns:
            u, val = fns[0][which](t, X, b)
            return 0, u, val
        u, val = fns[1][which](t, X, b)
        if u > 0.0:
            return 1, u, val
        u, val = fns[-1][which](t, X, b)
        return -1, u, val

    def branch(self, t: float, X: np.ndarray, b: float) -> int:
        """The branch whose applied input has the branch's sign (0 if unbranched).

        The + branch is used when its input is positive, else the - branch
        (with u = 0 both give the same vector field).
        """
        return self._eval(0, t, X, b)[0]

    def rhs(self, t: float, X: np.ndarray, b: float) -> np.ndarray:
        """F(t, X, b), shape (n,)."""
        return np.asarray(self._eval(0, t, X, b)[2], float).reshape(-1)

    def jac(self, t: float, X: np.ndarray, b: float) -> np.ndarray:
        """dF/dX, shape (n, n)."""
        return np.asarray(self._eval(1, t, X, b)[2], float)

    def rhs_b(self, t: float, X: np.ndarray, b: float) -> np.ndarray:
        """dF/db (explicit), shape (n,)."""
        return np.asarray(self._eval(2, t, X, b)[2], float).reshape(-1)

    def input(self, t: float, X: np.ndarray, b: float) -> float:
        """The applied input u."""
        return float(self._eval(0, t, X, b)[1])

    def output(self, name: str, t: float, X: np.ndarray, b: float) -> float:
        """Output ``name`` at one point."""
        return float(self._outs[name][0](t, X, b))

    def output_sensitivity(self, name: str, t: float, X: np.ndarray, S: np.ndarray, b: float) -> float:
        """Total b-derivative of output ``name``: dy/dX S + dy/db."""
        fn, grad, yb = self._outs[name]
        return float(np.asarray(grad(t, X, b), float).reshape(-1) @ S + float(yb(t, X, b)))

    def output_names(self) -> tuple[str, ...]:
        """Names of the compiled outputs."""
        return tuple(self._outs)


def build_closed_loop(law: LinearizingLaw, b0: float, t: sp.Symbol, nu: sp.Expr, *,
                      w: Sequence[sp.Symbol] = (), wdot: Sequence[sp.Expr] = (),
                      K2: float | None = None, k_b: Sequence[float] | None = None,
                      outputs: Mapping[str, sp.Expr] | None = None,
                      substitutions: Mapping[sp.Symbol, float] | None = None) -> ClosedLoop:
    """Assemble the closed loop of a plant with a (robust) linearizing controller.

    Parameters
    ----------
    law : LinearizingLaw
        Pieces of (5.37)-(5.38) for the plant.
    b0 : float
        The controller's (nominal) parameter value.
    t : sympy.Symbol
        Time symbol (references may depend on it).
    nu : sympy.Expr
        Outer law for nu in terms of t, x, w (the controller's view of the
        plant, with b meaning b0).
    w, wdot : sequences of sympy
        Extra controller states and their dynamics.
    K2 : float, optional
        Step size of the robust correction; None gives the nominal design.
    k_b : sequence of float, optional
        Gains of the sensitivity loop nu_b = -k_b . zeta_b (length r);
        required with K2.
    outputs : dict, optional
        Named outputs, expressions in (t, x, w, b).
    substitutions : dict, optional
        Numerical values of every other symbol (physical constants).

    Returns
    -------
    ClosedLoop
    """
    sys = law.sys
    subs = dict(substitutions or {})
    if sys.b in subs:
        raise InputError(f"substitutions must not fix the uncertain parameter {sys.b}")
    if len(w) != len(wdot):
        raise InputError(f"{len(w)} controller states but {len(wdot)} dynamics given")
    ctrl = {sys.b: b0}
    x = list(sys.x)
    X = x + list(w)
    names = [s.name for s in X]
    robust = K2 is not None
    if robust:
        if k_b is None or len(k_b) != law.r:
            raise InputError(f"k_b must have r = {law.r} gains for the sensitivity loop")
        if float(K2) < 0:
            raise InputError(f"K2 = {K2} must be >= 0")
        xi = list(law.aug.xb)
        X += xi
        names += [s.name for s in xi]
    F, U = {}, {}
    for s in sys.branches:
        nu_s = sp.sympify(nu)
        if robust:
            nu_b = -sum((k * z for k, z in zip(k_b, law.zeta_b)), sp.Integer(0))
            u_s, ub_s = law.u_robust(nu_s, nu_b, s, K2)
        else:
            u_s = law.u_nominal(nu_s, s)
        u_s = u_s.subs(ctrl)
        plant = sys.f + sys.g[s] * u_s
        rows = list(plant) + [sp.sympify(e) for e in wdot]
        if robust:
            xidot = (law.aug.fb + law.aug.gb[s] * u_s + sys.g[s] * ub_s.subs(ctrl)).subs(ctrl)
            rows += list(xidot)
        Fm = sp.Matrix(rows).subs(subs)
        if Fm.has(sp.zoo, sp.nan, sp.oo, -sp.oo):
            raise InputError(
                f"the closed loop is singular on branch {s} (division by zero): with K2 = {K2} the "
                "correction denominator C + K2 E of u_b vanishes; choose another K2")
        F[s] = Fm
        U[s] = u_s.subs(subs)
    outs = {k: sp.sympify(v).subs(subs) for k, v in (outputs or {}).items()}
    free = set().union(*(Fm.free_symbols for Fm in F.values())) - set(X) - {t, sys.b}
    if free:
        raise InputError(f"closed loop has symbols without values: {sorted(map(str, free))}; "
                         "give them in substitutions")
    return ClosedLoop(t=t, X=tuple(X), b=sys.b, F=F, u=U, outputs=outs, names=tuple(names))
