"""A closed-chain mechanism: a Pinocchio tree plus loop closures and elements.

:func:`load_mechanism` reads ``urdf/<name>.toml`` (format: README section
"Mechanism spec format") and the URDF it names, and returns a
:class:`Mechanism`:

* tree coordinates ``q`` (``nq == nv``; revolute and prismatic joints only),
* loop closures ``Phi(q) = p_a(q) - p_b(q) = 0`` (2 in-plane rows per pin for a
  planar spec, 3 otherwise),
* actuators (inputs ``u``), force elements (springs and dampers, optionally
  driven by exogenous displacements ``w`` and their rates ``wdot``),
* sensors ``y(q)``, and named parameters edited in place (no re-parse).

The equations of motion are

    M(q) qdd + h(q, v) = tau(q, v, u, w, wdot) + Phi_q(q)^T lambda,
    Phi_q qdd = -(dPhi_q/dt) v,

with ``h`` Coriolis, centrifugal and gravity terms. :meth:`Mechanism.forward_dynamics`
solves them as a KKT system (with optional Baumgarte stabilization).

Units: SI throughout (m, rad, kg, N, N m, s).
"""

from __future__ import annotations

import math
import pathlib
import warnings
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np
import pinocchio as pin
import scipy.linalg

from irod_mb.errors import DimensionError, NumericalError
from irod_mb.multibody.kinematics import force_hessian, symmetrize_upper
from irod_mb.multibody.errors import (
    AssemblyError,
    EquilibriumError,
    InconsistentConstraintError,
    NotEquilibriumError,
    ParameterError,
    RedundantConstraintError,
    SingularMassError,
    SpecError,
    UnknownFrameError,
    URDFError,
)
from irod_mb.multibody.spec import AXES, MechanismSpec, ParameterSpec, read_spec

__all__ = [
    "Mechanism",
    "load_mechanism",
    "StaticTerms",
    # re-exported exceptions
    "AssemblyError",
    "EquilibriumError",
    "InconsistentConstraintError",
    "NotEquilibriumError",
    "ParameterError",
    "RedundantConstraintError",
    "SingularMassError",
    "SpecError",
    "UnknownFrameError",
    "URDFError",
]

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
_GROUND_NAMES = ("world", "universe", "ground")


@dataclass(frozen=True)
class StaticTerms:
    """Everything the linearizer needs at a static point (``v = 0``).

    Attributes
    ----------
    q : ndarray, shape (nv,)
    M : ndarray, shape (nv, nv)
        Joint-space mass matrix (kg, kg m, kg m^2).
    J : ndarray, shape (m, nv)
        Loop-closure Jacobian ``Phi_q``.
    F : ndarray, shape (nv,)
        Applied generalized force ``tau - g`` at ``v = 0`` (N or N m).
    K : ndarray, shape (nv, nv)
        ``dF/dq`` (applied forces and gravity only, no constraint forces).
    Dv : ndarray, shape (nv, nv)
        ``dF/dv`` at ``v = 0`` (dampers).
    Bu, Bw, Bwd : ndarray, shape (nv, n_u), (nv, n_w), (nv, n_w)
        ``dF/du``, ``dF/dw``, ``dF/dwdot``.
    g : ndarray, shape (nv,)
        Generalized gravity ``g(q)`` (a force scale for tolerances).
    constraint_stiffness : callable
        ``lambda_ -> d(Phi_q^T lambda_)/dq`` with ``lambda_`` held fixed, (nv, nv).
    """

    q: np.ndarray
    M: np.ndarray
    J: np.ndarray
    F: np.ndarray
    K: np.ndarray
    Dv: np.ndarray
    Bu: np.ndarray
    Bw: np.ndarray
    Bwd: np.ndarray
    constraint_stiffness: object
    g: np.ndarray = None


class Mechanism:
    """A mechanism built from a spec; see the module docstring.

    Do not construct directly: use :func:`load_mechanism`.

    Attributes
    ----------
    name : str
    spec : irod_mb.multibody.spec.MechanismSpec
    model : pinocchio.Model
        The tree (edited in place by :meth:`set_parameter`).
    visual_model : pinocchio.GeometryModel
        Visual geometry (for meshcat).
    joint_names : list of str
        Names of the tree coordinates, in velocity-index order.
    actuators, exogenous, sensors : list of str
        Input and output names, in spec order.
    nq, nv, n_constraints : int
    """

    # ------------------------------------------------------------------ build
    def __init__(self, spec: MechanismSpec, model: pin.Model, visual_model: pin.GeometryModel):
        self.spec = spec
        self.name = spec.name
        self.model = model
        self.visual_model = visual_model
        self.model.gravity = pin.Motion(np.array(spec.gravity), np.zeros(3))
        where = str(spec.urdf)
        # joints
        self._joint = {}
        for jid in range(1, model.njoints):
            j = model.joints[jid]
            if j.nq != 1 or j.nv != 1:
                raise URDFError(
                    f"{where}: joint '{model.names[jid]}' is {j.shortname()} with nq={j.nq}, nv={j.nv}; only "
                    "revolute and prismatic joints (with limits) are supported: use type=\"revolute\" "
                    "instead of \"continuous\" and model free bodies with prismatic + revolute chains")
            self._joint[model.names[jid]] = (jid, model.idx_qs[jid], model.idx_vs[jid])
        order = sorted(self._joint, key=lambda n: self._joint[n][2])
        self.joint_names = order
        self.nq, self.nv = model.nq, model.nv
        self._rows = spec.plane_rows if spec.plane_rows is not None else (0, 1, 2)
        self._plane_axis = ({0, 1, 2} - set(spec.plane_rows)).pop() if spec.plane_rows else None
        # links and their inertias
        self._init_links()
        # frame bookkeeping for in-place parameter edits
        self._rel = {}
        for fid in range(model.nframes):
            fr = model.frames[fid]
            if fid and fr.parentFrame != fid and model.frames[fr.parentFrame].parentJoint == fr.parentJoint:
                self._rel[fid] = model.frames[fr.parentFrame].placement.inverse() * fr.placement
        # loops
        self._loops = []
        for lp in spec.loops:
            fa = self._frame(lp.frame_a, f"[[loop]] '{lp.name}' frame_a")
            fb = self._frame(lp.frame_b, f"[[loop]] '{lp.name}' frame_b")
            ia = self._add_anchor(f"{lp.name}__a", fa, lp.anchor_a)
            ib = self._add_anchor(f"{lp.name}__b", fb, lp.anchor_b)
            self._loops.append((lp.name, ia, ib))
        self.n_constraints = len(self._rows) * len(self._loops)
        # actuators
        self.actuators = [a.name for a in spec.actuators]
        self._acts = []
        for a in spec.actuators:
            if a.type in ("prismatic_force", "joint_torque"):
                jid, iq, iv = self._joint_lookup(a.joint, f"[[actuator]] '{a.name}'")
                jt = model.joints[jid].shortname()
                want_prismatic = a.type == "prismatic_force"
                if want_prismatic != ("Prismatic" in jt or jt.startswith("JointModelP")):
                    raise SpecError(f"{spec.path}: [[actuator]] '{a.name}': type {a.type} needs a "
                                    f"{'prismatic' if want_prismatic else 'revolute'} joint, but '{a.joint}' is {jt}")
                self._acts.append(("joint", iv))
            else:
                fa = self._frame(a.frame_a, f"[[actuator]] '{a.name}' frame_a")
                fb = self._frame(a.frame_b, f"[[actuator]] '{a.name}' frame_b")
                self._acts.append(("point", fa, fb))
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
        # sensors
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
        # data (separate Data for derivative calls, see DESIGN.md)
        self._new_data()
        # parameters
        self._pspec = {p.name: p for p in spec.parameters}
        self._pvalue = {}
        for p in spec.parameters:
            self._check_effects(p)
        for p in spec.parameters:
            self.set_parameter(p.name, p.nominal)
        self._update_references()
        self._check_loops()

    def _new_data(self):
        self.data = self.model.createData()
        self._dd = self.model.createData()
        if getattr(self, "_support", None) is None or len(self._support) != self.model.nframes:
            self._support = []
            for fid in range(self.model.nframes):
                jid = self.model.frames[fid].parentJoint
                cols = sorted(self.model.idx_vs[j] for j in self.model.supports[jid] if j > 0)
                self._support.append(np.array(cols, dtype=int))

    def _frame(self, name: str, where: str) -> int:
        for ftype in (pin.FrameType.BODY, pin.FrameType.OP_FRAME, pin.FrameType.FIXED_JOINT, pin.FrameType.JOINT):
            if self.model.existFrame(name, ftype):
                return self.model.getFrameId(name, ftype)
        if name in _GROUND_NAMES:
            return 0
        known = sorted({f.name for f in self.model.frames if f.type in (pin.FrameType.BODY, pin.FrameType.OP_FRAME)})
        raise UnknownFrameError(f"{self.spec.path}: {where}: frame '{name}' is not in {self.spec.urdf.name} "
                                f"(known links/frames: {', '.join(known)}; use 'world' for ground)")

    def _joint_lookup(self, name: str, where: str):
        if name not in self._joint:
            raise UnknownFrameError(f"{self.spec.path}: {where}: joint '{name}' is not a moving joint of "
                                    f"{self.spec.urdf.name} (moving joints: {', '.join(self.joint_names)})")
        return self._joint[name]

    def _add_anchor(self, name: str, base: int, anchor) -> int:
        fr = self.model.frames[base]
        placement = fr.placement.copy() * pin.SE3(np.eye(3), np.array(anchor, dtype=float))
        parent_joint = int(fr.parentJoint)
        # addFrame may reallocate model.frames: never keep references into it
        fid = self.model.addFrame(pin.Frame(name, parent_joint, base, placement, pin.FrameType.OP_FRAME), False)
        self._rel[fid] = pin.SE3(np.eye(3), np.array(anchor, dtype=float))
        return fid

    def _init_links(self):
        m = self.model
        self._links = {}
        fixed_sum = {j: np.zeros(10) for j in range(m.njoints)}
        for fid in range(m.nframes):
            fr = m.frames[fid]
            if fr.type == pin.FrameType.FIXED_JOINT:
                fixed_sum[fr.parentJoint] += fr.placement.act(fr.inertia).toDynamicParameters()
        for fid in range(m.nframes):
            fr = m.frames[fid]
            if fr.type != pin.FrameType.BODY or fr.parentJoint == 0:
                continue
            parent = m.frames[fr.parentFrame]
            if parent.type == pin.FrameType.FIXED_JOINT:
                self._links[fr.name] = {"jid": fr.parentJoint, "fixed": fr.parentFrame, "frame": fid,
                                        "placement": parent.placement.copy(), "inertia": parent.inertia.copy()}
        for fid in range(m.nframes):
            fr = m.frames[fid]
            if fr.type != pin.FrameType.BODY or fr.parentJoint == 0 or fr.name in self._links:
                continue
            own = m.inertias[fr.parentJoint].toDynamicParameters() - fixed_sum[fr.parentJoint]
            own_in = _inertia_from_parameters(own)
            self._links[fr.name] = {"jid": fr.parentJoint, "fixed": None, "frame": fid,
                                    "placement": fr.placement.copy(), "inertia": fr.placement.actInv(own_in)}

    def _rebuild_joint_inertia(self, jid: int):
        total = np.zeros(10)
        for link in self._links.values():
            if link["jid"] == jid:
                total += link["placement"].act(link["inertia"]).toDynamicParameters()
        self.model.inertias[jid] = _inertia_from_parameters(total)

    def _check_loops(self):
        """Loops between frames on one rigid body are refused (constant rows)."""
        for name, ia, ib in self._loops:
            ja, jb = self.model.frames[ia].parentJoint, self.model.frames[ib].parentJoint
            if ja == jb:
                d = self.model.frames[ia].placement.translation - self.model.frames[ib].placement.translation
                if np.linalg.norm(d[list(self._rows)]) > 1e-12:
                    raise InconsistentConstraintError(
                        f"{self.spec.path}: [[loop]] '{name}': both frames are on the same rigid body "
                        f"'{self.model.names[ja]}' and {np.linalg.norm(d):.4g} m apart, so the loop can never close")
                raise RedundantConstraintError(
                    f"{self.spec.path}: [[loop]] '{name}': both frames are on the same rigid body "
                    f"'{self.model.names[ja]}'; the loop adds no constraint: remove it")

    # ------------------------------------------------------------- parameters
    @property
    def parameters(self) -> dict[str, float]:
        """Current parameter values, ``name -> value`` (a copy)."""
        return dict(self._pvalue)

    def parameter_spec(self, name: str) -> ParameterSpec:
        """The spec record (nominal, bounds, unit, effects) of a parameter."""
        if name not in self._pspec:
            raise ParameterError(f"{self.spec.path}: unknown parameter '{name}' (known: {sorted(self._pspec)})")
        return self._pspec[name]

    def _check_effects(self, p: ParameterSpec):
        where = f"{self.spec.path}: [[parameter]] '{p.name}'"
        loops = {lp.name for lp in self.spec.loops}
        forces = {f.name for f in self.spec.forces}
        for e in p.effects:
            if e.kind == "loop_anchor" and e.loop not in loops:
                raise UnknownFrameError(f"{where}: effect names loop '{e.loop}', not in the spec ({sorted(loops)})")
            if e.kind == "joint_origin":
                self._joint_lookup(e.joint, f"[[parameter]] '{p.name}' effect")
            if e.kind == "frame_origin":
                self._frame(e.frame, f"[[parameter]] '{p.name}' effect")
            if e.kind in ("mass", "com", "inertia") and e.link not in self._links:
                raise UnknownFrameError(f"{where}: effect names link '{e.link}', not a moving link with "
                                        f"inertia (known: {sorted(self._links)})")
            if e.kind == "force" and e.force not in forces:
                raise UnknownFrameError(f"{where}: effect names force element '{e.force}', not in the spec "
                                        f"({sorted(forces)})")

    def set_parameter(self, name: str, value: float) -> None:
        """Set a named parameter in place (no URDF re-parse).

        Parameters
        ----------
        name : str
            A ``[[parameter]]`` name.
        value : float
            New value, within the parameter's ``bounds`` (its unit).

        Raises
        ------
        ParameterError
            Unknown name, NaN/infinite value, or value outside ``bounds``.
        """
        p = self.parameter_spec(name)
        try:
            value = float(value)
        except (TypeError, ValueError):
            raise ParameterError(f"parameter '{name}': value {value!r} is not a number") from None
        if not math.isfinite(value):
            raise ParameterError(f"parameter '{name}': value {value} is not finite")
        lo, hi = p.bounds
        if not lo <= value <= hi:
            raise ParameterError(f"parameter '{name}' = {value:.6g} {p.unit} is outside its bounds "
                                 f"[{lo:.6g}, {hi:.6g}] (see {self.spec.path})")
        m = self.model
        touched_frames, touched_joints = False, set()
        for e in p.effects:
            t = e.scale * value + e.offset
            if e.kind == "joint_origin":
                jid = self._joint[e.joint][0]
                M = m.jointPlacements[jid]
                tr = M.translation.copy()
                tr[AXES[e.axis]] = t
                M.translation = tr
                m.jointPlacements[jid] = M
            elif e.kind == "frame_origin":
                fid = self._frame(e.frame, "")
                fr = m.frames[fid]
                tr = fr.placement.translation.copy()
                tr[AXES[e.axis]] = t
                self._set_frame_translation(fid, tr)
                touched_frames = True
            elif e.kind == "loop_anchor":
                k = [lp.name for lp in self.spec.loops].index(e.loop)
                fid = self._loops[k][1 if e.side == "a" else 2]
                rel = self._rel[fid]
                tr = rel.translation.copy()
                tr[AXES[e.axis]] = t
                self._rel[fid] = pin.SE3(rel.rotation, tr)
                touched_frames = True
            elif e.kind in ("mass", "com", "inertia"):
                link = self._links[e.link]
                I = link["inertia"]
                mass, lever, Ic = I.mass, I.lever.copy(), I.inertia.copy()
                if e.kind == "mass":
                    if t <= 0.0:
                        raise ParameterError(f"parameter '{name}' = {value:.6g} gives link '{e.link}' mass {t:.6g} kg <= 0")
                    mass = t
                elif e.kind == "com":
                    lever[AXES[e.axis]] = t
                else:
                    a, b = AXES[e.component[1]], AXES[e.component[2]]
                    Ic[a, b] = Ic[b, a] = t
                link["inertia"] = pin.Inertia(mass, lever, Ic)
                touched_joints.add(link["jid"])
            elif e.kind == "force":
                el = next(f for f in self._forces if f["name"] == e.force)
                key = {"stiffness": "k", "damping": "c", "preload": "preload", "rest_length": "rest"}[e.field]
                el[key] = t
        if touched_frames:
            self._propagate_frames()
        for jid in touched_joints:
            self._rebuild_joint_inertia(jid)
        self._pvalue[name] = value
        if hasattr(self, "_sref"):
            self._update_references()

    def _set_frame_translation(self, fid: int, tr):
        fr = self.model.frames[fid]
        old = fr.placement.copy()
        new = pin.SE3(old.rotation.copy(), np.array(tr))
        if fid in self._rel:
            parent = self.model.frames[fr.parentFrame].placement
            self._rel[fid] = parent.inverse() * new
        else:
            fr.placement = new
            self.model.frames[fid] = fr
        for g in self.visual_model.geometryObjects:
            if g.parentFrame == fid:
                g.placement = new * old.inverse() * g.placement

    def _propagate_frames(self):
        m = self.model
        for fid in sorted(self._rel):
            fr = m.frames[fid]
            fr.placement = m.frames[fr.parentFrame].placement * self._rel[fid]
            m.frames[fid] = fr
        for name, link in self._links.items():
            src = link["fixed"] if link["fixed"] is not None else link["frame"]
            link["placement"] = m.frames[src].placement.copy()
        for jid in {l["jid"] for l in self._links.values()}:
            self._rebuild_joint_inertia(jid)

    def _update_references(self):
        """Spring reference lengths: ``rest_length``, else the length at q = neutral."""
        q0 = pin.neutral(self.model)
        self._kinematics(q0)
        self._sref = []
        for el in self._forces:
            if el["rest"] is not None:
                self._sref.append(el["rest"])
            else:
                self._sref.append(self._element_length(el, q0, np.zeros(len(self.exogenous)), need_hess=False)[0])

    def copy(self) -> "Mechanism":
        """An independent deep copy (own model, data and parameters)."""
        new = object.__new__(Mechanism)
        new.__dict__.update(self.__dict__)
        new.model = self.model.copy()
        new.visual_model = self.visual_model.copy()
        new._links = {k: {**v, "inertia": v["inertia"].copy()} for k, v in self._links.items()}
        new._rel = dict(self._rel)
        new._forces = [dict(f) for f in self._forces]
        new._pvalue = dict(self._pvalue)
        new._sref = list(self._sref)
        new._new_data()
        return new

    def __getstate__(self):
        st = self.__dict__.copy()
        for k in ("data", "_dd"):
            st.pop(k, None)
        return st

    def __setstate__(self, st):
        self.__dict__.update(st)
        self._new_data()

    # -------------------------------------------------------------- kinematics
    def joint_index(self, name: str) -> int:
        """Velocity (= configuration) index of the named joint."""
        return self._joint_lookup(name, "joint_index")[2]

    def q_from_dict(self, values: Mapping[str, float], base: np.ndarray | None = None) -> np.ndarray:
        """A configuration vector from ``joint name -> value`` (others from ``base`` or 0)."""
        q = np.zeros(self.nq) if base is None else np.array(base, dtype=float)
        for k, v in values.items():
            q[self._joint_lookup(k, "configuration")[1]] = v
        return q

    def _kinematics(self, q, v=None):
        m, d = self.model, self.data
        if v is None:
            pin.computeJointJacobians(m, d, q)
        else:
            pin.forwardKinematics(m, d, q, v, np.zeros(self.nv))
            pin.computeJointJacobians(m, d)
        pin.updateFramePlacements(m, d)

    def _p(self, fid):
        return self.data.oMf[fid].translation

    def _J6(self):
        # Pinocchio returns data.J as a 6-vector when nv == 1
        return np.asarray(self.data.J).reshape(6, self.nv)

    def _Jp(self, fid):
        # same as point_jacobian(self._J6(), p, support, nv); Pinocchio's C++ is faster
        return pin.getFrameJacobian(self.model, self.data, fid, _LWA)[:3].reshape(3, self.nv)

    def _Hf(self, fid, f):
        cols = self._support[fid]
        return force_hessian(self._J6(), self.data.oMf[fid].translation, cols, self.nv, f,
                             full=cols.size == self.nv)

    def _as_vector(self, x, names, what):
        n = len(names)
        if x is None:
            return np.zeros(n)
        if isinstance(x, Mapping):
            out = np.zeros(n)
            for k, val in x.items():
                if k not in names:
                    raise SpecError(f"{self.name}: unknown {what} '{k}' (known: {names})")
                out[names.index(k)] = val
            return out
        arr = np.asarray(x, dtype=float).reshape(-1)
        if arr.size != n:
            raise DimensionError(what, (n,), arr.shape, hint=f"order: {names}")
        return arr

    def _check_q(self, q):
        q = np.asarray(q, dtype=float).reshape(-1)
        if q.size != self.nq:
            raise DimensionError("q", (self.nq,), q.shape, hint=f"order: {self.joint_names}")
        return q

    def constraint_residual(self, q: np.ndarray) -> np.ndarray:
        """Loop-closure residual ``Phi(q) = p_a - p_b`` (m), shape (n_constraints,)."""
        q = self._check_q(q)
        pin.framesForwardKinematics(self.model, self.data, q)
        rows = list(self._rows)
        return np.concatenate([(self._p(ia) - self._p(ib))[rows] for _, ia, ib in self._loops]) \
            if self._loops else np.zeros(0)

    def constraint_jacobian(self, q: np.ndarray) -> np.ndarray:
        """``Phi_q(q)``, shape (n_constraints, nv)."""
        q = self._check_q(q)
        self._kinematics(q)
        return self._J_current()

    def _J_current(self):
        rows = list(self._rows)
        if not self._loops:
            return np.zeros((0, self.nv))
        return np.vstack([(self._Jp(ia) - self._Jp(ib))[rows] for _, ia, ib in self._loops])

    def _Phi_current(self):
        rows = list(self._rows)
        if not self._loops:
            return np.zeros(0)
        return np.concatenate([(self._p(ia) - self._p(ib))[rows] for _, ia, ib in self._loops])

    def _constraint_stiffness(self, lam):
        """``d(Phi_q^T lam)/dq`` with lam fixed, at the current kinematics."""
        H = np.zeros((self.nv, self.nv))
        r = len(self._rows)
        for k, (_, ia, ib) in enumerate(self._loops):
            f = np.zeros(3)
            f[list(self._rows)] = lam[r * k:r * (k + 1)]
            H += self._Hf(ia, f) - self._Hf(ib, f)
        return H

    # ------------------------------------------------------ elements and forces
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
        return tau

    def static_terms(self, q: np.ndarray, u=None, w=None) -> StaticTerms:
        """Mass matrix, constraint Jacobian, applied forces and their
        derivatives at a static configuration (``v = 0``, ``wdot = 0``).

        Parameters
        ----------
        q : ndarray, shape (nv,)
        u : dict or ndarray, optional
            Actuator values (N, N m); default 0.
        w : dict or ndarray, optional
            Exogenous displacements (m, rad); default 0.

        Returns
        -------
        StaticTerms
        """
        q = self._check_q(q)
        u = self._as_vector(u, self.actuators, "actuator input u")
        w = self._as_vector(w, self.exogenous, "exogenous input w")
        m = self.model
        self._kinematics(q)
        nv = self.nv
        M = symmetrize_upper(np.asarray(pin.crba(m, self._dd, q)))
        g_dd = self._dd
        gq = pin.computeGeneralizedGravity(m, g_dd, q).copy()
        dg = pin.computeGeneralizedGravityDerivatives(m, g_dd, q).copy()
        F = -gq
        K = -dg
        Dv = np.zeros((nv, nv))
        Bu = np.zeros((nv, len(self.actuators)))
        Bw = np.zeros((nv, len(self.exogenous)))
        Bwd = np.zeros((nv, len(self.exogenous)))
        for j, (a, ua) in enumerate(zip(self._acts, u)):
            if a[0] == "joint":
                F[a[1]] += ua
                Bu[a[1], j] = 1.0
            else:
                _, g, H = self._distance(a[1], a[2])
                F += ua * g
                K += ua * H
                Bu[:, j] = g
        for i, el in enumerate(self._forces):
            s, g, H = self._element_length(el, q, w)
            f = self._element_force(i, s, 0.0)
            F += f * g
            K += f * H - el["k"] * np.outer(g, g)
            Dv -= el["c"] * np.outer(g, g)
            if el["w"] is not None:
                Bw[:, el["w"]] += el["k"] * g
                Bwd[:, el["w"]] += el["c"] * g
        J = self._J_current()
        return StaticTerms(q, M, J, F, K, Dv, Bu, Bw, Bwd, self._constraint_stiffness, gq)

    # ----------------------------------------------------------------- dynamics
    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """Joint-space mass matrix ``M(q)``, shape (nv, nv), symmetric."""
        q = self._check_q(q)
        return symmetrize_upper(np.asarray(pin.crba(self.model, self._dd, q)))

    def generalized_forces(self, q, v, u=None, w=None, wdot=None) -> np.ndarray:
        """Applied minus bias forces ``tau(q, v, u, w, wdot) - h(q, v)``, shape (nv,)."""
        q = self._check_q(q)
        v = np.asarray(v, dtype=float).reshape(-1)
        u = self._as_vector(u, self.actuators, "actuator input u")
        w = self._as_vector(w, self.exogenous, "exogenous input w")
        wdot = self._as_vector(wdot, self.exogenous, "exogenous rate wdot")
        self._kinematics(q)
        h = pin.nonLinearEffects(self.model, self._dd, q, v)
        return self._applied(q, v, u, w, wdot) - h

    def forward_dynamics(self, q: np.ndarray, v: np.ndarray, u=None, w=None, wdot=None,
                         baumgarte: tuple[float, float] | None = None, return_multipliers: bool = False,
                         lock: Sequence[str] = ()):
        """Constrained forward dynamics by the KKT system.

        Solves ``[[M, Phi_q^T], [Phi_q, 0]] [qdd; -lambda] = [tau - h; -Jdot v - 2 alpha Jv - beta^2 Phi]``.

        Parameters
        ----------
        q, v : ndarray, shape (nv,)
            Configuration (m, rad) and velocity (m/s, rad/s).
        u : dict or ndarray, optional
            Actuator inputs in :attr:`actuators` order (N, N m); default 0.
        w, wdot : dict or ndarray, optional
            Exogenous displacements (m) and rates (m/s); default 0.
        baumgarte : (alpha, beta), optional
            Constraint stabilization rates (1/s); ``None`` = none (exact
            acceleration-level constraint).
        return_multipliers : bool
            Also return ``lambda`` (N), shape (n_constraints + len(lock),).
        lock : sequence of str
            Joints held fixed (extra rows ``qdd_j = 0``; their velocity should be 0).

        Returns
        -------
        qdd : ndarray, shape (nv,)
            Accelerations (m/s^2, rad/s^2); with ``return_multipliers`` a tuple.

        Raises
        ------
        SingularMassError
            The KKT matrix is singular (massless chain, or dependent loops).
        """
        q = self._check_q(q)
        v = np.asarray(v, dtype=float).reshape(-1)
        u = self._as_vector(u, self.actuators, "actuator input u")
        w = self._as_vector(w, self.exogenous, "exogenous input w")
        wdot = self._as_vector(wdot, self.exogenous, "exogenous rate wdot")
        m, d = self.model, self.data
        self._kinematics(q, v)
        h = pin.nonLinearEffects(m, self._dd, q, v)
        M = symmetrize_upper(np.asarray(pin.crba(m, self._dd, q)))
        rhs_f = self._applied(q, v, u, w, wdot) - h
        nc = self.n_constraints + len(lock)
        if nc == 0:
            try:
                np.linalg.cholesky(M)
            except np.linalg.LinAlgError:
                raise SingularMassError(f"{self.name}: the mass matrix is not positive definite at q = {q}; "
                                        "check that every moving link has mass and inertia") from None
            qdd = np.linalg.solve(M, rhs_f)
            return (qdd, np.zeros(0)) if return_multipliers else qdd
        J = self._J_current()
        rows = list(self._rows)
        drift = np.concatenate([
            (pin.getFrameClassicalAcceleration(m, d, ia, _LWA).linear
             - pin.getFrameClassicalAcceleration(m, d, ib, _LWA).linear)[rows]
            for _, ia, ib in self._loops]) if self._loops else np.zeros(0)
        rhs_c = -drift
        if baumgarte is not None:
            alpha, beta = baumgarte
            rhs_c = rhs_c - 2.0 * alpha * (J @ v) - beta ** 2 * self._Phi_current()
        if lock:
            Lk = np.zeros((len(lock), self.nv))
            for k, name in enumerate(lock):
                Lk[k, self.joint_index(name)] = 1.0
            J = np.vstack([J, Lk])
            rhs_c = np.concatenate([rhs_c, np.zeros(len(lock))])
        nv = self.nv
        KKT = np.zeros((nv + nc, nv + nc))
        KKT[:nv, :nv] = M
        KKT[:nv, nv:] = J.T
        KKT[nv:, :nv] = J
        sol, cond = _solve_checked(KKT, np.concatenate([rhs_f, rhs_c]))
        if sol is None:
            raise SingularMassError(f"{self.name}: the constrained dynamics (KKT) matrix is singular "
                                    f"(LU pivot ratio {cond:.3g}) at q = {np.round(q, 6).tolist()}: a massless "
                                    "chain, or loop closures that are dependent at this pose")
        qdd = sol[:nv]
        return (qdd, -sol[nv:]) if return_multipliers else qdd

    # ------------------------------------------------------------------ outputs
    def _sensor_current(self, q):
        """Sensor values and gradients (rows of dy/dq) at the current kinematics."""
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
        """
        q = self._check_q(q)
        self._kinematics(q)
        y, _ = self._sensor_current(q)
        y = y + self.sensor_w @ self._as_vector(w, self.exogenous, "exogenous input w")
        return dict(zip(self.sensors, y.tolist()))

    def sensor_jacobian(self, q: np.ndarray) -> np.ndarray:
        """``dy/dq``, shape (n_sensors, nv)."""
        q = self._check_q(q)
        self._kinematics(q)
        return self._sensor_current(q)[1]

    def actuator_velocities(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Rate of each actuator's coordinate (joint rate or point separation rate), shape (n_u,).

        Power delivered by actuator ``j`` is ``u[j] * actuator_velocities(q, v)[j]`` (W).
        """
        q = self._check_q(q)
        v = np.asarray(v, dtype=float).reshape(-1)
        self._kinematics(q)
        out = np.zeros(len(self._acts))
        for j, a in enumerate(self._acts):
            if a[0] == "joint":
                out[j] = v[a[1]]
            else:
                out[j] = self._distance(a[1], a[2], need_hess=False)[1] @ v
        return out

    def actuator_power(self, q: np.ndarray, v: np.ndarray, u) -> dict[str, float]:
        """Mechanical power ``force x velocity`` of each actuator (W), ``name -> value``."""
        u = self._as_vector(u, self.actuators, "actuator input u")
        return dict(zip(self.actuators, (u * self.actuator_velocities(q, v)).tolist()))

    def __repr__(self):
        return (f"Mechanism({self.name!r}: nv={self.nv}, constraints={self.n_constraints}, "
                f"actuators={self.actuators}, exogenous={self.exogenous}, sensors={self.sensors})")


def _inertia_from_parameters(pi: np.ndarray) -> pin.Inertia:
    """``pin.Inertia`` from dynamic parameters; a massless body gives ``Inertia.Zero()``."""
    if abs(pi[0]) <= 1e-12 * max(1.0, float(np.max(np.abs(pi)))):
        if np.max(np.abs(pi)) > 1e-9:
            raise SpecError(f"a link has zero mass but nonzero first/second moments {pi.tolist()}")
        return pin.Inertia.Zero()
    return pin.Inertia.FromDynamicParameters(pi)


def _solve_checked(A, b, rtol=1e-13):
    """Solve ``A x = b`` by LU; ``(None, ratio)`` when A is numerically singular.

    Singularity test: the smallest |U_ii| of the pivoted LU below ``rtol``
    times the largest (cheap; the KKT matrices here are small).
    """
    if not np.all(np.isfinite(A)):
        return None, math.inf
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", scipy.linalg.LinAlgWarning)
        lu, piv = scipy.linalg.lu_factor(A, check_finite=False)
    d = np.abs(np.diag(lu))
    ratio = d.max() / d.min() if d.min() > 0 else math.inf
    if not ratio < 1.0 / rtol:
        return None, ratio
    return scipy.linalg.lu_solve((lu, piv), b, check_finite=False), ratio


def _check_urdf_xml(path: pathlib.Path):
    if not path.is_file():
        raise URDFError(f"{path}: URDF file not found (named by [mechanism] urdf)")
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise URDFError(f"{path}: malformed URDF XML: {exc}") from None
    if root.tag != "robot":
        raise URDFError(f"{path}: the root element is <{root.tag}>, expected <robot>")
    links = {l.get("name") for l in root.findall("link")}
    for j in root.findall("joint"):
        for tag in ("parent", "child"):
            el = j.find(tag)
            if el is None or el.get("link") not in links:
                raise URDFError(f"{path}: joint '{j.get('name')}': <{tag} link=...> "
                                f"{'missing' if el is None else repr(el.get('link'))} is not a declared link")


def load_mechanism(path: str | pathlib.Path) -> Mechanism:
    """Load a mechanism from its TOML spec (the URDF path is relative to it).

    Parameters
    ----------
    path : str or pathlib.Path
        ``urdf/<name>.toml``.

    Returns
    -------
    Mechanism
        With every parameter at its nominal value.

    Raises
    ------
    SpecError, URDFError, UnknownFrameError, InconsistentConstraintError, RedundantConstraintError
    """
    spec = read_spec(path)
    _check_urdf_xml(spec.urdf)
    try:
        model = pin.buildModelFromUrdf(str(spec.urdf))
    except (ValueError, RuntimeError) as exc:
        raise URDFError(f"{spec.urdf}: Pinocchio cannot build a model: {' '.join(str(exc).split())}") from None
    # package:// meshes resolve against the URDF's ancestors; without them
    # the mechanism still works (visual_model is then empty).
    dirs = [str(p) for p in list(spec.urdf.resolve().parents)[:4]]
    try:
        visual = pin.buildGeomFromUrdf(model, str(spec.urdf), pin.GeometryType.VISUAL, package_dirs=dirs)
    except (ValueError, RuntimeError):
        visual = pin.GeometryModel()
    return Mechanism(spec, model, visual)
