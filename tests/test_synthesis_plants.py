"""Small plants with one uncertain parameter b, for the synthesis tests and bench (no tests here).

Each function returns ``(plant, dplant)`` at the nominal b, with ``dplant``
the analytic derivative dG/db; :func:`plant_at` rebuilds the plant at any b
so tests can check the derivative by finite differences.
"""

from __future__ import annotations

import json
import pathlib

import numpy as np

from irod_mb.control.plant import GeneralizedPlant

DATA = pathlib.Path(__file__).resolve().parents[1] / "irod_mb" / "data" / "compleib"


def two_mass(k: float = 1.0, m1: float = 1.0, m2: float = 1.0, rho: float = 0.1, noise: float = 0.01):
    """Two-mass-spring (Wie and Bernstein 1992 benchmark), uncertain stiffness k.

    States (x1, x2, v1, v2); force u on mass 1, disturbance force w0 on mass 2,
    sensor noise w1 on y = x2; z = (x2, rho u).
    """
    def mats(k):
        A = np.array([[0, 0, 1, 0], [0, 0, 0, 1], [-k / m1, k / m1, 0, 0], [k / m2, -k / m2, 0, 0]], float)
        return A
    A = mats(k)
    dA = np.array([[0, 0, 0, 0], [0, 0, 0, 0], [-1 / m1, 1 / m1, 0, 0], [1 / m2, -1 / m2, 0, 0]], float)
    B1 = np.array([[0, 0], [0, 0], [0, 0], [1 / m2, 0]])
    B2 = np.array([[0], [0], [1 / m1], [0]])
    C1 = np.array([[0, 1, 0, 0], [0, 0, 0, 0]], float)
    D12 = np.array([[0], [rho]])
    C2 = np.array([[0, 1, 0, 0]], float)
    D21 = np.array([[0, noise]])
    pl = GeneralizedPlant(A, B1, B2, C1, C2, None, D12, D21, name=f"two-mass k={k:g}",
                          w_names=["d", "n"], u_names=["F"], z_names=["x2", "F_w"], y_names=["x2m"])
    z = np.zeros
    d = GeneralizedPlant(dA, z((4, 2)), z((4, 1)), z((2, 4)), z((1, 4)), name="d two-mass / dk")
    return pl, d


def dc_motor(J: float = 0.01, b: float = 0.1, rho: float = 0.1, noise: float = 0.01):
    """DC motor position loop with torque input, uncertain inertia J (kg m^2).

    States (theta, omega); J omega' = -b omega + u + w0; y = theta + noise w1;
    z = (theta, rho u). The derivative returned is ``J dG/dJ``: the
    sensitivity to a relative change of J (b = J/J0 - 1), which keeps the
    numbers of the sensitivity block at the plant's scale.
    """
    A = np.array([[0, 1], [0, -b / J]])
    B1 = np.array([[0, 0], [1 / J, 0]])
    B2 = np.array([[0], [1 / J]])
    C1 = np.array([[1.0, 0], [0, 0]])
    D12 = np.array([[0], [rho]])
    C2 = np.array([[1.0, 0]])
    D21 = np.array([[0, noise]])
    pl = GeneralizedPlant(A, B1, B2, C1, C2, None, D12, D21, name=f"dc-motor J={J:g}")
    dA = J * np.array([[0, 0], [0, b / J ** 2]])
    dB1 = J * np.array([[0, 0], [-1 / J ** 2, 0]])
    dB2 = J * np.array([[0], [-1 / J ** 2]])
    d = GeneralizedPlant(dA, dB1, dB2, np.zeros((2, 2)), np.zeros((1, 2)), name="J d motor / dJ")
    return pl, d


def compleib_entry(name: str = "AC4", entry=(0, 0), delta: float = 0.0):
    """A COMPleib plant with A[entry] as the parameter b (A[entry] += delta)."""
    data = json.loads((DATA / f"{name}.json").read_text())
    pl = GeneralizedPlant.from_dict(data, name=name)
    A = np.array(pl.A)
    A[entry] += delta
    pl = pl.replace(A=A)
    dA = np.zeros_like(A)
    dA[entry] = 1.0
    z = np.zeros
    d = GeneralizedPlant(dA, z(pl.B1.shape), z(pl.B2.shape), z(pl.C1.shape), z(pl.C2.shape),
                         name=f"d {name} / dA{entry}")
    return pl, d
