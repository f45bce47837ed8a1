"""Exceptions of the mechanism layer (spec loading, assembly, linearization).

Each names what was wrong and where; all derive from the shared hierarchy in
:mod:`irod_mb.errors`, so ``except InputError`` or ``except NumericalError``
catches them too.

As in ``pint`` (whose ``DimensionalityError`` carries ``units1``, ``units2``...),
each exception also carries the data of its message as attributes, so a caller
can act on it without parsing text: ``ParameterError.name``, ``.value`` and
``.bounds``, ``AssemblyError.residual`` and so on (see each class's
``Attributes``). A field the raising site did not know is ``None``. The
message is passed whole (it is the same text as before the fields existed),
and an instance pickles with its fields (a process pool returns them intact).
"""

from __future__ import annotations

import functools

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


class _Fields:
    """Mixin: the message, plus the keyword fields listed in ``_fields`` as attributes."""

    _fields: tuple[str, ...] = ()

    def __init__(self, message: str, **fields):
        unknown = sorted(set(fields) - set(self._fields))
        if unknown:
            raise TypeError(f"{type(self).__name__} has no field(s) {unknown}; fields: {list(self._fields)}")
        super().__init__(message)
        for key in self._fields:
            setattr(self, key, fields.get(key))

    def __reduce__(self):
        fields = {key: getattr(self, key) for key in self._fields}
        return functools.partial(type(self), *self.args, **fields), ()


class SpecError(_Fields, ModelError):
    """The TOML spec is malformed: a missing, unknown or ill-typed key.

    Parameters
    ----------
    message : str
        The whole message (what was wrong, where, what to do).
    **fields
        The attributes below, by keyword; a field not given is ``None``.

    Attributes
    ----------
    path : pathlib.Path or None
        The spec file.
    key : str or None
        The offending key or name.
    """

    _fields = ("path", "key")


class URDFError(_Fields, ModelError):
    """The URDF file is missing, is not well-formed XML, or Pinocchio refuses it.

    Parameters
    ----------
    message : str
        The whole message (what was wrong, where, what to do).
    **fields
        The attributes below, by keyword; a field not given is ``None``.

    Attributes
    ----------
    path : pathlib.Path or None
        The URDF file.
    """

    _fields = ("path",)


class UnknownFrameError(_Fields, ModelError):
    """A loop, force, actuator or sensor names a frame or joint the URDF lacks.

    Parameters
    ----------
    message : str
        The whole message (what was wrong, where, what to do).
    **fields
        The attributes below, by keyword; a field not given is ``None``.

    Attributes
    ----------
    name : str or None
        The unknown frame, joint, loop, link or force name.
    known : tuple of str or None
        The names that would have been accepted.
    where : str or None
        The spec entry that named it.
    """

    _fields = ("name", "known", "where")


class RedundantConstraintError(_Fields, ModelError):
    """Loop-closure rows are linearly dependent (the constraint Jacobian lacks rank).

    Parameters
    ----------
    message : str
        The whole message (what was wrong, where, what to do).
    **fields
        The attributes below, by keyword; a field not given is ``None``.

    Attributes
    ----------
    loop : str or None
        The loop (or lock) whose rows repeat the others.
    singular_values : ndarray or None
        Singular values (or pivoted-QR diagonal) of the constraint Jacobian.
    """

    _fields = ("loop", "singular_values")


class InconsistentConstraintError(_Fields, ModelError):
    """Loop closures contradict each other: no pose satisfies all of them.

    Parameters
    ----------
    message : str
        The whole message (what was wrong, where, what to do).
    **fields
        The attributes below, by keyword; a field not given is ``None``.

    Attributes
    ----------
    loop : str or None
        The loop that can never close.
    distance : float or None
        Its constant gap (m).
    """

    _fields = ("loop", "distance")


class AssemblyError(_Fields, NumericalError):
    """Newton on the loop constraints (and targets) did not reach Phi(q) = 0.

    Parameters
    ----------
    message : str
        The whole message (what was wrong, where, what to do).
    **fields
        The attributes below, by keyword; a field not given is ``None``.

    Attributes
    ----------
    residual : float or None
        Largest residual reached (m, rad).
    iterations : int or None
        Iterations run.
    """

    _fields = ("residual", "iterations")


class EquilibriumError(_Fields, NumericalError):
    """No static equilibrium was found for the given targets and free inputs.

    Parameters
    ----------
    message : str
        The whole message (what was wrong, where, what to do).
    **fields
        The attributes below, by keyword; a field not given is ``None``.

    Attributes
    ----------
    residuals : dict or None
        ``constraint`` (m), ``equilibrium`` (N or N m) and ``targets`` residuals reached.
    iterations : int or None
        Newton iterations run.
    """

    _fields = ("residuals", "iterations")


class ParameterError(_Fields, InputError):
    """A parameter name is unknown, or its value is NaN, infinite or out of bounds.

    Parameters
    ----------
    message : str
        The whole message (what was wrong, where, what to do).
    **fields
        The attributes below, by keyword; a field not given is ``None``.

    Attributes
    ----------
    name : str or None
        The parameter.
    value : float or None
        The value refused (or the step, for a derivative step that does not fit).
    bounds : tuple of float or None
        ``(lo, hi)`` of the parameter.
    """

    _fields = ("name", "value", "bounds")


class NotEquilibriumError(_Fields, InputError):
    """A linearization was requested at a point that is not a static equilibrium.

    Parameters
    ----------
    message : str
        The whole message (what was wrong, where, what to do).
    **fields
        The attributes below, by keyword; a field not given is ``None``.

    Attributes
    ----------
    residual : float or None
        The violation found (m for the loops, N or N m for the forces).
    tolerance : float or None
        The largest violation accepted, same unit.
    """

    _fields = ("residual", "tolerance")


class SingularMassError(_Fields, NumericalError):
    """The (reduced) mass matrix is singular: a massless body or a bad partition.

    Parameters
    ----------
    message : str
        The whole message (what was wrong, where, what to do).
    **fields
        The attributes below, by keyword; a field not given is ``None``.

    Attributes
    ----------
    q : ndarray or None
        The configuration (m, rad).
    ratio : float or None
        The pivot ratio or condition number that was refused.
    """

    _fields = ("q", "ratio")
