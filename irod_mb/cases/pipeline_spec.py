"""Declarative design runs: the ``pipelines/<case>.toml`` format.

A pipeline file names a mechanism spec and says how the machine becomes a
generalized plant (signals, feeds, measurements, performance outputs), which
parameter is designed and which is uncertain, the three designs to compare
and the nonlinear test scenario. :func:`read_pipeline` parses and checks it
against the mechanism, so a bad file fails before any work is done. The
format is documented in README.md ("Design runs").
"""

from __future__ import annotations

import dataclasses
import math
import pathlib
import tomllib
from typing import Any

from irod_mb.errors import InputError
from irod_mb.multibody.mechanism import Mechanism, load_mechanism

__all__ = [
    "PipelineError",
    "Weight",
    "Signal",
    "Feed",
    "Measurement",
    "Performance",
    "PipelineSpec",
    "read_pipeline",
]


class PipelineError(InputError):
    """A pipeline file is malformed or inconsistent with its mechanism."""


@dataclasses.dataclass(frozen=True)
class Weight:
    """A SISO weight ``num(s)/den(s)`` (coefficients, highest power first)."""

    num: tuple
    den: tuple

    @property
    def is_static(self) -> bool:
        return len(self.den) == 1 and len(self.num) == 1

    @property
    def gain(self) -> float:
        return self.num[0] / self.den[0]


@dataclasses.dataclass(frozen=True)
class Signal:
    """An exogenous design input ``w`` with its weight (``r = W w``)."""

    name: str
    weight: Weight
    unit: str = ""


@dataclasses.dataclass(frozen=True)
class Feed:
    """Mechanism exogenous input ``input`` driven by ``signal`` after ``delay`` s (Pade order ``pade_order``)."""

    input: str
    signal: str
    delay: float = 0.0
    pade_order: int = 1


@dataclasses.dataclass(frozen=True)
class Measurement:
    """Measured output ``y = sensor - sum(minus signals) + noise * n``.

    ``noise > 0`` adds a design input ``<name>_noise`` (sensor noise, in the
    sensor's units per unit of ``n``); it keeps ``D21`` of full row rank,
    which the synthesis needs to be well posed. The simulation has no noise.
    """

    name: str
    sensor: str
    minus: tuple = ()
    noise: float = 0.0


@dataclasses.dataclass(frozen=True)
class Performance:
    """Performance output: ``W (sensor - minus)`` or ``W u[control]``."""

    name: str
    weight: Weight
    sensor: str | None = None
    control: str | None = None
    minus: tuple = ()


@dataclasses.dataclass(frozen=True)
class PipelineSpec:
    """A parsed, checked pipeline file (see the module docstring)."""

    path: pathlib.Path
    name: str
    title: str
    mechanism_path: pathlib.Path
    signals: tuple
    feeds: tuple
    controls: tuple
    measurements: tuple
    performance: tuple
    rate_filter_tau: float
    design_parameter: str
    design_bounds: tuple
    uncertain_parameter: str
    uncertain_half_range: float
    uncertain_relative: bool
    grid_design: int
    grid_check: int
    order: Any
    sensitivity_weight: float
    scenario: dict
    quick: dict
    raw: dict = dataclasses.field(repr=False, default_factory=dict)

    def uncertain_range(self, nominal: float) -> tuple[float, float]:
        """``(lo, hi)`` of the uncertain parameter around ``nominal``."""
        h = self.uncertain_half_range * (abs(nominal) if self.uncertain_relative else 1.0)
        return nominal - h, nominal + h

    def settings(self, quick: bool) -> dict:
        """Grid sizes and scenario durations, with ``[quick]`` overrides when ``quick``."""
        d = self.raw.get("designs", {})
        s = {"grid_design": self.grid_design, "grid_check": self.grid_check,
             "duration": float(self.scenario["duration"]), "steady_after": float(self.scenario["steady_after"]),
             "outer_grid": int(d.get("outer_grid", 5)), "outer_iterations": int(d.get("outer_iterations", 12)),
             "irod_order": d.get("irod_order", self.order), "bmi_steps": int(d.get("bmi_steps", 6)),
             "polish_iter": int(d.get("polish_iter", 200)), "outer_xatol": float(d.get("outer_xatol", 0.005)),
             "irod_bmi": str(d.get("irod_bmi", "final")), "robust_bmi": bool(d.get("robust_bmi", False)),
             "lower_bound": d.get("lower_bound", "nominal")}
        if quick:
            for k, v in self.quick.items():
                # numbers take the type of the default (duration 25 -> 25.0); anything else as given
                numeric = k in s and isinstance(s[k], (int, float)) and not isinstance(s[k], bool)
                s[k] = type(s[k])(v) if numeric and isinstance(v, (int, float)) else v
        return s


def _fail(path, msg: str):
    raise PipelineError(f"{path}: {msg}")


def _weight(path, where: str, value) -> Weight:
    if value is None:
        return Weight((1.0,), (1.0,))
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        if not math.isfinite(value):
            _fail(path, f"{where}: weight must be finite, got {value}")
        return Weight((float(value),), (1.0,))
    if isinstance(value, dict) and set(value) == {"num", "den"}:
        try:
            num = tuple(float(x) for x in value["num"])
            den = tuple(float(x) for x in value["den"])
        except (TypeError, ValueError):
            _fail(path, f"{where}: weight num/den must be lists of numbers")
        if not den or den[0] == 0 or len(num) > len(den) or not all(map(math.isfinite, num + den)):
            _fail(path, f"{where}: weight must be proper with a nonzero leading denominator coefficient, "
                        f"got num={list(num)} den={list(den)}")
        return Weight(num, den)
    _fail(path, f"{where}: weight must be a number or {{num = [...], den = [...]}}, got {value!r}")


def _table(path, data, key, required=True, kind=dict):
    if key not in data:
        if required:
            _fail(path, f"missing [{key}] section")
        return kind()
    val = data[key]
    if not isinstance(val, kind):
        _fail(path, f"[{key}] must be a {'table' if kind is dict else 'list of tables'}")
    return val


def _str(path, table: dict, key: str, where: str, default=None) -> str:
    v = table.get(key, default)
    if not isinstance(v, str) or not v:
        _fail(path, f"{where}: key {key!r} must be a non-empty string, got {v!r}")
    return v


def _minus(path, table, where) -> tuple:
    m = table.get("minus", ())
    if isinstance(m, str):
        m = (m,)
    if not isinstance(m, (list, tuple)) or not all(isinstance(x, str) for x in m):
        _fail(path, f"{where}: 'minus' must be a signal name or a list of names")
    return tuple(m)


def read_pipeline(path: str | pathlib.Path, mech: Mechanism | None = None) -> PipelineSpec:
    """Parse and check a pipeline file.

    Parameters
    ----------
    path : str or Path
        The ``.toml`` file.
    mech : Mechanism, optional
        The mechanism it names (loaded from ``[pipeline] mechanism`` if not given);
        every channel name is checked against it.

    Returns
    -------
    PipelineSpec

    Raises
    ------
    PipelineError
        Malformed TOML, a missing key, an unknown channel or parameter name,
        design bounds that exclude the nominal value, a bad scenario.
    """
    path = pathlib.Path(path)
    if not path.is_file():
        raise PipelineError(f"pipeline file {path} does not exist")
    try:
        data = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise PipelineError(f"{path}: malformed TOML: {exc}") from None
    head = _table(path, data, "pipeline")
    name = _str(path, head, "name", "[pipeline]")
    mech_path = (path.parent / _str(path, head, "mechanism", "[pipeline]")).resolve()
    if mech is None:
        if not mech_path.is_file():
            _fail(path, f"[pipeline] mechanism: {mech_path} does not exist")
        mech = load_mechanism(mech_path)

    signals = []
    for k, s in enumerate(_table(path, data, "signal", kind=list)):
        where = f"[[signal]] #{k + 1}"
        signals.append(Signal(_str(path, s, "name", where), _weight(path, where, s.get("weight")),
                              str(s.get("unit", ""))))
    sig_names = [s.name for s in signals]
    if not signals:
        _fail(path, "at least one [[signal]] (exogenous design input) is required")
    if len(set(sig_names)) != len(sig_names):
        _fail(path, f"duplicate [[signal]] names in {sig_names}")

    def known_signal(n, where):
        if n not in sig_names:
            _fail(path, f"{where}: unknown signal {n!r}; signals are {sig_names}")

    feeds = []
    for k, f in enumerate(_table(path, data, "feed", required=False, kind=list)):
        where = f"[[feed]] #{k + 1}"
        inp, sig = _str(path, f, "input", where), _str(path, f, "signal", where)
        if inp not in mech.exogenous:
            _fail(path, f"{where}: unknown mechanism exogenous input {inp!r}; {mech.name} has {list(mech.exogenous)}")
        known_signal(sig, where)
        delay = float(f.get("delay", 0.0))
        order = int(f.get("pade_order", 1))
        if not (math.isfinite(delay) and delay >= 0) or order < 1:
            _fail(path, f"{where}: delay must be >= 0 s and pade_order >= 1, got {delay}, {order}")
        feeds.append(Feed(inp, sig, delay, order))

    ch = _table(path, data, "channels")
    controls = ch.get("controls")
    if not isinstance(controls, list) or not controls:
        _fail(path, "[channels] controls must be a non-empty list of actuator names")
    for c in controls:
        if c not in mech.actuators:
            _fail(path, f"[channels] controls: unknown actuator {c!r}; {mech.name} has {list(mech.actuators)}")
    tau = float(ch.get("rate_filter_tau", 1e-3))
    if not tau > 0:
        _fail(path, f"[channels] rate_filter_tau must be > 0 s, got {tau}")

    measurements = []
    for k, m in enumerate(_table(path, data, "measurement", kind=list)):
        where = f"[[measurement]] #{k + 1}"
        sensor = _str(path, m, "sensor", where)
        if sensor not in mech.sensors:
            _fail(path, f"{where}: unknown sensor {sensor!r}; {mech.name} has {list(mech.sensors)}")
        minus = _minus(path, m, where)
        for n in minus:
            known_signal(n, where)
        noise = m.get("noise", 0.0)
        if not isinstance(noise, (int, float)) or not (math.isfinite(noise) and noise >= 0):
            _fail(path, f"{where}: noise must be a number >= 0, got {noise!r}")
        measurements.append(Measurement(_str(path, m, "name", where, sensor), sensor, minus, float(noise)))
    if not measurements:
        _fail(path, "at least one [[measurement]] is required")

    perf = []
    for k, p in enumerate(_table(path, data, "performance", kind=list)):
        where = f"[[performance]] #{k + 1}"
        sensor, control = p.get("sensor"), p.get("control")
        if (sensor is None) == (control is None):
            _fail(path, f"{where}: give exactly one of 'sensor' or 'control'")
        if sensor is not None and sensor not in mech.sensors:
            _fail(path, f"{where}: unknown sensor {sensor!r}; {mech.name} has {list(mech.sensors)}")
        if control is not None and control not in controls:
            _fail(path, f"{where}: control {control!r} is not in [channels] controls {controls}")
        minus = _minus(path, p, where)
        for n in minus:
            known_signal(n, where)
        perf.append(Performance(_str(path, p, "name", where), _weight(path, where, p.get("weight")),
                                sensor, control, minus))
    if not perf:
        _fail(path, "at least one [[performance]] output is required")

    design = _table(path, data, "design")
    dpar = _str(path, design, "parameter", "[design]")
    if dpar not in mech.parameters:
        _fail(path, f"[design] parameter: unknown parameter {dpar!r}; {mech.name} has {list(mech.parameters)}")
    bounds = design.get("bounds")
    if not (isinstance(bounds, list) and len(bounds) == 2 and all(isinstance(b, (int, float)) for b in bounds)
            and bounds[0] < bounds[1]):
        _fail(path, f"[design] bounds must be [lo, hi] with lo < hi, got {bounds!r}")
    nominal = mech.parameters[dpar]
    if not bounds[0] <= nominal <= bounds[1]:
        _fail(path, f"[design] bounds {bounds} exclude the nominal {dpar} = {nominal}; "
                    "widen them so the nominal design is admissible")
    plo, phi = mech.parameter_spec(dpar).bounds
    if bounds[0] < plo or bounds[1] > phi:
        _fail(path, f"[design] bounds {bounds} leave the admissible range [{plo}, {phi}] of {dpar} "
                    f"in the mechanism spec")

    unc = _table(path, data, "uncertain")
    upar = _str(path, unc, "parameter", "[uncertain]")
    if upar not in mech.parameters:
        _fail(path, f"[uncertain] parameter: unknown parameter {upar!r}; {mech.name} has {list(mech.parameters)}")
    if ("half_range" in unc) == ("half_range_relative" in unc):
        _fail(path, "[uncertain]: give exactly one of half_range (parameter units) or half_range_relative")
    relative = "half_range_relative" in unc
    half = float(unc["half_range_relative" if relative else "half_range"])
    if not half > 0:
        _fail(path, f"[uncertain] half range must be > 0, got {half}")
    grids = {k: int(unc.get(k, d)) for k, d in (("grid_design", 5), ("grid_check", 11))}
    if min(grids.values()) < 2:
        _fail(path, f"[uncertain] grids need at least 2 points, got {grids}")

    designs = _table(path, data, "designs", required=False)
    order = designs.get("order", "full")
    if not (order == "full" or (isinstance(order, int) and order >= 0)):
        _fail(path, f"[designs] order must be 'full' or an integer >= 0, got {order!r}")
    sweight = float(designs.get("sensitivity_weight", 1.0))

    scen = _table(path, data, "scenario")
    ssig = _str(path, scen, "signal", "[scenario]")
    known_signal(ssig, "[scenario]")
    for key in ("amplitude", "frequency_hz", "duration", "steady_after"):
        if not isinstance(scen.get(key), (int, float)) or not math.isfinite(scen[key]):
            _fail(path, f"[scenario] {key} must be a number")
    if not 0 <= scen["steady_after"] < scen["duration"]:
        _fail(path, f"[scenario] steady_after must lie in [0, duration), got {scen['steady_after']}")
    tracked = _str(path, scen, "tracked", "[scenario]")
    if tracked not in [m.name for m in measurements]:
        _fail(path, f"[scenario] tracked {tracked!r} is not a [[measurement]] name")
    for joint, lim in scen.get("limits", {}).items():
        if joint not in mech.joint_names:
            _fail(path, f"[scenario] limits: unknown joint {joint!r}")
        if not (isinstance(lim, list) and len(lim) == 2 and lim[0] < lim[1]):
            _fail(path, f"[scenario] limits.{joint} must be [lo, hi], got {lim!r}")
    quick = _table(path, data, "quick", required=False)
    return PipelineSpec(path=path, name=name, title=str(head.get("title", name)), mechanism_path=mech_path,
                        signals=tuple(signals), feeds=tuple(feeds), controls=tuple(controls),
                        measurements=tuple(measurements), performance=tuple(perf), rate_filter_tau=tau,
                        design_parameter=dpar, design_bounds=(float(bounds[0]), float(bounds[1])),
                        uncertain_parameter=upar, uncertain_half_range=half, uncertain_relative=relative,
                        grid_design=grids["grid_design"], grid_check=grids["grid_check"], order=order,
                        sensitivity_weight=sweight, scenario=dict(scen), quick=dict(quick), raw=data)
