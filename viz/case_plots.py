"""Figures of a case study's report computed from its nonlinear runs (see :mod:`viz.case_report`).

:func:`tracked_output_plot`: the tracked output of each design against its
reference. A run records ``dy = y - y0 - r(t)`` (the measurement's error,
:mod:`irod_mb.cases.simulate`); the reference ``r(t)`` is the scenario's
(:func:`irod_mb.cases.scenario.scenario_inputs`), so the measured output,
as a deviation from its operating value ``y0``, is ``dy + r``.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from viz.items import Figure
from viz.plots import tracking_plot

__all__ = ["tracked_output_plot"]


def tracked_output_plot(result, labels: Mapping[str, str] | None = None) -> Figure:
    """The tracked output against its reference for every design of a case run.

    Parameters
    ----------
    result : irod_mb.cases.pipeline.CaseResult
        A design run (its spec, nominal model and nominal-parameter simulations).
    labels : mapping of str to str, optional
        Display name of each design key (``"irod" -> "IROD"``).

    Returns
    -------
    Figure
        One axes per design: measured output and reference, as deviations from the
        operating value, in the output's units.
    """
    from irod_mb.cases.scenario import scenario_inputs

    spec, sims = result.spec, result.simulations
    tracked = spec.scenario["tracked"]
    k = [m.name for m in spec.measurements].index(tracked)
    _, reference, _ = scenario_inputs(spec, result.models["nominal"].mech.exogenous)
    labels = labels or {}
    series = {}
    for key in result.results["designs"]:
        t = np.asarray(sims[key]["t"], dtype=float)
        r = np.array([reference(float(tt))[k] for tt in t])
        series[labels.get(key, key)] = (t, np.asarray(sims[key]["tracked"], dtype=float) + r, r)
    sensor = spec.measurements[k].sensor
    return tracking_plot(series, ylabel=f"{sensor} (deviation)",
                         title=f"tracked output {tracked}: measured {sensor} and its reference",
                         caption="nonlinear runs at the nominal uncertain parameter; measured = error + "
                                 "reference, both as deviations from the operating point")
