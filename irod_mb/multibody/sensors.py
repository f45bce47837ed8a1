"""Sensors of a mechanism: joint, position, angle and distance outputs ``y(q)``.

A sensor's value is a joint coordinate, a world position component or
rotation angle of a frame, or the distance between two frames, times its
``sign``; sensors declared with ``subtract = "<w>"`` have ``-w`` added (the
``D`` block :attr:`sensor_w`).
"""

from __future__ import annotations

import math

import numpy as np

from irod_mb.multibody.spec import AXES

__all__ = ["SensorsMixin"]


class SensorsMixin:
    """Sensor outputs and their Jacobians of a :class:`~irod_mb.multibody.mechanism.Mechanism`."""

    def _init_sensors(self):
        spec = self.spec
        self.sensors = [s.name for s in spec.sensors]
        self._sensors = []
        for s in spec.sensors:
            if s.type == "joint":
                self._sensors.append(("joint",) + self._joint_lookup(s.joint, f"[[sensor]] '{s.name}'")[1:])
            elif s.type == "distance":
                self._sensors.append(("distance", self._frame(s.frame_a, f"[[sensor]] '{s.name}' frame_a"),
                                      self._frame(s.frame_b, f"[[sensor]] '{s.name}' frame_b")))
            else:
                self._sensors.append((s.type, self._frame(s.frame, f"[[sensor]] '{s.name}' frame"), AXES[s.axis]))
        self._sensor_sign = np.array([s.sign for s in spec.sensors])
        #: D matrix block of the sensors with respect to w (``subtract`` = -1).
        self.sensor_w = np.zeros((len(spec.sensors), len(self.exogenous)))
        for i, s in enumerate(spec.sensors):
            if s.subtract is not None:
                self.sensor_w[i, self.exogenous.index(s.subtract)] = -1.0

    def get_sensor_outputs(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Sensor values and their gradients at the current kinematics.

        Parameters
        ----------
        q : ndarray, shape (nq,)
            The configuration of the last :meth:`update_kinematics` call (joint
            sensors read it directly).

        Returns
        -------
        y : ndarray, shape (n_sensors,)
            Sensor values (m or rad) without the ``subtract`` terms (see :attr:`sensor_w`).
        G : ndarray, shape (n_sensors, nv)
            ``dy/dq``.
        """
        ys, G = [], []
        for s in self._sensors:
            kind = s[0]
            g = np.zeros(self.nv)
            if kind == "joint":
                ys.append(q[s[1]])
                g[s[2]] = 1.0
            elif kind == "position":
                ys.append(self._p(s[1])[s[2]])
                g = self._Jp(s[1])[s[2]]
            elif kind == "angle":
                R = self.data.oMf[s[1]].rotation
                ax = s[2]
                if ax == 1:
                    ys.append(math.atan2(R[0, 2], R[0, 0]))
                elif ax == 0:
                    ys.append(math.atan2(R[2, 1], R[1, 1]))
                else:
                    ys.append(math.atan2(R[1, 0], R[0, 0]))
                cols = self._support[s[1]]
                g[cols] = self._J6()[3 + ax, cols]
            else:
                L, gd, _ = self._distance(s[1], s[2], need_hess=False)
                ys.append(L)
                g = gd
            G.append(g)
        if not G:
            return np.zeros(0), np.zeros((0, self.nv))
        return np.array(ys) * self._sensor_sign, np.array(G) * self._sensor_sign[:, None]

    def sensor_values(self, q: np.ndarray, v: np.ndarray | None = None, w=None) -> dict[str, float]:
        """Sensor outputs ``name -> value`` (m or rad) at configuration ``q``.

        ``w`` (exogenous inputs) enters sensors declared with ``subtract``;
        ``v`` is accepted for a uniform signature (no sensor uses it yet).

        Parameters
        ----------
        q : ndarray, shape (nq,)
            Configuration (m, rad).
        v : ndarray, shape (nv,), optional
            Velocity; unused.
        w : dict or ndarray, optional
            Exogenous inputs (m, rad); default 0.
        """
        q = self._check_q(q)
        self.update_kinematics(q)
        y, _ = self.get_sensor_outputs(q)
        y = y + self.sensor_w @ self._as_vector(w, self.exogenous, "exogenous input w")
        return dict(zip(self.sensors, y.tolist()))

    def sensor_jacobian(self, q: np.ndarray) -> np.ndarray:
        """``dy/dq``, shape (n_sensors, nv).

        Parameters
        ----------
        q : ndarray, shape (nq,)
            Configuration (m, rad).
        """
        q = self._check_q(q)
        self.update_kinematics(q)
        return self.get_sensor_outputs(q)[1]

