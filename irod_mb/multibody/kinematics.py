"""Point kinematics on a Pinocchio tree of one-degree-of-freedom joints.

Position Jacobians of points fixed in frames and the Hessian of a world-fixed
force's work, ``d^2 (f . p(q)) / dq^2``: the stiffness of a constant world
force applied at a moving point (loop-closure forces, springs, actuators).

For one-DoF joints with world-frame twists ``S_j = (v_j, w_j)`` (columns of
``data.J``, linear part at the world origin), the point velocity column is
``P_j = v_j + w_j x p`` and, for ``a`` an ancestor of (or equal to) ``b`` on
the point's support chain, ``d P_b / d q_a = w_a x P_b`` while
``d P_a / d q_b = w_a x P_b`` as well (the Jacobi identity makes the two
orders agree). Hence ``H[a, b] = f . (w_a x P_b)`` for ``a <= b``.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

__all__ = ["point_jacobian", "force_hessian", "symmetrize_upper"]


@lru_cache(maxsize=64)
def _lower_mask(n: int) -> np.ndarray:
    return np.tri(n, k=-1, dtype=bool)


def symmetrize_upper(G: np.ndarray) -> np.ndarray:
    """The symmetric matrix whose upper triangle (with diagonal) is that of ``G``."""
    return np.where(_lower_mask(G.shape[0]), G.T, G)


def _cross_cols(W: np.ndarray, p: np.ndarray) -> np.ndarray:
    """``w_j x p`` for every column ``w_j`` of ``W`` (3, n); faster than ``np.cross`` here."""
    out = np.empty_like(W)
    out[0] = W[1] * p[2] - W[2] * p[1]
    out[1] = W[2] * p[0] - W[0] * p[2]
    out[2] = W[0] * p[1] - W[1] * p[0]
    return out


def point_jacobian(J6: np.ndarray, p: np.ndarray, cols: np.ndarray, nv: int) -> np.ndarray:
    """Linear velocity Jacobian of the world point ``p`` carried by a frame.

    Parameters
    ----------
    J6 : ndarray, shape (6, nv)
        ``data.J`` after ``computeJointJacobians`` (world frame, linear first).
    p : ndarray, shape (3,)
        World position of the point (m).
    cols : ndarray of int
        Velocity indices of the joints supporting the frame, root first.
    nv : int
        Number of velocity coordinates.

    Returns
    -------
    ndarray, shape (3, nv)
        ``d p / d q`` (m per unit coordinate).
    """
    out = np.zeros((3, nv))
    if cols.size:
        V = J6[:3, cols]
        W = J6[3:, cols]
        out[:, cols] = V + _cross_cols(W, p)
    return out


def force_hessian(J6: np.ndarray, p: np.ndarray, cols: np.ndarray, nv: int, f: np.ndarray,
                  full: bool = False) -> np.ndarray:
    """Hessian of ``f . p(q)`` for a constant world force ``f`` at point ``p``.

    Parameters
    ----------
    J6, p, cols, nv
        As in :func:`point_jacobian`.
    f : ndarray, shape (3,)
        World force (N), held constant.
    full : bool
        ``cols`` is every coordinate (skips the scatter).

    Returns
    -------
    ndarray, shape (nv, nv)
        Symmetric; ``d (J_p^T f) / d q`` (N m per unit coordinate squared).
    """
    H = np.zeros((nv, nv))
    if cols.size:
        V = J6[:3, cols]
        W = J6[3:, cols]
        P = V + _cross_cols(W, p)
        # G[a, b] = f . (w_a x P_b) = (P_b) . (f x w_a) = -(w_a x f) . P_b
        G = -(_cross_cols(W, f).T @ P)
        Hs = symmetrize_upper(G)
        if full:
            return Hs
        H[np.ix_(cols, cols)] = Hs
    return H
