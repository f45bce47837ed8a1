"""Force laws of a mechanism: actuators and spring-dampers.

An element has a length ``s(q, w)`` (a joint coordinate, a distance between two
points, or a separation along a world axis, minus its exogenous drive ``w``),
its gradient ``g = ds/dq`` and Hessian; the element force is
``f = preload - k (s - s_ref) - c sdot`` and its generalized force ``f g``.
Actuators are joint forces or torques, or point-to-point forces ``u g``.
Exogenous loads (``[[exogenous]] type = "force"`` or ``"torque"``) add ``w g``
with ``g`` from :mod:`irod_mb.multibody.loads`.
"""

from __future__ import annotations

import numpy as np

from irod_mb.errors import NumericalError
from irod_mb.multibody.errors import SpecError
from irod_mb.multibody.loads import load_direction, load_stiffness, load_vector

__all__ = ["ElementsMixin"]


class ElementsMixin:
    """Actuators and force elements of a :class:`~irod_mb.multibody.mechanism.Mechanism`."""

    def _init_actuators(self):
        spec, model = self.spec, self.model
        self.actuators = [a.name for a in spec.actuators]
        self._acts = []
        for a in spec.actuators:
            if a.type in ("prismatic_force", "joint_torque"):
                jid, iq, iv = self._joint_lookup(a.joint, f"[[actuator]] '{a.name}'")
                jt = model.joints[jid].shortname()
                want_prismatic = a.type == "prismatic_force"
                if want_prismatic != ("Prismatic" in jt or jt.startswith("JointModelP")):
                    raise SpecError(f"{spec.path}: [[actuator]] '{a.name}': type {a.type} needs a "
                                    f"{'prismatic' if want_prismatic else 'revolute'} joint, but '{a.joint}' is {jt}",
                                    path=spec.path, key=a.name)
                self._acts.append(("joint", iv))
            else:
                fa = self._frame(a.frame_a, f"[[actuator]] '{a.name}' frame_a")
                fb = self._frame(a.frame_b, f"[[actuator]] '{a.name}' frame_b")
                self._acts.append(("point", fa, fb))

    def _init_forces(self):
        spec = self.spec
        self.exogenous = list(spec.exogenous)
        # force elements
        self._forces = []
        for f in spec.forces:
            wi = self.exogenous.index(f.driven_by) if f.driven_by else None
            el = {"name": f.name, "k": f.stiffness, "c": f.damping, "rest": f.rest_length,
                  "preload": f.preload or 0.0, "w": wi}
            if f.type == "joint_spring_damper":
                jid, iq, iv = self._joint_lookup(f.joint, f"[[force]] '{f.name}'")
                el.update(kind="joint", iq=iq, iv=iv)
            elif f.frame is not None:
                el.update(kind="axis_ground", fa=self._frame(f.frame, f"[[force]] '{f.name}' frame"),
                          axis=np.array(f.axis))
            else:
                fa = self._frame(f.frame_a, f"[[force]] '{f.name}' frame_a")
                fb = self._frame(f.frame_b, f"[[force]] '{f.name}' frame_b")
                if f.axis is not None:
                    el.update(kind="axis_pair", fa=fa, fb=fb, axis=np.array(f.axis))
                else:
                    el.update(kind="dist", fa=fa, fb=fb)
            self._forces.append(el)
        self.rate_inputs = sorted({el["w"] for el in self._forces if el["w"] is not None and el["c"] != 0.0})
        self._init_loads()

    def _init_loads(self):
        """Exogenous force and torque inputs: ``(w index, kind, frame id, axis, turns with the frame)``."""
        self._loads = []
        for i, e in enumerate(self.spec.exogenous_inputs):
            if e.type == "displacement":
                continue
            where = f"[[exogenous]] '{e.name}'"
            fid = self._frame(e.frame, f"{where} frame")
            if self.model.frames[fid].parentJoint == 0:
                raise SpecError(f"{self.spec.path}: {where}: frame '{e.frame}' does not move (it is on the "
                                f"ground), so a {e.type} there does nothing; name a frame of a moving link",
                                path=self.spec.path, key=e.name)
            self._loads.append((i, e.type, fid, np.array(e.axis, dtype=float), e.coordinates == "frame"))

    def _load_terms(self, need_stiffness=True):
        """``(w index, g, dg/dq)`` of every exogenous load at the current kinematics (``dg/dq`` optional)."""
        if not self._loads:
            return []
        out = []
        J6 = self._J6()
        for i, kind, fid, axis, local in self._loads:
            M = self.data.oMf[fid]
            e = load_direction(axis, M.rotation, local)
            cols = self._support[fid]
            g = load_vector(J6, M.translation, cols, self.nv, e, kind)
            K = load_stiffness(J6, M.translation, cols, self.nv, e, kind, local) if need_stiffness else None
            out.append((i, g, K))
        return out

    def _element_length(self, el, q, w, need_hess=True, v=None):
        """Length ``s``, gradient ``g = ds/dq`` and Hessian of a force element."""
        kind = el["kind"]
        shift = w[el["w"]] if el["w"] is not None else 0.0
        H = None
        if kind == "joint":
            g = np.zeros(self.nv)
            g[el["iv"]] = 1.0
            s = q[el["iq"]] - shift
            if need_hess:
                H = np.zeros((self.nv, self.nv))
        elif kind == "axis_ground":
            a = el["axis"]
            s = a @ self._p(el["fa"]) - shift
            g = a @ self._Jp(el["fa"])
            if need_hess:
                H = self._Hf(el["fa"], a)
        elif kind == "axis_pair":
            a = el["axis"]
            s = a @ (self._p(el["fb"]) - self._p(el["fa"])) - shift
            g = a @ (self._Jp(el["fb"]) - self._Jp(el["fa"]))
            if need_hess:
                H = self._Hf(el["fb"], a) - self._Hf(el["fa"], a)
        else:
            s, g, H = self._distance(el["fa"], el["fb"], need_hess)
            s = s - shift
        return s, g, H

    def _distance(self, fa, fb, need_hess=True):
        d = self._p(fb) - self._p(fa)
        L = float(np.linalg.norm(d))
        if L < 1e-12:
            raise NumericalError(f"{self.name}: the two points of a distance element coincide (length 0)")
        e = d / L
        Jd = self._Jp(fb) - self._Jp(fa)
        g = e @ Jd
        H = None
        if need_hess:
            P = np.eye(3) - np.outer(e, e)
            H = Jd.T @ P @ Jd / L + self._Hf(fb, e) - self._Hf(fa, e)
        return L, g, H

    def _element_force(self, i, s, sdot):
        el = self._forces[i]
        return el["preload"] - el["k"] * (s - self._sref[i]) - el["c"] * sdot

    def _applied(self, q, v, u, w, wdot):
        """Applied generalized force (actuators + elements), current kinematics."""
        tau = np.zeros(self.nv)
        for a, ua in zip(self._acts, u):
            if a[0] == "joint":
                tau[a[1]] += ua
            else:
                _, g, _ = self._distance(a[1], a[2], need_hess=False)
                tau += ua * g
        for i, el in enumerate(self._forces):
            s, g, _ = self._element_length(el, q, w, need_hess=False)
            sdot = g @ v - (wdot[el["w"]] if el["w"] is not None else 0.0)
            tau += self._element_force(i, s, sdot) * g
        for i, g, _ in self._load_terms(need_stiffness=False):
            tau += w[i] * g
        return tau


    def actuator_velocities(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Rate of each actuator's coordinate (joint rate or point separation rate), shape (n_u,).

        Power delivered by actuator ``j`` is ``u[j] * actuator_velocities(q, v)[j]`` (W).

        Parameters
        ----------
        q, v : ndarray, shape (nv,)
            Configuration (m, rad) and velocity (m/s, rad/s).
        """
        q = self._check_q(q)
        v = np.asarray(v, dtype=float).reshape(-1)
        self.update_kinematics(q)
        out = np.zeros(len(self._acts))
        for j, a in enumerate(self._acts):
            if a[0] == "joint":
                out[j] = v[a[1]]
            else:
                out[j] = self._distance(a[1], a[2], need_hess=False)[1] @ v
        return out

    def actuator_power(self, q: np.ndarray, v: np.ndarray, u) -> dict[str, float]:
        """Mechanical power ``force x velocity`` of each actuator (W), ``name -> value``.

        Parameters
        ----------
        q, v : ndarray, shape (nv,)
            Configuration (m, rad) and velocity (m/s, rad/s).
        u : dict or ndarray
            Actuator inputs (N, N m).
        """
        u = self._as_vector(u, self.actuators, "actuator input u")
        return dict(zip(self.actuators, (u * self.actuator_velocities(q, v)).tolist()))
