"""The run report's sensitivity section: one plot per uncertain parameter, from that parameter's runs."""

from __future__ import annotations

import types

import numpy as np
from multi_specs import LB_STEP, M_STEP, write_specs

from irod_mb.cases.casestudy import CaseStudy
from irod_mb.cases.pipeline_spec import read_pipeline
from viz.case_report import _sensitivity_plots


def test_one_sensitivity_plot_per_parameter_with_its_name_and_unit(tmp_path):
    spec = read_pipeline(write_specs(tmp_path)["lift_multi"])
    mech = CaseStudy(spec).mech
    t = np.linspace(0.0, 2.0, 11)
    slope = {"": 0.0, "m_payload": 3.0, "LB": -7.0}          # d tracked / d parameter, known
    steps = {"m_payload": M_STEP, "LB": LB_STEP}
    sims = {}
    for k, key in enumerate(("nominal", "robust", "irod")):
        sims[key] = {"t": t, "tracked": 0.1 * t}
        for name, (plus, minus) in (("m_payload", ("+", "-")), ("LB", ("+LB", "-LB"))):
            for tag, sign in ((plus, 1.0), (minus, -1.0)):
                sims[key + tag] = {"t": t, "tracked": 0.1 * t + sign * steps[name] * (k + 1) * slope[name] * t}
    res = {"designs": {"nominal": {}, "robust": {}, "irod": {}},
           "uncertain_parameters": [{"name": n, "sensitivity_step": steps[n]} for n in ("m_payload", "LB")]}
    result = types.SimpleNamespace(results=res, simulations=sims, spec=spec,
                                   models={"nominal": types.SimpleNamespace(mech=mech)})
    figs = _sensitivity_plots(result)
    assert len(figs) == 2
    titles = [f.figure.axes[0].get_title() for f in figs]
    assert titles == ["sensitivity to m_payload [kg]", "sensitivity to LB [m]"]
    for fig, name in zip(figs, ("m_payload", "LB")):
        lines = fig.figure.axes[0].get_lines()
        assert len(lines) == 3
        for k, line in enumerate(lines):      # each design's curve is its own central difference
            np.testing.assert_allclose(line.get_ydata(), (k + 1) * slope[name] * t, rtol=1e-12, atol=1e-12)
        assert name in fig.figure.axes[0].get_ylabel()
