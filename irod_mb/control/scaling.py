"""Diagonal state scaling of a realization ``(A, B, C)`` (what MATLAB's ``ssbal`` does).

A sensitivity-augmented closed loop mixes outputs of very different size
(a weighted sensitivity channel can be 1e4 times a tracking error), so the
Hamiltonian of its Riccati equation can have a norm of 1e9 while the slow
weight poles put eigenvalues at 1e-2: relative to that norm they are on the
imaginary axis and the solvers refuse. A diagonal similarity ``x = T z``,
``T = diag(d)``, changes neither the transfer function nor the stability, and
with ``d`` chosen so that every state's row of ``[A, B]`` and column of
``[A; C]`` have about equal norms it brings the Hamiltonian's norm down to
that of ``A``.

:func:`state_scaling` finds ``d`` (powers of two, so the scaling is exact in
floating point) by Osborne's iteration on the off-diagonal part of ``A``
bordered by ``B`` and ``C``, the inputs and outputs kept unscaled.
"""

from __future__ import annotations

import numpy as np

__all__ = ["state_scaling"]


def state_scaling(A: np.ndarray, B: np.ndarray, C: np.ndarray, sweeps: int = 40) -> np.ndarray:
    """Diagonal ``d`` such that ``(T^-1 A T, T^-1 B, C T)``, ``T = diag(d)``, is balanced.

    Balanced: for every state ``i``, the norm of row ``i`` of ``[T^-1 A T, T^-1 B]``
    (diagonal left out) and that of column ``i`` of ``[T^-1 A T; C T]`` agree
    within a factor of 4.

    Parameters
    ----------
    A : ndarray, shape (n, n)
    B : ndarray, shape (n, m)
    C : ndarray, shape (p, n)
    sweeps : int
        Largest number of passes over the states.

    Returns
    -------
    ndarray, shape (n,)
        ``d``, positive powers of two (ones for a state with an empty row or column).
    """
    A = np.array(A, dtype=float)
    off = np.abs(A - np.diag(np.diag(A)))
    rows_b = np.sum(np.asarray(B, dtype=float) ** 2, axis=1)  # row norms^2 of B (scale 1/d^2)
    cols_c = np.sum(np.asarray(C, dtype=float) ** 2, axis=0)  # column norms^2 of C (scale d^2)
    n = len(A)
    d = np.ones(n)
    for _ in range(sweeps):
        changed = False
        for i in range(n):
            r2 = float(np.sum((off[i, :] * d / d[i]) ** 2) + rows_b[i] / d[i] ** 2)
            c2 = float(np.sum((off[:, i] * d[i] / d) ** 2) + cols_c[i] * d[i] ** 2)
            if r2 == 0.0 or c2 == 0.0:
                continue
            f = 2.0 ** np.round(0.25 * np.log2(r2 / c2))  # sqrt of the norm ratio
            if f != 1.0:
                d[i] *= f
                changed = True
        if not changed:
            break
    return d
