"""Exceptions of the robust feedback linearization tool.

Each derives from :class:`irod_mb.errors.ModelError` (an ``InputError``, hence
a ``ValueError``): the system handed to the tool is ill-posed for feedback
linearization.
"""

from __future__ import annotations

from irod_mb.errors import ModelError

__all__ = ["RelativeDegreeError", "OutputNotStateDependentError", "NotInputAffineError"]


class RelativeDegreeError(ModelError):
    """The relative degree is not defined (no Lie derivative reaches the input,
    or the input gain L_g L_f^(r-1) h vanishes at the operating point)."""


class OutputNotStateDependentError(ModelError):
    """The output h(x, b) does not depend on the state x."""


class NotInputAffineError(ModelError):
    """The dynamics are not of the form f(x, b) + g(x, b) u (on each sign branch of u)."""
