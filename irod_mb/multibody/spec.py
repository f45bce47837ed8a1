"""Parse and validate a mechanism spec (``urdf/<name>.toml``).

The format is documented in ``docs_draft/spec_format.md`` (README section
"Mechanism spec format"). This module only reads TOML into plain, frozen
records and checks keys and types; resolving frame and joint names against
the URDF is done by :mod:`irod_mb.multibody.mechanism`.
"""

from __future__ import annotations

import math
import pathlib
import tomllib
from dataclasses import dataclass, field
from typing import Any

from irod_mb.multibody.errors import SpecError

__all__ = [
    "LoopSpec",
    "ActuatorSpec",
    "ForceSpec",
    "SensorSpec",
    "EffectSpec",
    "ParameterSpec",
    "OperatingPointSpec",
    "MechanismSpec",
    "read_spec",
    "AXES",
]

#: Axis letters accepted wherever the spec says ``axis``.
AXES = {"x": 0, "y": 1, "z": 2}
_DOC_KEYS = {"description", "note", "tag", "unit"}
_PLANES = {"xz": (0, 2), "xy": (0, 1), "yz": (1, 2)}


@dataclass(frozen=True)
class LoopSpec:
    """A loop closure: the anchor points on ``frame_a`` and ``frame_b`` coincide."""

    name: str
    frame_a: str
    frame_b: str
    type: str = "pin"
    anchor_a: tuple[float, float, float] = (0.0, 0.0, 0.0)
    anchor_b: tuple[float, float, float] = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class ActuatorSpec:
    """An actuator: ``prismatic_force`` / ``joint_torque`` on ``joint``, or
    ``point_force`` between ``frame_a`` and ``frame_b`` (positive pushes apart)."""

    name: str
    type: str
    joint: str | None = None
    frame_a: str | None = None
    frame_b: str | None = None


@dataclass(frozen=True)
class ForceSpec:
    """A linear spring-damper (see the format description for the fields)."""

    name: str
    type: str
    frame: str | None = None
    frame_a: str | None = None
    frame_b: str | None = None
    joint: str | None = None
    axis: tuple[float, float, float] | None = None
    stiffness: float = 0.0
    damping: float = 0.0
    rest_length: float | None = None
    preload: float | None = None
    driven_by: str | None = None


@dataclass(frozen=True)
class SensorSpec:
    """A measured output: ``position``, ``angle``, ``joint`` or ``distance``."""

    name: str
    type: str
    frame: str | None = None
    axis: str | None = None
    joint: str | None = None
    frame_a: str | None = None
    frame_b: str | None = None
    sign: float = 1.0
    subtract: str | None = None


@dataclass(frozen=True)
class EffectSpec:
    """One effect of a parameter: ``target = scale * value + offset``."""

    kind: str
    scale: float = 1.0
    offset: float = 0.0
    loop: str | None = None
    side: str | None = None
    joint: str | None = None
    frame: str | None = None
    link: str | None = None
    axis: str | None = None
    component: str | None = None
    force: str | None = None
    field: str | None = None


@dataclass(frozen=True)
class ParameterSpec:
    """A named parameter with its admissible range and effects."""

    name: str
    nominal: float
    bounds: tuple[float, float]
    unit: str = ""
    effects: tuple[EffectSpec, ...] = ()


@dataclass(frozen=True)
class OperatingPointSpec:
    """Defaults of :func:`irod_mb.multibody.operating.find_operating_point`."""

    targets: dict[str, float] = field(default_factory=dict)
    free_inputs: tuple[str, ...] = ()
    guess: dict[str, float] = field(default_factory=dict)
    inputs: dict[str, float] = field(default_factory=dict)
    exogenous: dict[str, float] = field(default_factory=dict)


@dataclass(frozen=True)
class MechanismSpec:
    """The whole spec, with the URDF path resolved against the TOML's folder."""

    path: pathlib.Path
    name: str
    urdf: pathlib.Path
    plane_rows: tuple[int, ...] | None
    gravity: tuple[float, float, float]
    loops: tuple[LoopSpec, ...]
    exogenous: tuple[str, ...]
    actuators: tuple[ActuatorSpec, ...]
    forces: tuple[ForceSpec, ...]
    sensors: tuple[SensorSpec, ...]
    parameters: tuple[ParameterSpec, ...]
    operating_point: OperatingPointSpec
    lock: tuple[str, ...] = ()
    independent: tuple[str, ...] | None = None


_KINDS = {
    "loop_anchor": ("loop", "side", "axis"),
    "joint_origin": ("joint", "axis"),
    "frame_origin": ("frame", "axis"),
    "mass": ("link",),
    "com": ("link", "axis"),
    "inertia": ("link", "component"),
    "force": ("force", "field"),
}
_INERTIA_COMPONENTS = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
_FORCE_FIELDS = ("stiffness", "damping", "preload", "rest_length")


class _Table:
    """A TOML table with key checking and located error messages."""

    def __init__(self, data: Any, where: str, file: str):
        if not isinstance(data, dict):
            raise SpecError(f"{file}: {where} must be a table, found {type(data).__name__}")
        self.data, self.where, self.file = data, where, file
        self.used: set[str] = set()

    def _err(self, msg: str) -> SpecError:
        return SpecError(f"{self.file}: {self.where}: {msg}")

    def get(self, key, kind, default=None, required=False):
        self.used.add(key)
        if key not in self.data:
            if required:
                raise self._err(f"missing required key '{key}'")
            return default
        val = self.data[key]
        if kind is float:
            if isinstance(val, bool) or not isinstance(val, (int, float)):
                raise self._err(f"'{key}' must be a number, found {val!r}")
            val = float(val)
            if not math.isfinite(val):
                raise self._err(f"'{key}' must be finite, found {val!r}")
        elif kind is str:
            if not isinstance(val, str) or not val:
                raise self._err(f"'{key}' must be a non-empty string, found {val!r}")
        elif kind == "vec3":
            if (not isinstance(val, list) or len(val) != 3
                    or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in val)):
                raise self._err(f"'{key}' must be a list of 3 numbers, found {val!r}")
            val = tuple(float(v) for v in val)
        elif kind == "strlist":
            if not isinstance(val, list) or not all(isinstance(v, str) for v in val):
                raise self._err(f"'{key}' must be a list of strings, found {val!r}")
            val = tuple(val)
        elif kind == "numdict":
            if not isinstance(val, dict) or not all(
                    isinstance(v, (int, float)) and not isinstance(v, bool) for v in val.values()):
                raise self._err(f"'{key}' must be a table of numbers, found {val!r}")
            val = {k: float(v) for k, v in val.items()}
        elif kind == "list":
            if not isinstance(val, list):
                raise self._err(f"'{key}' must be an array of tables")
        return val

    def finish(self):
        unknown = set(self.data) - self.used - _DOC_KEYS
        if unknown:
            raise self._err(f"unknown key(s) {sorted(unknown)}; known: {sorted(self.used)}")


def _axis_vector(t: _Table, key: str):
    raw = t.data.get(key)
    if raw is None:
        t.used.add(key)
        return None
    if isinstance(raw, str):
        t.used.add(key)
        if raw.lstrip("-") not in AXES:
            raise t._err(f"'{key}' must be x, y, z (optionally with '-') or 3 numbers, found {raw!r}")
        v = [0.0, 0.0, 0.0]
        v[AXES[raw.lstrip('-')]] = -1.0 if raw.startswith("-") else 1.0
        return tuple(v)
    v = t.get(key, "vec3")
    n = math.sqrt(sum(c * c for c in v))
    if n == 0.0:
        raise t._err(f"'{key}' must not be the zero vector")
    return tuple(c / n for c in v)


def _axis_letter(t: _Table, key: str, required=True):
    val = t.get(key, str, required=required)
    if val is not None and val not in AXES:
        raise t._err(f"'{key}' must be one of x, y, z, found {val!r}")
    return val


def _unique(items, what, file):
    seen = set()
    for it in items:
        if it.name in seen:
            raise SpecError(f"{file}: two {what} entries are named '{it.name}'; names must be unique")
        seen.add(it.name)


def read_spec(path: str | pathlib.Path) -> MechanismSpec:
    """Read and validate a mechanism spec.

    Parameters
    ----------
    path : str or pathlib.Path
        The ``.toml`` file; its ``[mechanism] urdf`` is relative to its folder.

    Returns
    -------
    MechanismSpec

    Raises
    ------
    SpecError
        Missing file, TOML syntax error, missing/unknown/ill-typed keys.
    """
    path = pathlib.Path(path)
    file = str(path)
    if not path.is_file():
        raise SpecError(f"{file}: spec file not found")
    try:
        raw = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise SpecError(f"{file}: TOML syntax error: {exc}") from None
    known_top = {"mechanism", "loop", "exogenous", "actuator", "force", "sensor",
                 "parameter", "operating_point", "linearize"}
    unknown = set(raw) - known_top
    if unknown:
        raise SpecError(f"{file}: unknown top-level table(s) {sorted(unknown)}; known: {sorted(known_top)}")
    if "mechanism" not in raw:
        raise SpecError(f"{file}: missing the [mechanism] table")
    mt = _Table(raw["mechanism"], "[mechanism]", file)
    name = mt.get("name", str, default=path.stem)
    urdf = path.parent / mt.get("urdf", str, required=True)
    planar = mt.get("planar", str)
    if planar is not None and planar not in _PLANES:
        raise mt._err(f"'planar' must be one of {sorted(_PLANES)}, found {planar!r}")
    gravity = mt.get("gravity", "vec3", default=(0.0, 0.0, -9.81))
    mt.finish()

    def tables(key):
        items = raw.get(key, [])
        if not isinstance(items, list):
            raise SpecError(f"{file}: '{key}' must be an array of tables ([[{key}]])")
        return [_Table(d, f"[[{key}]] #{i + 1}" + (f" '{d.get('name')}'" if isinstance(d, dict) and "name" in d else ""), file)
                for i, d in enumerate(items)]

    loops = []
    for t in tables("loop"):
        typ = t.get("type", str, default="pin")
        if typ != "pin":
            raise t._err(f"'type' must be 'pin', found {typ!r}")
        loops.append(LoopSpec(t.get("name", str, required=True), t.get("frame_a", str, required=True),
                              t.get("frame_b", str, required=True), typ,
                              t.get("anchor_a", "vec3", default=(0.0, 0.0, 0.0)),
                              t.get("anchor_b", "vec3", default=(0.0, 0.0, 0.0))))
        t.finish()
    exo = []
    for t in tables("exogenous"):
        exo.append(t.get("name", str, required=True))
        t.finish()
    if len(set(exo)) != len(exo):
        raise SpecError(f"{file}: exogenous input names must be unique, found {exo}")

    acts = []
    for t in tables("actuator"):
        typ = t.get("type", str, required=True)
        if typ in ("prismatic_force", "joint_torque"):
            a = ActuatorSpec(t.get("name", str, required=True), typ, joint=t.get("joint", str, required=True))
        elif typ == "point_force":
            a = ActuatorSpec(t.get("name", str, required=True), typ, frame_a=t.get("frame_a", str, required=True),
                             frame_b=t.get("frame_b", str, required=True))
        else:
            raise t._err(f"'type' must be prismatic_force, joint_torque or point_force, found {typ!r}")
        t.finish()
        acts.append(a)

    forces = []
    for t in tables("force"):
        typ = t.get("type", str, required=True)
        nm = t.get("name", str, required=True)
        common = dict(stiffness=t.get("stiffness", float, default=0.0), damping=t.get("damping", float, default=0.0),
                      rest_length=t.get("rest_length", float), preload=t.get("preload", float),
                      driven_by=t.get("driven_by", str))
        if typ == "spring_damper":
            frame = t.get("frame", str)
            fa, fb = t.get("frame_a", str), t.get("frame_b", str)
            if frame is None and (fa is None or fb is None):
                raise t._err("a spring_damper needs 'frame' (to ground) or both 'frame_a' and 'frame_b'")
            if frame is not None and (fa is not None or fb is not None):
                raise t._err("give either 'frame' or 'frame_a'/'frame_b', not both")
            axis = _axis_vector(t, "axis")
            if frame is not None and axis is None:
                raise t._err("a spring_damper to ground needs 'axis' (world direction)")
            f = ForceSpec(nm, typ, frame=frame, frame_a=fa, frame_b=fb, axis=axis, **common)
        elif typ == "joint_spring_damper":
            f = ForceSpec(nm, typ, joint=t.get("joint", str, required=True), **common)
        else:
            raise t._err(f"'type' must be spring_damper or joint_spring_damper, found {typ!r}")
        if f.driven_by is not None and f.driven_by not in exo:
            raise t._err(f"'driven_by' names '{f.driven_by}', which is not an [[exogenous]] input {exo}")
        t.finish()
        forces.append(f)

    sensors = []
    for t in tables("sensor"):
        typ = t.get("type", str, required=True)
        nm = t.get("name", str, required=True)
        raw_axis = t.data.get("axis")
        sign = 1.0
        if isinstance(raw_axis, str) and raw_axis.startswith("-"):
            sign = -1.0
            t.data = {**t.data, "axis": raw_axis[1:]}
        if typ == "position":
            s = SensorSpec(nm, typ, frame=t.get("frame", str, required=True), axis=_axis_letter(t, "axis"))
        elif typ == "angle":
            s = SensorSpec(nm, typ, frame=t.get("frame", str, required=True), axis=_axis_letter(t, "axis", False) or "y")
        elif typ == "joint":
            s = SensorSpec(nm, typ, joint=t.get("joint", str, required=True))
        elif typ == "distance":
            s = SensorSpec(nm, typ, frame_a=t.get("frame_a", str, required=True), frame_b=t.get("frame_b", str, required=True))
        else:
            raise t._err(f"'type' must be position, angle, joint or distance, found {typ!r}")
        if sign < 0 and typ not in ("position", "angle"):
            raise t._err("a negative axis ('-x', '-y', '-z') applies to position and angle sensors only")
        subtract = t.get("subtract", str)
        if subtract is not None and subtract not in exo:
            raise t._err(f"'subtract' names '{subtract}', which is not an [[exogenous]] input {exo}")
        from dataclasses import replace as _replace
        s = _replace(s, sign=sign, subtract=subtract)
        t.finish()
        sensors.append(s)

    params = []
    for t in tables("parameter"):
        nm = t.get("name", str, required=True)
        nominal = t.get("nominal", float, required=True)
        bounds = t.get("bounds", "list", default=[-math.inf, math.inf])
        if (len(bounds) != 2 or not all(isinstance(b, (int, float)) and not isinstance(b, bool) for b in bounds)
                or not bounds[0] <= nominal <= bounds[1]):
            raise t._err(f"'bounds' must be [lo, hi] with lo <= nominal <= hi, found {bounds!r} (nominal {nominal})")
        effects = []
        for j, e in enumerate(t.get("effect", "list", required=True)):
            et = _Table(e, f"{t.where} effect #{j + 1}", file)
            kind = et.get("kind", str, required=True)
            if kind not in _KINDS:
                raise et._err(f"'kind' must be one of {sorted(_KINDS)}, found {kind!r}")
            kw = {}
            for key in _KINDS[kind]:
                kw[key] = et.get(key, str, required=True)
            if "axis" in kw and kw["axis"] not in AXES:
                raise et._err(f"'axis' must be x, y or z, found {kw['axis']!r}")
            if kind == "loop_anchor" and kw["side"] not in ("a", "b"):
                raise et._err(f"'side' must be 'a' or 'b', found {kw['side']!r}")
            if kind == "inertia" and kw["component"] not in _INERTIA_COMPONENTS:
                raise et._err(f"'component' must be one of {_INERTIA_COMPONENTS}, found {kw['component']!r}")
            if kind == "force" and kw["field"] not in _FORCE_FIELDS:
                raise et._err(f"'field' must be one of {_FORCE_FIELDS}, found {kw['field']!r}")
            effects.append(EffectSpec(kind, et.get("scale", float, default=1.0), et.get("offset", float, default=0.0), **kw))
            et.finish()
        if not effects:
            raise t._err("a parameter needs at least one [[parameter.effect]]")
        params.append(ParameterSpec(nm, nominal, (float(bounds[0]), float(bounds[1])), t.data.get("unit", ""), tuple(effects)))
        t.finish()

    op_raw = raw.get("operating_point", {})
    ot = _Table(op_raw, "[operating_point]", file)
    op = OperatingPointSpec(ot.get("targets", "numdict", default={}), ot.get("free_inputs", "strlist", default=()),
                            ot.get("guess", "numdict", default={}), ot.get("inputs", "numdict", default={}),
                            ot.get("exogenous", "numdict", default={}))
    ot.finish()
    lt = _Table(raw.get("linearize", {}), "[linearize]", file)
    lock = lt.get("lock", "strlist", default=())
    independent = lt.get("independent", "strlist")
    lt.finish()

    for items, what in ((loops, "[[loop]]"), (acts, "[[actuator]]"), (forces, "[[force]]"),
                        (sensors, "[[sensor]]"), (params, "[[parameter]]")):
        _unique(items, what, file)
    return MechanismSpec(path, name, urdf, _PLANES[planar] if planar else None, gravity, tuple(loops), tuple(exo),
                         tuple(acts), tuple(forces), tuple(sensors), tuple(params), op, tuple(lock),
                         tuple(independent) if independent is not None else None)
