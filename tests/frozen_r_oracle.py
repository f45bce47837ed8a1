"""A deliberately wrong linearizer: the coordinate-partitioning model with ``R`` frozen.

Dropping ``dR/dq`` removes the constraint-force stiffness
``R^T d(Phi_q^T lambda0)/dq R`` from the stiffness block of ``A``. On a closed
chain that carries loop forces the result is wrong, and the tests show the
analytic linearizer and the finite-difference oracle both disagree with it,
so their agreement with each other is not trivial.

The variant is built by running the library's :func:`linearize` on a view of the
mechanism whose :class:`StaticTerms` carry a zero constraint stiffness; no
second copy of the linearizer exists.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from irod_mb.multibody.linearize import LinearModel, Partition, linearize
from irod_mb.multibody.mechanism import Mechanism
from irod_mb.multibody.operating import OperatingPoint

__all__ = ["linearize_frozen_R"]


class _FrozenRView:
    """``mech`` with ``static_terms(...).constraint_stiffness(lam) == 0``; all else delegated."""

    def __init__(self, mech: Mechanism):
        self._mech = mech

    def __getattr__(self, name):
        return getattr(self._mech, name)

    def static_terms(self, *args, **kwargs):
        st = self._mech.static_terms(*args, **kwargs)
        nv = self._mech.nv
        return dataclasses.replace(st, constraint_stiffness=lambda lam: np.zeros((nv, nv)))


def linearize_frozen_R(mech: Mechanism, op: OperatingPoint, partition: Partition | None = None,
                       **kwargs) -> LinearModel:
    """:func:`linearize` without the ``dR/dq`` (constraint stiffness) term: WRONG for loaded loops.

    Parameters
    ----------
    mech, op, partition, **kwargs
        As for :func:`irod_mb.multibody.linearize.linearize`.

    Returns
    -------
    LinearModel
        Same states, inputs and outputs as the correct model.
    """
    return linearize(_FrozenRView(mech), op, partition=partition, **kwargs)
