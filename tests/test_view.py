"""irod view: pose markers, side view and the CLI (no browser; see tests/test_view_browser.py).

Known answers on the lift arm (urdf/liftarm.urdf, planar x-z, joints about -y):
boom pivot O = (0, 0, 1.5) m, cylinder barrel pin A = (0.5, 0, 0.4) m, the
boom at the operating target 0.35 rad (counterclockwise in the side view), so
the cylinder pin B = O + LB (cos 0.35, 0, sin 0.35) and the payload sits
3.0 m along the boom; the cylinder (barrel at A, rod end at B) is |AB| long,
which is the rod joint's coordinate.
"""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

pin = pytest.importorskip("pinocchio")

from irod_mb.cli import main  # noqa: E402
from viz.side_view import _hull, pose_markers, side_view_plot, view_plane  # noqa: E402

TH = 0.35
O_PIVOT = np.array([0.0, 0.0, 1.5])
A_PIN = np.array([0.5, 0.0, 0.4])


def _along_boom(r):
    return O_PIVOT + r * np.array([math.cos(TH), 0.0, math.sin(TH)])


@pytest.fixture(scope="module")
def liftarm(root):
    from irod_mb.multibody.mechanism import load_mechanism
    from irod_mb.multibody.operating import find_operating_point

    mech = load_mechanism(root / "urdf/liftarm.toml")
    return mech, find_operating_point(mech)


def test_markers_of_the_lift_arm_at_its_operating_pose(liftarm):
    mech, op = liftarm
    m = {(k.kind, k.name): k.points for k in pose_markers(mech, op.q)}
    assert set(m) == {("revolute", "boom"), ("revolute", "cyl_barrel"), ("prismatic", "cyl_rod"),
                      ("loop", "B"), ("sensor", "payload_z"), ("sensor", "boom_angle"),
                      ("sensor", "cylinder_length"), ("actuator", "F_cyl")}
    np.testing.assert_allclose(m["revolute", "boom"][0], O_PIVOT, atol=1e-12)
    np.testing.assert_allclose(m["revolute", "cyl_barrel"][0], A_PIN, atol=1e-12)
    B = _along_boom(0.8)
    np.testing.assert_allclose(m["loop", "B"], [B, B], atol=1e-8)          # both anchors, loop closed
    np.testing.assert_allclose(m["sensor", "payload_z"][0], _along_boom(3.0), atol=1e-8)
    np.testing.assert_allclose(m["sensor", "boom_angle"][0], O_PIVOT, atol=1e-12)
    seg = m["actuator", "F_cyl"]                                             # barrel pin -> rod end
    np.testing.assert_allclose(seg, [A_PIN, B], atol=1e-8)
    assert math.isclose(np.linalg.norm(seg[1] - seg[0]), op.q[mech.joint_index("cyl_rod")], rel_tol=1e-9)


def test_loop_anchor_follows_the_design_parameter(root):
    from irod_mb.multibody.mechanism import load_mechanism
    from irod_mb.multibody.operating import find_operating_point

    mech = load_mechanism(root / "urdf/liftarm.toml")
    mech.set_parameter("LB", 1.2)
    op = find_operating_point(mech)
    (loop,) = [k for k in pose_markers(mech, op.q) if k.kind == "loop"]
    np.testing.assert_allclose(loop.points, [_along_boom(1.2)] * 2, atol=1e-8)


def test_loop_anchor_accessor_off_the_assembled_pose(liftarm):
    """Mechanism.loop_anchor_positions at a pose that does not close the loop: a (rod end) and b (LB on
    the boom) where the geometry puts them, and their difference is the loop's closure residual."""
    mech, op = liftarm
    assert mech.loop_anchor_frames() == {"B": ("B__a", "B__b")}
    q = np.array(op.q, dtype=float)
    th, phi, s = 0.2, 1.1, 1.3                      # boom angle, barrel angle, rod length: not assembled
    for joint, v in (("boom", th), ("cyl_barrel", phi), ("cyl_rod", s)):
        q[mech.joint_index(joint)] = v
    pts = mech.loop_anchor_positions(q)["B"]
    b = O_PIVOT + 0.8 * np.array([math.cos(th), 0.0, math.sin(th)])
    np.testing.assert_allclose(pts[1], b, atol=1e-12)
    # the rod end lies on the cylinder's line from A at distance s (its direction is the barrel's angle)
    assert math.isclose(np.linalg.norm(pts[0] - A_PIN), s, rel_tol=1e-12) and abs(pts[0][1]) < 1e-12
    assert np.linalg.norm(pts[0] - pts[1]) > 0.1
    np.testing.assert_allclose(mech.constraint_residual(q), (pts[0] - pts[1])[[0, 2]], atol=1e-12)


def test_side_view_projects_onto_the_x_z_plane(liftarm):
    mech, op = liftarm
    d, how = view_plane(mech.model, op.q, mech.spec.plane_rows)
    np.testing.assert_allclose(d, [0.0, -1.0, 0.0], atol=1e-12)
    assert "revolute axis" in how
    markers = pose_markers(mech, op.q)
    fig = side_view_plot(mech.model, mech.visual_model, op.q, markers, title="t")
    ax = fig.figure.axes[0]
    labels = {t.get_text(): np.asarray(t.xy) for t in ax.texts}
    assert set(labels) == {"boom", "cyl_barrel", "cyl_rod", "loop B", "sensor payload_z", "sensor boom_angle",
                           "sensor cylinder_length", "actuator F_cyl"}
    B = _along_boom(0.8)
    np.testing.assert_allclose(labels["loop B"], B[[0, 2]], atol=1e-8)      # (x, z)
    np.testing.assert_allclose(labels["sensor payload_z"], _along_boom(3.0)[[0, 2]], atol=1e-8)
    assert ax.get_xlabel() == "x [m]" and ax.get_ylabel() == "z [m]"
    # one filled outline per visual object, and the PNG renders
    assert len(ax.patches) == mech.visual_model.ngeoms
    assert fig.png()[:8] == b"\x89PNG\r\n\x1a\n"


def test_non_planar_falls_back_to_the_spec_plane_or_x_z():
    model = pin.buildSampleModelManipulator()
    q = pin.neutral(model)
    d, how = view_plane(model, q, (0, 1))                 # planar = "xy": a top view, x right, y up
    np.testing.assert_allclose(d, [0.0, 0.0, 1.0])
    assert "spec's planar plane" in how
    visual = pin.buildSampleGeometryModelManipulator(model)
    ax = side_view_plot(model, visual, q, [], direction=d).figure.axes[0]
    assert ax.get_xlabel() == "x [m]" and ax.get_ylabel() == "y [m]"
    d, how = view_plane(model, q, None)
    np.testing.assert_allclose(d, [0.0, -1.0, 0.0])
    assert "x-z plane" in how


def test_hull_known_answer():
    pts = np.array([[0, 0], [2, 0], [2, 1], [0, 1], [1, 0.5], [1, 0], [0.5, 0.9]], dtype=float)
    hull = _hull(pts)
    assert {tuple(p) for p in hull} == {(0, 0), (2, 0), (2, 1), (0, 1)}
    x, y = hull[:, 0], hull[:, 1]
    assert 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y) == pytest.approx(2.0)   # counterclockwise


# --------------------------------------------------------------------------- CLI


def _page_facts(path):
    doc = path.read_text()
    return {"generator": '<meta name="generator" content="irod view">' in doc,
            "img": re.search(r'id="irod-side-view"[^>]*src="data:image/png;base64,', doc) is not None,
            "scene": 'id="irod-scene"' in doc, "doc": doc}


@pytest.fixture(scope="module")
def default_page(root, tmp_path_factory):
    import os

    work = tmp_path_factory.mktemp("view")
    cwd = os.getcwd()
    os.chdir(work)
    try:
        rc = main(["view", str(root / "urdf/liftarm.toml"), "--set", "LB=1.2"])
    finally:
        os.chdir(cwd)
    return rc, work / "liftarm_view.html"


def test_view_writes_the_default_page(default_page):
    rc, page = default_page
    assert rc == 0 and page.is_file()
    facts = _page_facts(page)
    assert facts["generator"] and facts["img"] and facts["scene"]
    assert "LB = 1.2" in facts["doc"] and "F_cyl = " in facts["doc"] and "boom = 0.35" in facts["doc"]


def test_view_replaces_its_own_page_only(root, default_page, capsys):
    rc, page = default_page
    before = page.stat().st_mtime_ns
    user = page.parent / "notes.html"
    user.write_text("<p>my notes</p>")
    assert main(["view", str(root / "urdf/liftarm.toml"), "--out", str(user)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error:") and "not written by irod view" in err[0]
    assert user.read_text() == "<p>my notes</p>"
    assert main(["view", str(root / "urdf/liftarm.toml"), "--out", str(page)]) == 0   # its own page
    assert page.stat().st_mtime_ns >= before and _page_facts(page)["img"]
    assert main(["view", str(root / "urdf/liftarm.toml"), "--out", str(user), "--force"]) == 0
    assert _page_facts(user)["generator"]


@pytest.mark.parametrize("args, message", [
    (["urdf/liftarm.toml", "--set", "LB"], "--set expects NAME=VALUE"),
    (["urdf/liftarm.toml", "--set", "LX=1"], "unknown parameter 'LX'"),
    (["urdf/liftarm.toml", "--set", "LB=9"], "outside its bounds"),
    (["urdf/missing.toml"], "not found"),
    (["urdf/liftarm.toml", "--out", "{tmp}"], "is a directory"),
    (["urdf/liftarm.toml", "--out", "{tmp}/page.png"], "ending in .html"),
    (["urdf/liftarm.toml", "--out", "{tmp}/file.txt/page.html"], "is a file, not a directory"),
])
def test_view_bad_input_exit_2_one_line(root, tmp_path, capsys, args, message):
    (tmp_path / "file.txt").write_text("x")
    argv = ["view"] + [a.replace("{tmp}", str(tmp_path)) for a in args]
    argv[1] = str(root / argv[1])
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error:") and message in err[0], err
    assert not list(tmp_path.glob("*.html"))


# ------------------------------------------------------------ template and README


def test_boom_template_viewed_in_a_folder_of_ones_own(tmp_path, capsys):
    assert main(["init", "mylift", "--template", "boom", "--dir", str(tmp_path)]) == 0
    out = tmp_path / "mylift_view.html"
    assert main(["view", str(tmp_path / "urdf/mylift.toml"), "--out", str(out)]) == 0
    assert "mylift: wrote" in capsys.readouterr().out
    facts = _page_facts(out)
    assert facts["img"] and "F_cyl = " in facts["doc"] and "mylift: operating pose" in facts["doc"]


def test_readme_cylinder_pattern_matches_the_boom_template(root):
    """The README's excerpts are the template's own joints and spec tables (no drift)."""
    import tomllib
    import xml.etree.ElementTree as ET

    text = (root / "README.md").read_text()
    section = text.split("### The cylinder pattern (the `boom` template)", 1)[1].split("\n## ", 1)[0]
    xml_block = re.search(r"```xml\n(.*?)```", section, re.S).group(1)
    toml_block = re.search(r"```toml\n(.*?)```", section, re.S).group(1)
    shown = {j.get("name"): j for j in ET.fromstring(f"<robot>{xml_block}</robot>").iter("joint")}
    urdf = {j.get("name"): j for j in ET.parse(root / "urdf/liftarm.urdf").getroot().iter("joint")}
    assert set(shown) == {"cyl_barrel", "cyl_rod", "rod_end_mount"}
    for name, j in shown.items():
        ref = urdf[name]
        assert j.get("type") == ref.get("type")
        for tag in ("parent", "child"):
            assert j.find(tag).get("link") == ref.find(tag).get("link")
        for tag, attr in (("origin", "xyz"), ("axis", "xyz"), ("limit", "lower"), ("limit", "upper")):
            if j.find(tag) is not None:
                assert np.allclose(np.fromstring(j.find(tag).get(attr), sep=" "),
                                   np.fromstring(ref.find(tag).get(attr), sep=" ")), (name, tag)
    doc = tomllib.loads(toml_block)
    spec = tomllib.loads((root / "urdf/liftarm.toml").read_text())
    assert doc["loop"] == spec["loop"] and doc["actuator"] == spec["actuator"]
    assert doc["force"][0]["damping"] == spec["force"][0]["damping"]
    assert doc["operating_point"] == spec["operating_point"] and doc["linearize"] == spec["linearize"]
