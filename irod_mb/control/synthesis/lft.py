"""The closed loop of a (sensitivity-augmented) plant and a controller as an LFT in the controller entries."""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import control
import numpy as np
from scipy.linalg import block_diag

from irod_mb.control.plant import GeneralizedPlant
from irod_mb.control.sensitivity import sensitivity_augment

__all__ = ["LFTModel"]


@dataclasses.dataclass(frozen=True, eq=False)
class LFTModel:
    """Closed-loop structure of one (augmented) plant for a controller of order nc.

    Build with :meth:`LFTModel.build`. ``k`` is the number of controller
    copies (1 + number of sensitivity parameters).

    Attributes
    ----------
    A0, B0, C0 : ndarray
        Open-loop state matrix and the controller's input and output maps.
    B0w, D0w, C0z, E0, D11 : ndarray
        Maps of w and to z (see the module docstring).
    k, nc, nu, ny : int
        Controller copies, order, inputs and outputs.
    """

    A0: np.ndarray
    B0: np.ndarray
    C0: np.ndarray
    B0w: np.ndarray
    D0w: np.ndarray
    C0z: np.ndarray
    E0: np.ndarray
    D11: np.ndarray
    k: int
    nc: int
    nu: int
    ny: int

    @classmethod
    def build(cls, plant: GeneralizedPlant, dplants: Sequence[GeneralizedPlant] = (),
              weights=None, nc: int = 0) -> LFTModel:
        """The LFT of ``plant`` (augmented with ``dplants`` and ``weights``) for order ``nc``.

        Parameters
        ----------
        plant : GeneralizedPlant
            Nominal plant.
        dplants : sequence of GeneralizedPlant
            Sensitivity plants (empty: nominal loop).
        weights : optional
            Sensitivity weights.
        nc : int
            Controller order.

        Returns
        -------
        LFTModel
            The model.
        """
        aug = sensitivity_augment(plant, dplants, weights) if len(dplants) else plant
        k = 1 + len(dplants)
        na, m = aug.n, k * nc
        A0 = block_diag(aug.A, np.zeros((m, m)))
        B0 = np.block([[np.zeros((na, m)), aug.B2], [np.eye(m), np.zeros((m, aug.nu))]])
        C0 = np.block([[np.zeros((m, na)), np.eye(m)], [aug.C2, np.zeros((aug.ny, m))]])
        B0w = np.vstack([aug.B1, np.zeros((m, aug.nw))])
        D0w = np.vstack([np.zeros((m, aug.nw)), aug.D21])
        C0z = np.hstack([aug.C1, np.zeros((aug.nz, m))])
        E0 = np.hstack([np.zeros((aug.nz, m)), aug.D12])
        return cls(A0, B0, C0, B0w, D0w, C0z, E0, aug.D11, k, nc, plant.nu, plant.ny)

    @property
    def N(self) -> int:
        """Closed-loop order."""
        return self.A0.shape[0]

    @property
    def n_theta(self) -> int:
        """Number of controller entries, ``(nc + nu) (nc + ny)``."""
        return (self.nc + self.nu) * (self.nc + self.ny)

    def theta_a(self, theta: np.ndarray) -> np.ndarray:
        """``[[kron(I,Ac), kron(I,Bc)], [kron(I,Cc), kron(I,Dc)]]``.

        Parameters
        ----------
        theta : (nc + nu, nc + ny) ndarray
            Controller ``[[Ac, Bc], [Cc, Dc]]``.

        Returns
        -------
        ndarray
            ``Theta_a``.
        """
        nc, k = self.nc, self.k
        Ac, Bc, Cc, Dc = theta[:nc, :nc], theta[:nc, nc:], theta[nc:, :nc], theta[nc:, nc:]
        if k == 1:
            return theta
        I = np.eye(k)
        return np.block([[np.kron(I, Ac), np.kron(I, Bc)], [np.kron(I, Cc), np.kron(I, Dc)]])

    def theta_grad(self, G: np.ndarray) -> np.ndarray:
        """Pull a gradient w.r.t. ``Theta_a`` back to ``Theta`` (sum over copies).

        Parameters
        ----------
        G : ndarray
            Gradient with respect to ``Theta_a``.

        Returns
        -------
        ndarray
            Gradient with respect to ``Theta``, shape (nc + nu, nc + ny).
        """
        nc, k, nu, ny = self.nc, self.k, self.nu, self.ny
        if k == 1:
            return G
        out = np.zeros((nc + nu, nc + ny))
        for i in range(k):
            r1, c1 = slice(i * nc, (i + 1) * nc), slice(i * nc, (i + 1) * nc)
            r2 = slice(k * nc + i * nu, k * nc + (i + 1) * nu)
            c2 = slice(k * nc + i * ny, k * nc + (i + 1) * ny)
            out[:nc, :nc] += G[r1, c1]
            out[:nc, nc:] += G[r1, c2]
            out[nc:, :nc] += G[r2, c1]
            out[nc:, nc:] += G[r2, c2]
        return out

    def theta_basis(self) -> np.ndarray:
        """Basis ``T_b`` with ``Theta_a = sum_b theta_b T_b`` (row-major theta), shape (n_theta, r, c)."""
        r, c = self.nc + self.nu, self.nc + self.ny
        out = []
        for b in range(r * c):
            e = np.zeros(r * c)
            e[b] = 1.0
            out.append(self.theta_a(e.reshape(r, c)))
        return np.array(out)

    def to_statespace(self, theta: np.ndarray | None = None) -> control.StateSpace:
        """The closed loop for ``theta`` (w to z) or, without it, the open loop.

        The open loop maps ``[w; v]`` to ``[z; e]`` with the controller closing
        ``v = Theta_a e``: ``A0``, ``[B0w, B0]``, ``[C0z; C0]``, ``[[D11, E0], [D0w, 0]]``.

        Parameters
        ----------
        theta : ndarray, optional
            Controller ``[[Ac, Bc], [Cc, Dc]]``.

        Returns
        -------
        control.StateSpace
            The closed or open loop.
        """
        if theta is not None:
            return control.ss(*self.closed_loop(np.asarray(theta, dtype=float)))
        D = np.block([[self.D11, self.E0], [self.D0w, np.zeros((self.C0.shape[0], self.B0.shape[1]))]])
        return control.ss(self.A0, np.hstack([self.B0w, self.B0]), np.vstack([self.C0z, self.C0]), D)

    def closed_loop(self, theta: np.ndarray):
        """``(Acl, Bcl, Ccl, Dcl)`` for ``theta`` (LFT coordinates ``[x_aug; x_c copies]``).

        Parameters
        ----------
        theta : ndarray
            Controller ``[[Ac, Bc], [Cc, Dc]]``.

        Returns
        -------
        tuple of ndarray
            ``(Acl, Bcl, Ccl, Dcl)``.
        """
        Ta = self.theta_a(theta)
        BT = self.B0 @ Ta
        ET = self.E0 @ Ta
        return (self.A0 + BT @ self.C0, self.B0w + BT @ self.D0w,
                self.C0z + ET @ self.C0, self.D11 + ET @ self.D0w)
