"""The feedback-linearizing input and its sensitivity-based correction.

For a system of relative degree r (thesis eqs. 5.36-5.38), with
zeta = (h, L_f h, ..., L_f^(r-1) h),

    nu   = a + C u,                 a = L_f^r h,  C = L_g L_f^(r-1) h     (5.37)
    nu_b = D + E u + C u_b,         D = (L_f^r h)_b,  E = (L_g L_f^(r-1) h)_b   (5.38)

where (.)_b is the total parameter derivative evaluated on the sensitivity
states x_b. The nominal input is u_nom = (nu - a) / C (5.4). The robust design
regulates the modelled output sensitivity zeta_b to zero with
nu_b = -k . zeta_b (the reference is parameter independent, w_b = 0) and
applies the correction u = u_nom + K2 u_b (the descent direction of 5.6-5.7).

Because the sensitivity model is driven by the input actually applied, u_b
solves nu_b = D + E (u_nom + K2 u_b) + C u_b, i.e.

    u_b = (nu_b - D - E u_nom) / (C + K2 E).

The correction is therefore only defined while C + K2 E has the sign of C.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import sympy as sp

from irod_mb.rfl.system import (
    AffineSystem,
    AugmentedSystem,
    augment,
    lie_derivative,
    relative_degree,
    total_derivative,
)

__all__ = ["LinearizingLaw", "linearizing_law"]


@dataclass(frozen=True)
class LinearizingLaw:
    """Symbolic pieces of (5.37)-(5.38) for one system.

    Attributes
    ----------
    sys : AffineSystem
    aug : AugmentedSystem
    r : int
        Relative degree.
    zeta : tuple of sympy.Expr
        (h, L_f h, ..., L_f^(r-1) h), the linear coordinates (5.24).
    zeta_b : tuple of sympy.Expr
        Their total b-derivatives (5.25), functions of (x, x_b, b).
    a : sympy.Expr
        L_f^r h.
    C : dict
        L_g L_f^(r-1) h per branch of g.
    D : sympy.Expr
        (L_f^r h)_b.
    E : dict
        (L_g L_f^(r-1) h)_b per branch.
    """

    sys: AffineSystem
    aug: AugmentedSystem
    r: int
    zeta: tuple
    zeta_b: tuple
    a: sp.Expr
    C: Mapping[int, sp.Expr]
    D: sp.Expr
    E: Mapping[int, sp.Expr]

    def total_b(self, expr):
        """Total b-derivative of ``expr`` on the sensitivity states x_b.

        Parameters
        ----------
        expr : sympy.Expr
            An expression in x and b.
        """
        return total_derivative(expr, self.sys.x, self.aug.xb, self.sys.b)

    def nu(self, u, branch: int) -> sp.Expr:
        """nu = L_f^r h + L_g L_f^(r-1) h u (5.37).

        Parameters
        ----------
        u : sympy.Expr
            The input.

        branch : int
            Plant branch (+1, -1, or 0 when unbranched).
        """
        return self.a + self.C[branch] * u

    def nu_b(self, u, ub, branch: int) -> sp.Expr:
        """nu_b = (L_f^r h)_b + (L_g L_f^(r-1) h)_b u + L_g L_f^(r-1) h u_b (5.38).

        Parameters
        ----------
        u : sympy.Expr
            The input.
        ub : sympy.Expr
            The sensitivity input u_b.

        branch : int
            Plant branch (+1, -1, or 0 when unbranched).
        """
        return self.D + self.E[branch] * u + self.C[branch] * ub

    def u_nominal(self, nu, branch: int) -> sp.Expr:
        """The linearizing input u = (nu - L_f^r h) / L_g L_f^(r-1) h (5.4).

        Parameters
        ----------
        nu : sympy.Expr
            The new input.

        branch : int
            Plant branch (+1, -1, or 0 when unbranched).
        """
        return (nu - self.a) / self.C[branch]

    def u_robust(self, nu, nu_b, branch: int, K2, coupling: str = "applied") -> tuple[sp.Expr, sp.Expr]:
        """(u, u_b) with u = u_nom + K2 u_b and u_b from (5.38).

        ``coupling="applied"`` (default) solves (5.38) for the input actually
        applied, u = u_nom + K2 u_b (see the module docstring);
        ``coupling="nominal"`` evaluates (5.38) at u_nom instead,
        u_b = (nu_b - D - E u_nom) / C.

        Parameters
        ----------
        nu : sympy.Expr
            The new input of the nominal law.
        nu_b : sympy.Expr
            The new input of the sensitivity loop.
        branch : int
            Plant branch (+1, -1, or 0 when unbranched).
        K2 : float
            Step size of the robust correction.
        coupling : {"applied", "nominal"}
            Input that drives (5.38): the applied ``u_nom + K2 u_b`` or ``u_nom``.
        """
        u0 = self.u_nominal(nu, branch)
        if coupling == "applied":
            ub = (nu_b - self.D - self.E[branch] * u0) / (self.C[branch] + K2 * self.E[branch])
        elif coupling == "nominal":
            ub = (nu_b - self.D - self.E[branch] * u0) / self.C[branch]
        else:
            from irod_mb.errors import InputError
            raise InputError(f"coupling must be 'applied' or 'nominal', got {coupling!r}")
        return u0 + K2 * ub, ub


def linearizing_law(sys: AffineSystem, x0: Sequence[float] | None = None,
                    b0: float | None = None) -> LinearizingLaw:
    """Compute the relative degree and the pieces of (5.37)-(5.38).

    Parameters
    ----------
    sys : AffineSystem
    x0, b0 : optional
        Operating point; the input gain must be nonzero there
        (see :func:`irod_mb.rfl.system.relative_degree`).

    Raises
    ------
    RelativeDegreeError
    """
    r = relative_degree(sys, x0, b0)
    aug = augment(sys)
    zeta = [sys.h]
    for _ in range(r - 1):
        zeta.append(sp.simplify(lie_derivative(zeta[-1], sys.f, sys.x)))
    a = lie_derivative(zeta[-1], sys.f, sys.x)
    C = {s: lie_derivative(zeta[-1], g, sys.x) for s, g in sys.g.items()}
    tb = lambda e: total_derivative(e, sys.x, aug.xb, sys.b)  # noqa: E731
    return LinearizingLaw(sys=sys, aug=aug, r=r, zeta=tuple(zeta),
                          zeta_b=tuple(tb(z) for z in zeta), a=a, C=C, D=tb(a),
                          E={s: tb(c) for s, c in C.items()})
