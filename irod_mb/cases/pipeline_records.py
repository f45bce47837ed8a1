"""The records a pipeline file is read into: signals, feeds, channels, weights and the spec itself.

:func:`irod_mb.cases.pipeline_spec.read_pipeline` builds them from a checked
``pipelines/<case>.toml`` file; the format is in docs/formats.md.
"""

from __future__ import annotations

import dataclasses
import pathlib
from typing import Any

from irod_mb.errors import InputError

__all__ = ["Feed", "Measurement", "Performance", "PipelineError", "PipelineSpec", "Signal", "Weight"]


class PipelineError(InputError):
    """A pipeline file is malformed or inconsistent with its mechanism."""


@dataclasses.dataclass(frozen=True)
class Weight:
    """A SISO weight ``num(s)/den(s)`` (coefficients, highest power first).

    Attributes
    ----------
    num : tuple of float
        Numerator coefficients.
    den : tuple of float
        Denominator coefficients.
    """

    num: tuple
    den: tuple

    @property
    def is_static(self) -> bool:
        """Whether the weight is a constant gain."""
        return len(self.den) == 1 and len(self.num) == 1

    @property
    def gain(self) -> float:
        """Ratio of the leading coefficients (the gain of a static weight)."""
        return self.num[0] / self.den[0]

    def to_statespace(self):
        """The weight as a ``control.StateSpace`` (one input, one output).

        Returns
        -------
        control.StateSpace
        """
        import control

        return control.tf2ss(control.tf(list(self.num), list(self.den)))


@dataclasses.dataclass(frozen=True)
class Signal:
    """An exogenous design input ``w`` with its weight (``r = W w``).

    Attributes
    ----------
    name : str
        Name of the input.
    weight : Weight
        The weight ``W``.
    unit : str
        Unit of the input.
    """

    name: str
    weight: Weight
    unit: str = ""


@dataclasses.dataclass(frozen=True)
class Feed:
    """Mechanism exogenous input ``input`` driven by ``signal`` after ``delay`` s (Pade order ``pade_order``).

    Attributes
    ----------
    input : str
        Name of the mechanism's exogenous input.
    signal : str
        Name of the driving signal.
    delay : float
        Delay, in s.
    pade_order : int
        Order of the Pade approximation of the delay.
    """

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


    Attributes
    ----------
    name : str
        Name of the measurement.
    sensor : str
        Sensor measured.
    minus : tuple of str
        Signals subtracted.
    noise : float
        Noise gain, in sensor units per unit of ``n``.
    """

    name: str
    sensor: str
    minus: tuple = ()
    noise: float = 0.0


@dataclasses.dataclass(frozen=True)
class Performance:
    """Performance output: ``W (sensor - minus)`` or ``W u[control]``.

    Attributes
    ----------
    name : str
        Name of the output.
    weight : Weight
        The weight ``W``.
    sensor : str or None
        Sensor weighted (or None).
    control : str or None
        Control weighted (or None).
    minus : tuple of str
        Signals subtracted from the sensor.
    """

    name: str
    weight: Weight
    sensor: str | None = None
    control: str | None = None
    minus: tuple = ()


@dataclasses.dataclass(frozen=True)
class PipelineSpec:
    """A parsed, checked pipeline file (see the module docstring).

    Attributes
    ----------
    path, mechanism_path : pathlib.Path
        The pipeline file and the mechanism spec.
    name, title : str
        Case name and human-readable title.
    signals, feeds, controls, measurements, performance : tuple
        Design inputs (Signal), feeds (Feed), actuator names, Measurement and Performance outputs.
    rate_filter_tau : float
        Time constant of the rate filter, in s.
    design_parameter, uncertain_parameter : str
        Mechanism parameters designed and uncertain.
    design_bounds : tuple
        ``(lo, hi)`` of the design parameter.
    uncertain_half_range : float
        Half range of the uncertain parameter (relative to its nominal if ``uncertain_relative``).
    uncertain_relative : bool
        Whether the half range is relative to the nominal value.
    grid_design, grid_check : int
        Uncertainty grid sizes for the design and for the check.
    order : int or str
        Controller order (or ``full``).
    sensitivity_weight : float
        Sensitivity weight ``W``.
    scenario, quick, raw, design_settings, objective : dict
        Simulation scenario, ``[quick]`` overrides, parsed TOML, design settings, objective (``kind``...).
    """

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
    design_settings: dict = dataclasses.field(default_factory=dict)
    objective: dict = dataclasses.field(default_factory=lambda: {"kind": "hinf"})

    def uncertain_range(self, nominal: float) -> tuple[float, float]:
        """``(lo, hi)`` of the uncertain parameter around ``nominal``.

        Parameters
        ----------
        nominal : float
            Nominal value of the uncertain parameter.

        Returns
        -------
        tuple of float
            ``(lo, hi)``.
        """
        h = self.uncertain_half_range * (abs(nominal) if self.uncertain_relative else 1.0)
        return nominal - h, nominal + h

    def settings(self, quick: bool) -> dict:
        """Grid sizes, scenario durations and design settings, with ``[quick]`` overrides when ``quick``.

        Every value was checked by :func:`read_pipeline` (types, ranges, and
        ``0 <= steady_after < duration`` with and without the overrides).


        Parameters
        ----------
        quick : bool
            Apply the ``[quick]`` overrides.

        Returns
        -------
        dict
            The settings.
        """
        s = {"grid_design": self.grid_design, "grid_check": self.grid_check,
             "duration": float(self.scenario["duration"]), "steady_after": float(self.scenario["steady_after"]),
             **self.design_settings}
        if quick:
            s.update(self.quick)
        return s
