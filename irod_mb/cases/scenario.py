"""Test scenarios of the case studies: exogenous signals as functions of time.

A scenario drives one design signal with a sinusoid ``a sin(2 pi f t)``,
faded in over the first period with ``(1 - cos(pi t / T))/2`` so the run
starts from rest at the operating point. Each feed sees the signal delayed
(the terrain reaching the tires after the header tip); the damper rate
inputs see its exact time derivative.

The metrics of a run are taken over :func:`metric_window`: from the later of
``steady_after`` and the end of the fade-in at the last feed
(:func:`fade_in_end`), to the end of the run, in quick and full runs alike, so
no metric averages over the fade-in transient.
"""

from __future__ import annotations

import math

import numpy as np

from irod_mb.cases.pipeline_records import PipelineSpec

__all__ = ["FadedSine", "fade_in_end", "metric_window", "scenario_inputs"]


class FadedSine:
    """``s(t) = a sin(2 pi f t) * fade(t)``, zero for ``t <= 0``, with its derivative.

    Parameters
    ----------
    amplitude : float
        ``a`` (signal units).
    frequency_hz : float
        ``f`` (Hz).
    fade : float, optional
        Fade-in time (s); default one period.
    """

    def __init__(self, amplitude: float, frequency_hz: float, fade: float | None = None):
        self.a, self.om = float(amplitude), 2.0 * math.pi * float(frequency_hz)
        self.T = float(fade) if fade is not None else 1.0 / float(frequency_hz)

    def value(self, t: float) -> float:
        """The signal at time ``t`` (s); 0 for ``t <= 0``.

        Parameters
        ----------
        t : float
            Time (s).

        Returns
        -------
        float
            Value, in the unit of the amplitude.
        """
        if t <= 0:
            return 0.0
        g = 0.5 * (1.0 - math.cos(math.pi * t / self.T)) if t < self.T else 1.0
        return self.a * math.sin(self.om * t) * g

    def rate(self, t: float) -> float:
        """Time derivative of :meth:`value` at ``t`` (s); 0 for ``t <= 0``.

        Parameters
        ----------
        t : float
            Time (s).

        Returns
        -------
        float
            Rate, amplitude unit per second.
        """
        if t <= 0:
            return 0.0
        s, c = math.sin(self.om * t), math.cos(self.om * t)
        if t < self.T:
            g = 0.5 * (1.0 - math.cos(math.pi * t / self.T))
            dg = 0.5 * math.pi / self.T * math.sin(math.pi * t / self.T)
            return self.a * (self.om * c * g + s * dg)
        return self.a * self.om * c


def fade_in_end(scenario: dict, feeds=()) -> float:
    """The time at which every input the scenario drives has reached its full amplitude.

    Parameters
    ----------
    scenario : dict
        The ``[scenario]`` table as read (``signal``, ``frequency_hz``, optional ``fade``).
    feeds : sequence of Feed
        The pipeline's feeds (``signal``, ``delay`` in s); those of the driven signal see it delayed.

    Returns
    -------
    float
        Fade-in time (default one period ``1 / frequency_hz``) plus the longest delay of a feed
        of the driven signal, in s.
    """
    fade = float(scenario.get("fade", 1.0 / float(scenario["frequency_hz"])))
    return fade + max((float(f.delay) for f in feeds if f.signal == scenario["signal"]), default=0.0)


def metric_window(spec: PipelineSpec, settings: dict) -> tuple[float, float]:
    """The time window of a run's metrics: after ``steady_after`` and after the fade-in.

    Parameters
    ----------
    spec : PipelineSpec
        The run's pipeline (scenario and feeds).
    settings : dict
        The run's settings (``steady_after``, ``duration``, in s; quick or full).

    Returns
    -------
    tuple of float
        ``(start, end)`` in s: ``start = max(steady_after, fade_in_end)``, ``end = duration``.
    """
    start = max(float(settings["steady_after"]), fade_in_end(spec.scenario, spec.feeds))
    return start, float(settings["duration"])


def scenario_inputs(spec: PipelineSpec, exogenous_names, amplitude_scale: float = 1.0):
    """The exogenous and reference functions of the spec's scenario.

    Parameters
    ----------
    spec : PipelineSpec
    exogenous_names : sequence of str
        The mechanism's exogenous inputs, in its order.
    amplitude_scale : float
        Multiplies the scenario amplitude (e.g. small inputs for the
        linear-versus-nonlinear check).

    Returns
    -------
    exogenous : callable ``t -> (w, wdot)``
        Arrays in ``exogenous_names`` order (deviations).
    reference : callable ``t -> r``
        For each measurement, the sum of its ``minus`` signals at ``t``.
    signal : FadedSine
        The driven signal.
    """
    sc = spec.scenario
    sig = FadedSine(amplitude_scale * sc["amplitude"], sc["frequency_hz"], sc.get("fade"))
    driven = sc["signal"]
    feeds = [(list(exogenous_names).index(f.input), f.delay) for f in spec.feeds if f.signal == driven]
    nw = len(exogenous_names)

    def exogenous(t):
        w, wd = np.zeros(nw), np.zeros(nw)
        for k, T in feeds:
            w[k] = sig.value(t - T)
            wd[k] = sig.rate(t - T)
        return w, wd

    coef = np.array([float(m.minus.count(driven)) for m in spec.measurements])

    def reference(t):
        return coef * sig.value(t)

    return exogenous, reference, sig
