"""Exceptions of the cases layer.

All derive from the shared hierarchy in :mod:`irod_mb.errors`. The pipeline
file and scenario errors (``PipelineError``, ``ScenarioError``) still live in
:mod:`irod_mb.cases.pipeline_spec` and :mod:`irod_mb.cases.pipeline`.
"""

from __future__ import annotations

from irod_mb.errors import NumericalError

__all__ = ["SimulationError"]


class SimulationError(NumericalError):
    """The closed-loop simulation failed (integrator failure, drift, blow-up)."""
