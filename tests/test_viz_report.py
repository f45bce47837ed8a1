"""viz.report: tables, embedded figures, frequency responses (no browser)."""

from __future__ import annotations

import base64
import io
import math
import re

import numpy as np
import pytest

from viz import report as R
from viz.errors import VizInputError


def _images(doc: str) -> list[bytes]:
    return [base64.b64decode(b) for b in re.findall(r'src="data:image/png;base64,([^"]+)"', doc)]


# -------------------------------------------------------------------- tables


def test_nested_dict_table():
    t = R.Table({"nominal": {"gamma": 1.23456789, "LB [m]": 1.541, "ok": True},
                 "IROD": {"gamma": 0.5, "note": "<b>"}}, caption="Table 4.1", index_name="design")
    cols, rows = t.rows()
    assert cols == ["design", "gamma", "LB [m]", "ok", "note"]
    assert rows[1] == ["IROD", 0.5, None, None, "<b>"]
    h = t.to_html()
    assert "<caption>Table 4.1</caption>" in h
    assert '<td class="num">1.235</td>' in h  # 4 significant digits
    assert "<td>yes</td>" in h and "\u2014" in h
    assert "&lt;b&gt;" in h and "<b>" not in h
    assert "<th>nominal</th>" in h


def test_list_and_flat_tables_and_special_values():
    cols, rows = R.Table([{"a": 1, "b": float("nan")}, {"b": float("inf"), "c": np.float64(2.5)}]).rows()
    assert cols == ["a", "b", "c"] and rows[1] == [None, float("inf"), 2.5]
    h = R.Table([{"a": 1, "b": float("nan")}, {"b": -float("inf"), "c": np.int64(7)}]).to_html()
    assert "NaN" in h and "-inf" in h and '<td class="num">7</td>' in h
    cols, rows = R.Table({"gamma": 1.5, "time": 3}, float_format="{:.2f}").rows()
    assert cols == ["", "value"] and rows == [["gamma", 1.5], ["time", 3]]
    assert '<td class="num">1.50</td>' in R.Table({"gamma": 1.5}, float_format="{:.2f}").to_html()


def test_comparison_table_interleaves_ours_and_thesis():
    t = R.comparison_table({"nominal": {"gamma": 1.1, "RMS [m]": 0.02}, "IROD": {"gamma": 0.9}},
                           {"nominal": {"gamma": 1.3}, "robust": {"gamma": 1.2}},
                           caption="Table 4.1")
    cols, rows = t.rows()
    assert cols == ["design", "gamma (ours)", "gamma (thesis)", "RMS [m] (ours)",
                    "RMS [m] (thesis)"]
    assert rows == [["nominal", 1.1, 1.3, 0.02, None], ["IROD", 0.9, None, None, None],
                    ["robust", None, 1.2, None, None]]


@pytest.mark.parametrize("data, match", [
    ({"a": {"x": 1}, "b": 2}, "mixes nested"),
    ([{"a": 1}, 3], "list must hold dicts"),
    (3.0, "dict or a list"),
])
def test_bad_tables(data, match):
    with pytest.raises(VizInputError, match=match):
        R.Table(data).rows()


# -------------------------------------------------------- frequency response


def test_frequency_response_first_order_known_answer():
    # G(s) = 2 / (s + 1): |G(j1)| = 2/sqrt(2), phase -45 deg; G(0) = 2
    sys = (np.array([[-1.0]]), np.array([[1.0]]), np.array([[2.0]]), np.array([[0.0]]))
    G = R.frequency_response(sys, [1e-9, 1.0, 1e6])
    assert G.shape == (3, 1, 1)
    assert abs(G[0, 0, 0] - 2.0) < 1e-8
    assert math.isclose(abs(G[1, 0, 0]), math.sqrt(2.0), rel_tol=1e-12)
    assert math.isclose(math.degrees(np.angle(G[1, 0, 0])), -45.0, rel_tol=1e-12)
    assert abs(G[2, 0, 0]) < 3e-6


def test_frequency_response_matches_python_control():
    control = pytest.importorskip("control")
    rng = np.random.default_rng(3)
    A = rng.standard_normal((4, 4)) - 3 * np.eye(4)
    B, C, D = rng.standard_normal((4, 2)), rng.standard_normal((3, 4)), rng.standard_normal((3, 2))
    sys = control.ss(A, B, C, D)
    w = np.logspace(-2, 2, 17)
    ours = R.frequency_response(sys, w)
    resp = control.frequency_response(sys, w)
    theirs = np.moveaxis(resp.magnitude * np.exp(1j * resp.phase), -1, 0)
    np.testing.assert_allclose(ours, theirs, rtol=1e-10, atol=1e-12)
    # a transfer function is converted; a static gain works
    tf = control.tf([1.0, 3.0], [1.0, 2.0, 5.0])
    g = R.frequency_response(tf, [2.0])[0, 0, 0]
    assert abs(g - (2j + 3) / ((2j) ** 2 + 2 * 2j + 5)) < 1e-12
    np.testing.assert_allclose(R.frequency_response(control.ss([], [], [], [[4.0]]), [1.0]), [[[4.0]]])


def test_bode_plot_siso_and_mimo_axes():
    control = pytest.importorskip("control")
    P = control.ss(control.tf([1.0], [1.0, 0.4, 1.0]))
    M = control.ss(np.diag([-1.0, -2.0]), np.eye(2), np.eye(2), np.zeros((2, 2)))
    f = R.bode_plot({"loop": P, "mimo": M}, title="loops")
    ax_mag, ax_ph = f.figure.axes
    assert len(ax_mag.lines) == 1 + 2 and len(ax_ph.lines) == 1
    # the SISO magnitude line is 20 log10 |G|: peak near w = 1 of 1/0.4 = 7.96 dB
    w, mag = ax_mag.lines[0].get_data()
    i = int(np.argmin(abs(w - 1.0)))
    assert abs(mag[i] - 20 * math.log10(1 / 0.4)) < 0.05
    (only,) = R.bode_plot({"mimo": M}).figure.axes
    assert len(only.lines) == 2
    with pytest.raises(VizInputError, match="non-empty"):
        R.bode_plot({})
    with pytest.raises(VizInputError, match="inconsistent"):
        R.bode_plot({"x": (np.eye(2), np.ones((3, 1)), np.ones((1, 2)), np.zeros((1, 1)))})


# -------------------------------------------------------------------- report


def _sections():
    t = np.linspace(0.0, 5.0, 101)
    return [
        R.Section("Designs", [R.Table({"nominal": {"gamma": 1.2}, "IROD": {"gamma": 1.1}},
                                      index_name="design"),
                              "First paragraph.\n\nSecond & last."]),
        R.Section("Responses", [
            R.time_plot(t, {"nominal": np.sin(t), "IROD": (t, 0.5 * np.sin(t))},
                        ylabel="e [m]", reference=(t, 0 * t), caption="Tracking error"),
            R.sensitivity_plot(t, {"IROD": np.cos(t)}, output="h", parameter="LB", unit="m/m"),
            R.gamma_plot([1.0, 1.5, 2.0], [1.3, 1.2, 1.25], lower=[1.2, 1.1, 1.2],
                         marks={"IROD": (1.5, 1.2)}, xlabel="LB [m]"),
        ]),
    ]


def test_write_report_embeds_all_figures(tmp_path):
    from PIL import Image

    out = R.write_report(tmp_path / "sub" / "report.html", "Harvester <run>", _sections(),
                         intro="Intro.")
    doc = out.read_text(encoding="utf-8")
    assert doc.startswith("<!DOCTYPE html>") and "<title>Harvester &lt;run&gt;</title>" in doc
    pngs = _images(doc)
    assert len(pngs) == 3
    for png in pngs:
        with Image.open(io.BytesIO(png)) as im:
            assert im.format == "PNG" and im.size[0] > 300 and im.size[1] > 150
    assert "<figcaption>Tracking error</figcaption>" in doc
    assert "<p>Second &amp; last.</p>" in doc
    assert '<a href="#s1">Responses</a>' in doc
    assert "data-images-ok" in doc
    assert not re.search(r'(src|href)="(https?:)?//', doc)  # nothing fetched from elsewhere
    assert sorted(p.name for p in out.parent.iterdir()) == ["report.html"]


def test_write_report_into_directory_and_from_mapping(tmp_path):
    out = R.write_report(tmp_path, "t", {"Only": ["text"]})
    assert out == tmp_path / "report.html" and "<h2>Only</h2>" in out.read_text()
    assert "<nav>" not in out.read_text()  # no table of contents for one section


def test_figure_accepts_png_bytes_and_rejects_other():
    from matplotlib.figure import Figure

    fig = Figure(figsize=(2, 2))
    fig.subplots().plot([0, 1], [1, 0])
    png = R.Figure(fig).png()
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    assert R.Figure(png, "raw").to_html().count("<img") == 1
    with pytest.raises(VizInputError, match="not a PNG"):
        R.Figure(b"GIF89a").png()
    with pytest.raises(VizInputError, match="matplotlib Figure or PNG"):
        R.Figure(3).png()


def test_bad_items_write_nothing(tmp_path):
    with pytest.raises(VizInputError, match="not a str, Table, Figure"):
        R.write_report(tmp_path / "r.html", "t", [R.Section("S", [object()])])
    with pytest.raises(VizInputError, match="Section objects"):
        R.write_report(tmp_path / "r.html", "t", ["not a section"])
    with pytest.raises(VizInputError, match="has \\(2,\\) values for \\(3,\\) times"):
        R.time_plot([0, 1, 2], {"a": [0, 1]})
    with pytest.raises(VizInputError, match="must match"):
        R.gamma_plot([1, 2], [1, 2, 3])
    assert list(tmp_path.iterdir()) == []
