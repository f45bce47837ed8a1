"""The report's plot of the tracked output against its reference (viz.plots.tracking_plot,
viz.case_plots.tracked_output_plot).

Known answer: the lift arm's scenario (pipelines/liftarm.toml) drives the height
reference r(t) = 0.2 sin(2 pi 0.2 t) m after its fade-in (one period, 5 s), and
the measurement height_error = payload_z - height_reference, so the measured
height deviation is the run's error plus r(t).
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from viz.errors import VizInputError
from viz.plots import tracking_plot


def _lines(fig):
    return [[(ln.get_label(), np.asarray(ln.get_xdata()), np.asarray(ln.get_ydata())) for ln in ax.get_lines()]
            for ax in fig.figure.axes]


def test_tracking_plot_draws_reference_measured_and_error():
    t = np.linspace(0.0, 2.0, 21)
    r = np.sin(t)
    fig = tracking_plot({"A": (t, r + 0.1, r), "B": (t, 2 * r, r)}, ylabel="z [m]", title="T")
    axes = _lines(fig)
    assert len(axes) == 2
    (lr, _, yr), (lm, _, ym), (le, _, ye) = axes[1]
    assert (lr, lm, le) == ("reference", "B: measured", "error")
    np.testing.assert_array_equal(yr, r)
    np.testing.assert_array_equal(ym, 2 * r)
    np.testing.assert_allclose(ye, r, atol=1e-15)
    assert fig.figure.axes[0].get_title() == "T" and fig.png()[:4] == b"\x89PNG"


@pytest.mark.parametrize("series, match", [
    ({}, "non-empty"),
    ({"A": (np.zeros(3), np.zeros(3))}, "must be"),
    ({"A": (np.zeros(3), np.zeros(4), np.zeros(3))}, "one length"),
])
def test_tracking_plot_bad_input(series, match):
    with pytest.raises(VizInputError, match=match):
        tracking_plot(series)


def test_tracked_output_plot_of_a_case_run(root):
    from irod_mb.cases.pipeline_spec import read_pipeline
    from irod_mb.multibody.mechanism import load_mechanism
    from viz.case_plots import tracked_output_plot

    spec = read_pipeline(root / "pipelines/liftarm.toml")
    mech = load_mechanism(spec.mechanism_path)
    t = np.linspace(0.0, 12.0, 601)
    err = {"nominal": 0.01 * np.cos(t), "irod": -0.02 * np.sin(3 * t)}
    result = SimpleNamespace(spec=spec, results={"designs": {"nominal": {}, "irod": {}}},
                             simulations={k: {"t": t, "tracked": e} for k, e in err.items()},
                             models={"nominal": SimpleNamespace(mech=mech)})
    fig = tracked_output_plot(result, {"nominal": "nominal H-inf", "irod": "IROD"})
    expected_r = np.where(t >= 5.0, 0.2 * np.sin(2 * math.pi * 0.2 * t), np.nan)
    for (key, label), lines in zip((("nominal", "nominal H-inf"), ("irod", "IROD")), _lines(fig)):
        (_, tr, yr), (lm, tm, ym), (_, _, ye) = lines
        assert lm == f"{label}: measured"
        np.testing.assert_array_equal(tr, t)
        after = t >= 5.0
        np.testing.assert_allclose(yr[after], expected_r[after], atol=1e-12)
        assert yr[0] == 0.0 and np.all(np.abs(yr[~after]) <= 0.2)
        np.testing.assert_allclose(ym, err[key] + yr, atol=1e-15)
        np.testing.assert_allclose(ye, err[key], atol=1e-15)
    assert "payload_z" in fig.figure.axes[0].get_ylabel()
