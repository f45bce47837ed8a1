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

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
import sympy as sp

from irod_mb.errors import InputError
from irod_mb.rfl.law import LinearizingLaw

__all__ = ["ClosedLoop", "CompiledClosedLoop", "build_closed_loop"]


@dataclass(frozen=True)
class ClosedLoop:
    """Symbolic closed loop X' = F_s(t, X, b, v(t, X)) on each branch s.

    The controller's signals v = (u) or (u, u_b) are kept as separate
    symbols: F is simple in (X, v), and dF/dX = F_X + F_v dv/dX is far cheaper
    to evaluate than the Jacobian of F with v substituted (v appears in every
    row). v uses only the controller's b0, never the plant's b.

    Attributes
    ----------
    t : sympy.Symbol
        Time.
    X : tuple of sympy.Symbol
        Closed-loop state (x, w, xi).
    b : sympy.Symbol
        The plant's parameter.
    F : dict
        Branch -> sympy.Matrix (len(X), 1) in terms of (t, X, b, V).
    V : tuple of sympy.Symbol
        Symbols of the controller signals: applied u, then (robust design)
        u_b and the input that drives the sensitivity model.
    v : dict
        Branch -> tuple of expressions of V in (t, X).
    outputs : dict
        Name -> expression in (t, X, b).
    names : tuple of str
        State names.
    """

    t: sp.Symbol
    X: tuple
    b: sp.Symbol
    F: Mapping[int, sp.Matrix]
    V: tuple
    v: Mapping[int, tuple]
    outputs: Mapping[str, sp.Expr]
    names: tuple

    @property
    def u(self) -> dict:
        """Branch -> applied input expression."""
        return {s: v[0] for s, v in self.v.items()}

    def vector_field(self, branch: int) -> sp.Matrix:
        """F on ``branch`` with the controller signals substituted, shape (n, 1).

        Parameters
        ----------
        branch : int
            Plant branch (+1, -1, or 0 when unbranched).
        """
        return self.F[branch].subs(dict(zip(self.V, self.v[branch])))

    def compile(self) -> CompiledClosedLoop:
        """Lambdify v, dv/dX, F, F_X, F_v, F_b and the outputs (with cse)."""
        X, V = list(self.X), list(self.V)
        args = (self.t, X, self.b)
        argsv = (self.t, X, self.b, V)
        fns = {}
        lam = lambda a, mat: sp.lambdify(a, list(mat), "math", cse=True)  # noqa: E731
        for s, F in self.F.items():
            v = sp.Matrix(self.v[s])
            # scalar code on Python floats ("math" module) beats NumPy ufuncs on
            # 0-d values; outputs are flat lists (lambdify's cse skips nested ones)
            fns[s] = (lam(args, v), lam(args, v.jacobian(X)), lam(argsv, F),
                      lam(argsv, list(F.jacobian(X)) + list(F.jacobian(V))), lam(argsv, F.diff(self.b)))
        outs = {}
        for name, e in self.outputs.items():
            grad = sp.Matrix([e]).jacobian(X)
            outs[name] = (sp.lambdify(args, e, "numpy", cse=True),
                          sp.lambdify(args, grad, "numpy", cse=True),
                          sp.lambdify(args, sp.diff(e, self.b), "numpy", cse=True))
        return CompiledClosedLoop(n=len(self.X), names=self.names, _fns=fns, _outs=outs)


@dataclass
class CompiledClosedLoop:
    """Numerical closed loop: rhs, Jacobians and outputs as NumPy functions.

    All functions take ``(t, X, b)`` with t in s, X of shape (n,), b scalar.

    Attributes
    ----------
    n : int
        Number of states.
    names : tuple of str
        State names.
    """

    n: int
    names: tuple
    _fns: dict = field(repr=False)
    _outs: dict = field(repr=False)

    def _signals(self, t: float, X: list, b: float):
        """(branch, v): the branch whose applied input has the branch's sign."""
        fns = self._fns
        if 0 in fns:
            return 0, fns[0][0](t, X, b)
        v = fns[1][0](t, X, b)
        if v[0] > 0.0:
            return 1, v
        return -1, fns[-1][0](t, X, b)

    @staticmethod
    def _args(t, X, b):
        return float(t), np.asarray(X, float).tolist(), float(b)

    def branch(self, t: float, X: np.ndarray, b: float) -> int:
        """The branch in use: + when its input is positive, else - (0 if unbranched).

        With u = 0 both branches give the same vector field.

        Parameters
        ----------
        t : float
            Time (s).
        X : ndarray, shape (n,)
            Closed-loop state.
        b : float
            The plant's parameter value.
        """
        return self._signals(*self._args(t, X, b))[0]

    def rhs(self, t: float, X: np.ndarray, b: float) -> np.ndarray:
        """F(t, X, b), shape (n,).

        Parameters
        ----------
        t : float
            Time (s).
        X : ndarray, shape (n,)
            Closed-loop state.
        b : float
            The plant's parameter value.
        """
        t, X, b = self._args(t, X, b)
        s, v = self._signals(t, X, b)
        return np.array(self._fns[s][2](t, X, b, v), float).reshape(-1)

    def jac(self, t: float, X: np.ndarray, b: float) -> np.ndarray:
        """dF/dX = F_X + F_v dv/dX, shape (n, n).

        Parameters
        ----------
        t : float
            Time (s).
        X : ndarray, shape (n,)
            Closed-loop state.
        b : float
            The plant's parameter value.
        """
        t, X, b = self._args(t, X, b)
        s, v = self._signals(t, X, b)
        n = self.n
        JV = np.array(self._fns[s][3](t, X, b, v), float)
        FX, Fv = JV[:n * n].reshape(n, n), JV[n * n:].reshape(n, -1)
        return FX + Fv @ np.array(self._fns[s][1](t, X, b), float).reshape(Fv.shape[1], n)

    def rhs_b(self, t: float, X: np.ndarray, b: float) -> np.ndarray:
        """dF/db (explicit; the controller signals do not depend on the plant's b), shape (n,).

        Parameters
        ----------
        t : float
            Time (s).
        X : ndarray, shape (n,)
            Closed-loop state.
        b : float
            The plant's parameter value.
        """
        t, X, b = self._args(t, X, b)
        s, v = self._signals(t, X, b)
        return np.array(self._fns[s][4](t, X, b, v), float).reshape(-1)

    def input(self, t: float, X: np.ndarray, b: float) -> float:
        """The applied input u.

        Parameters
        ----------
        t : float
            Time (s).
        X : ndarray, shape (n,)
            Closed-loop state.
        b : float
            The plant's parameter value.
        """
        return float(self._signals(*self._args(t, X, b))[1][0])

    def output(self, name: str, t: float, X: np.ndarray, b: float) -> float:
        """Output ``name`` at one point.

        Parameters
        ----------
        name : str
            An output of the closed loop.

        t : float
            Time (s).
        X : ndarray, shape (n,)
            Closed-loop state.
        b : float
            The plant's parameter value.
        """
        return float(self._outs[name][0](t, X, b))

    def output_sensitivity(self, name: str, t: float, X: np.ndarray, S: np.ndarray, b: float) -> float:
        """Total b-derivative of output ``name``: dy/dX S + dy/db.

        Parameters
        ----------
        name : str
            An output of the closed loop.
        t : float
            Time (s).
        X : ndarray, shape (n,)
            Closed-loop state.
        S : ndarray, shape (n,)
            State sensitivity dX/db.
        b : float
            The plant's parameter value.
        """
        fn, grad, yb = self._outs[name]
        return float(np.asarray(grad(t, X, b), float).reshape(-1) @ S + float(yb(t, X, b)))

    def output_names(self) -> tuple[str, ...]:
        """Names of the compiled outputs."""
        return tuple(self._outs)


def build_closed_loop(law: LinearizingLaw, b0: float, t: sp.Symbol, nu: sp.Expr, *,
                      w: Sequence[sp.Symbol] = (), wdot: Sequence[sp.Expr] = (),
                      K2: float | None = None, k_b: Sequence[float] | None = None,
                      coupling: str = "applied",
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
    coupling : {"applied", "nominal"}
        Input that drives the controller's sensitivity model and (5.38): the
        applied u = u_nom + K2 u_b (default) or u_nom
        (see :meth:`LinearizingLaw.u_robust`).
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
    Usym = sp.Symbol(f"{sys.u.name}_applied", real=True)
    V = (Usym,) + ((sp.Symbol(f"{law.aug.ub.name}_applied", real=True),
                    sp.Symbol(f"{sys.u.name}_model", real=True)) if robust else ())
    F, v = {}, {}
    for s in sys.branches:
        F[s], v[s] = _branch(law, s, nu, wdot, V, ctrl, subs, K2, k_b, coupling)
    outs = {k: sp.sympify(e).subs(subs) for k, e in (outputs or {}).items()}
    free = (set().union(*(Fm.free_symbols for Fm in F.values()))
            | set().union(*(e.free_symbols for vs in v.values() for e in vs))) - set(X) - set(V) - {t, sys.b}
    if free:
        raise InputError(f"closed loop has symbols without values: {sorted(map(str, free))}; "
                         "give them in substitutions")
    return ClosedLoop(t=t, X=tuple(X), b=sys.b, F=F, V=V, v=v, outputs=outs, names=tuple(names))


def _branch(law: LinearizingLaw, s, nu, wdot, V, ctrl, subs, K2, k_b, coupling):
    """Closed-loop right-hand side and controller inputs on plant branch ``s``.

    Returns ``(F, v)``: the state derivative (a sympy Matrix in the applied
    inputs ``V``) and the expressions of ``V`` (nominal: ``u``; robust:
    ``u``, ``u_b`` and the input that drives the sensitivity model).
    """
    sys = law.sys
    robust = K2 is not None
    nu_s = sp.sympify(nu)
    if robust:
        nu_b = -sum((k * z for k, z in zip(k_b, law.zeta_b)), sp.Integer(0))
        u_s, ub_s = law.u_robust(nu_s, nu_b, s, K2, coupling)
        um_s = u_s if coupling == "applied" else law.u_nominal(nu_s, s)
        v_s = tuple(e.subs(ctrl).subs(subs) for e in (u_s, ub_s, um_s))
    else:
        v_s = (law.u_nominal(nu_s, s).subs(ctrl).subs(subs),)
    rows = list(sys.f + sys.g[s] * V[0]) + [sp.sympify(e) for e in wdot]
    if robust:
        xidot = (law.aug.fb + law.aug.gb[s] * V[2] + sys.g[s] * V[1]).subs(ctrl)
        rows += list(xidot)
    Fm = sp.Matrix(rows).subs(subs)
    if any(e.has(sp.zoo, sp.nan, sp.oo, -sp.oo) for e in list(Fm) + list(v_s)):
        raise InputError(
            f"the closed loop is singular on branch {s} (division by zero): with K2 = {K2} the "
            "correction denominator C + K2 E of u_b vanishes; choose another K2")
    return Fm, v_s
