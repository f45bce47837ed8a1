"""Sensitivity-based robust feedback linearization (thesis chapter 5).

Pipeline::

    sympy model x' = f + g u, y = h   --from_expressions-->  AffineSystem
      --linearizing_law-->  LinearizingLaw (r, zeta, nu, nu_b: eqs. 5.37-5.38)
      --build_closed_loop-->  ClosedLoop (plant with b, controller with b0,
                              optional sensitivity model and K2 correction)
      --compile-->  CompiledClosedLoop (lambdify + cse)
      --simulate-->  Trajectory (Radau IIA, exact discrete sensitivities)

Modules: :mod:`~irod_mb.rfl.system` (Lie derivatives, relative degree, total
b-derivatives, augmented system 5.5, Theorem 1), :mod:`~irod_mb.rfl.law`,
:mod:`~irod_mb.rfl.closedloop`, :mod:`~irod_mb.rfl.integrate`,
:mod:`~irod_mb.rfl.errors`.
"""

from irod_mb.rfl.closedloop import ClosedLoop, CompiledClosedLoop, build_closed_loop
from irod_mb.rfl.errors import NotInputAffineError, OutputNotStateDependentError, RelativeDegreeError
from irod_mb.rfl.integrate import Trajectory, simulate
from irod_mb.rfl.law import LinearizingLaw, linearizing_law
from irod_mb.rfl.system import (
                                AffineSystem,
                                AugmentedSystem,
                                augment,
                                check_theorem1,
                                from_expressions,
                                lie_derivative,
                                relative_degree,
                                sensitivity_equilibrium,
                                sensitivity_symbols,
                                total_derivative,
)

__all__ = [
    "AffineSystem", "AugmentedSystem", "ClosedLoop", "CompiledClosedLoop", "LinearizingLaw",
    "NotInputAffineError", "OutputNotStateDependentError", "RelativeDegreeError", "Trajectory",
    "augment", "build_closed_loop", "check_theorem1", "from_expressions", "lie_derivative",
    "linearizing_law", "relative_degree", "sensitivity_equilibrium", "sensitivity_symbols", "simulate", "total_derivative",
]
