"""Exceptions of the mechanism layer (spec loading, assembly, linearization).

Each names what was wrong and where; all derive from the shared hierarchy in
:mod:`irod_mb.errors`, so ``except InputError`` or ``except NumericalError``
catches them too.
"""

from __future__ import annotations

from irod_mb.errors import InputError, ModelError, NumericalError

__all__ = [
    "SpecError",
    "URDFError",
    "UnknownFrameError",
    "RedundantConstraintError",
    "InconsistentConstraintError",
    "AssemblyError",
    "ParameterError",
    "NotEquilibriumError",
    "SingularMassError",
    "EquilibriumError",
]


class SpecError(ModelError):
    """The TOML spec is malformed: a missing, unknown or ill-typed key."""


class URDFError(ModelError):
    """The URDF file is missing, is not well-formed XML, or Pinocchio refuses it."""


class UnknownFrameError(ModelError):
    """A loop, force, actuator or sensor names a frame or joint the URDF lacks."""


class RedundantConstraintError(ModelError):
    """Loop-closure rows are linearly dependent (the constraint Jacobian lacks rank)."""


class InconsistentConstraintError(ModelError):
    """Loop closures contradict each other: no pose satisfies all of them."""


class AssemblyError(NumericalError):
    """Newton on the loop constraints (and targets) did not reach Phi(q) = 0."""


class EquilibriumError(NumericalError):
    """No static equilibrium was found for the given targets and free inputs."""


class ParameterError(InputError):
    """A parameter name is unknown, or its value is NaN, infinite or out of bounds."""


class NotEquilibriumError(InputError):
    """A linearization was requested at a point that is not a static equilibrium."""


class SingularMassError(NumericalError):
    """The (reduced) mass matrix is singular: a massless body or a bad partition."""
