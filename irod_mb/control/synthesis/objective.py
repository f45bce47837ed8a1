"""The objective seam of the synthesis: one norm hook and one LMI block per objective.

The synthesis (:mod:`~irod_mb.control.synthesis.core`, :mod:`~.lmi`,
:mod:`~.bounds`, :mod:`~.bmi`) builds every Lyapunov inequality through
:meth:`Objective.lmi_block` and evaluates every closed loop through
:meth:`Objective.norm`; :class:`HInfObjective` (bounded-real lemma,
certified H-infinity norm) is the only implementation now. An H2 objective
is one new class here (its Gramian LMI block and its norm), with no change
to the steps that call them.
"""

from __future__ import annotations

from typing import Protocol

import cvxpy as cp
import numpy as np

from irod_mb.control.norms import hinf_norm
from irod_mb.errors import CertificateError

__all__ = ["Objective", "HInfObjective", "HINF", "bounded_real_block"]


def bounded_real_block(AP, PB, C, D, gamma):
    """The symmetric bounded-real block ``[[AP + AP^T, PB, C^T], [PB^T, -gamma I, D^T], [C, D, -gamma I]]``.

    Parameters
    ----------
    AP : (N, N) array or cvxpy expression
        ``P A`` (or ``A R`` in the dual form).
    PB : (N, nw) array or expression
        ``P B``.
    C : (nz, N) array or expression
    D : (nz, nw) array or expression
    gamma : float or cvxpy expression
        Level.

    Returns
    -------
    ndarray or cvxpy expression, shape (N + nw + nz, N + nw + nz)
        ``< 0`` (with ``P > 0``) iff ``||C (sI - A)^-1 B + D||_inf < gamma`` and A is stable.
    """
    nw, nz = PB.shape[1], C.shape[0]
    rows = [[AP + AP.T, PB, C.T], [PB.T, -gamma * np.eye(nw), D.T], [C, D, -gamma * np.eye(nz)]]
    if any(isinstance(x, cp.Expression) for r in rows for x in r) or isinstance(gamma, cp.Expression):
        M = cp.bmat(rows)
        return 0.5 * (M + M.T)
    M = np.block(rows)
    return 0.5 * (M + M.T)


class Objective(Protocol):
    """What the synthesis needs of an objective.

    Parameters
    ----------
    *args, **kwargs
        Not used (a protocol is not instantiated).

    Attributes
    ----------
    name : str
        Name of the objective.
    """

    name: str

    def norm(self, sys, *, fast: bool = True, min_decay: float = 0.0) -> float:
        """Certified closed-loop value (``inf`` if unstable or refused).

        Parameters
        ----------
        sys : StateSpace or tuple of ndarray
            The closed loop (``(A, B, C, D)`` allowed).
        fast : bool
            Cheaper evaluation (optimizer use) instead of the full certificate.
        min_decay : float
            Required stability margin, 1/s.

        Returns
        -------
        float
            The value, ``inf`` if unstable or refused.
        """

    def lmi_block(self, AP, PB, C, D, gamma):
        """The matrix inequality block (``< 0``) of the objective at level ``gamma``.

        Parameters
        ----------
        AP, PB, C, D : ndarray or cvxpy expression
            ``P A``, ``P B``, ``C``, ``D`` of the closed loop (see :func:`bounded_real_block`).
        gamma : float or cvxpy expression
            Level.

        Returns
        -------
        ndarray or cvxpy expression
            The symmetric block.
        """


class HInfObjective:
    """H-infinity: the bounded-real lemma and the certified norm of :mod:`irod_mb.control.norms`."""

    name = "H-infinity"

    def norm(self, sys, *, fast: bool = True, min_decay: float = 0.0) -> float:
        """Certified H-infinity norm; ``inf`` when unstable with the margin or refused.

        Parameters
        ----------
        sys : StateSpace or tuple of ndarray
            The closed loop (``(A, B, C, D)`` allowed).
        fast : bool
            Cheaper evaluation (optimizer use) instead of the full certificate.
        min_decay : float
            Required stability margin, 1/s.

        Returns
        -------
        float
            The norm, ``inf`` if unstable or refused.
        """
        try:
            return hinf_norm(sys, fast=fast, min_decay=min_decay)
        except CertificateError:
            return np.inf

    def lmi_block(self, AP, PB, C, D, gamma):
        """:func:`bounded_real_block`.

        Parameters
        ----------
        AP, PB, C, D : ndarray or cvxpy expression
            ``P A``, ``P B``, ``C``, ``D`` of the closed loop.
        gamma : float or cvxpy expression
            Level.

        Returns
        -------
        ndarray or cvxpy expression
            The symmetric bounded-real block.
        """
        return bounded_real_block(AP, PB, C, D, gamma)


HINF = HInfObjective()
