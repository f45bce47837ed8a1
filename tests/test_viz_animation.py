"""viz.animation: the recorded meshcat scene, checked without a browser.

Known answers: the planar two-link arm of tests/data/two_link_xz.urdf has
shoulder at (0, 0, 0.5) m, boom 1.2 m, arm 0.8 m, joints about +y, so the
sphere at the arm's end sits at
    x = 1.2 cos a + 0.8 cos(a + b),  z = 0.5 - 1.2 sin a - 0.8 sin(a + b).
The animation tracks must reproduce that (independent of Pinocchio).
"""

from __future__ import annotations

import base64
import json
import math
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pin = pytest.importorskip("pinocchio")
umsgpack = pytest.importorskip("umsgpack")

from viz.animation import build_animation_html, write_animation  # noqa: E402
from viz.errors import VizInputError  # noqa: E402

URDF = "tests/data/two_link_xz.urdf"


@pytest.fixture(scope="module")
def arm(root):
    model, _, visual = pin.buildModelsFromUrdf(str(root / URDF))
    return model, visual


def _payload(doc: str):
    m = re.search(r'<script id="irod-scene" type="application/json">(.*?)</script>', doc, re.S)
    assert m is not None
    payload = json.loads(m.group(1).replace("<\\/", "</"))
    cmds = [umsgpack.unpackb(base64.b64decode(c)) for c in payload["commands"]]
    return payload["meta"], cmds


def _track(clip, name):
    """(times [frames], values (n_keys, k)) of a track, decoded from float32."""
    tr = next(t for t in clip["tracks"] if t["name"] == name)
    assert tr["times"].type == 0x17 and tr["values"].type == 0x17  # Float32Array
    times = np.frombuffer(tr["times"].data, dtype="<f4").astype(float)
    values = np.frombuffer(tr["values"].data, dtype="<f4").astype(float)
    return times, values.reshape(times.shape[0], -1)


def _tip(a, b):
    return np.array([1.2 * math.cos(a) + 0.8 * math.cos(a + b), 0.0,
                     0.5 - 1.2 * math.sin(a) - 0.8 * math.sin(a + b)])


def _traj(n=201, T=2.0):
    t = np.linspace(0.0, T, n)
    Q = np.c_[0.7 * np.sin(np.pi * t), 0.9 * np.cos(np.pi * t)]
    return t, Q


def test_tracks_match_closed_form_kinematics(arm):
    model, visual = arm
    t, Q = _traj()
    doc, info = build_animation_html(model, visual, {"nominal": (t, Q)}, fps=25.0)
    meta, cmds = _payload(doc)
    assert info.n_frames == 51 and math.isclose(info.fps, 25.0) and info.duration == 2.0
    (anim,) = [c for c in cmds if c["type"] == "set_animation"]
    clips = {a["path"]: a["clip"] for a in anim["animations"]}
    clip = clips["/meshcat/designs/nominal/visuals/arm_1"]
    assert math.isclose(clip["fps"], 25.0)
    times, pos = _track(clip, ".position")
    assert times.tolist() == list(range(51)) and pos.shape == (51, 3)
    for k in (0, 7, 30, 50):
        tk = k / 25.0
        a, b = 0.7 * math.sin(math.pi * tk), 0.9 * math.cos(math.pi * tk)
        # Q is sampled every 0.01 s, frames every 0.04 s: grid points are samples.
        np.testing.assert_allclose(pos[k], _tip(a, b), atol=3e-7)  # float32
    # the arm cylinder's orientation: rotation about y by (a + b) composed with
    # the URDF's rpy (0, pi/2, 0): a quaternion about y of angle a + b + pi/2
    _, quat = _track(clips["/meshcat/designs/nominal/visuals/arm_0"], ".quaternion")
    for k in (0, 13, 50):
        tk = k / 25.0
        ang = 0.7 * math.sin(math.pi * tk) + 0.9 * math.cos(math.pi * tk) + math.pi / 2
        expected = np.array([0.0, math.sin(ang / 2), 0.0, math.cos(ang / 2)])
        got = quat[k]
        assert min(np.abs(got - expected).max(), np.abs(got + expected).max()) < 1e-7
    # looping, playing animation; camera and labels present
    assert anim["options"] == {"play": True, "repetitions": math.inf}
    paths = [c.get("path") for c in cmds]
    assert "/meshcat/designs/nominal/label_anchor" in paths
    assert "/Cameras/default/rotated/<object>" in paths
    assert meta["labels"] == ["nominal"] and meta["geoms"] == [[g.name for g in visual.geometryObjects]]


def test_every_geometry_drawn_once_per_design(arm):
    model, visual = arm
    t, Q = _traj(21)
    doc, info = build_animation_html(model, visual, {"nominal": (t, Q), "IROD": (t, -Q)})
    _, cmds = _payload(doc)
    objs = sorted(c["path"] for c in cmds if c["type"] == "set_object" and c["path"].startswith("/meshcat/"))
    expected = sorted(f"/meshcat/designs/{d}/visuals/{g.name}"
                      for d in ("nominal", "IROD") for g in visual.geometryObjects)
    assert objs == expected
    types = {c["object"]["geometries"][0]["type"] for c in cmds
             if c["type"] == "set_object" and c["path"].startswith("/meshcat/")}
    assert types == {"BoxGeometry", "CylinderGeometry", "SphereGeometry"}


def test_side_by_side_offsets_do_not_overlap(arm):
    model, visual = arm
    t, Q = _traj(41)
    doc, info = build_animation_html(model, visual, {"a": (t, Q), "b": (t, Q), "c": (t, -Q)})
    _, cmds = _payload(doc)
    roots = {c["path"]: np.array(c["matrix"]).reshape(4, 4).T[:3, 3]
             for c in cmds if c["type"] == "set_transform" and c["path"].count("/") == 3}
    off = np.array([roots[f"/meshcat/designs/{s}"] for s in "abc"])
    np.testing.assert_allclose(off, info.offsets)
    assert np.all(off[:, 1:] == 0.0)
    (anim,) = [c for c in cmds if c["type"] == "set_animation"]
    xs = {}
    for a in anim["animations"]:
        design = a["path"].split("/")[3]
        x = _track(a["clip"], ".position")[1][:, 0] + roots[f"/meshcat/designs/{design}"][0]
        lo, hi = xs.get(design, (np.inf, -np.inf))
        xs[design] = (min(lo, x.min()), max(hi, x.max()))
    # geometry origins of neighbours stay apart by more than the largest
    # half-widths of two bodies (0.3 m box + 0.15 m sphere, twice)
    assert xs["a"][1] + 0.9 < xs["b"][0]
    assert xs["b"][1] + 0.9 < xs["c"][0]


def test_explicit_offsets_colors_and_static_pose(arm):
    model, visual = arm
    q = np.array([0.3, -0.2])
    doc, info = build_animation_html(
        model, visual, {"pose": (np.array([0.0]), q[None, :])},
        offsets=[[1.0, 2.0, 3.0]], colors={"pose": (0.0, 1.0, 0.0, 0.5)},
    )
    _, cmds = _payload(doc)
    assert not any(c["type"] == "set_animation" for c in cmds)
    assert info.duration == 0.0 and info.n_frames == 1
    (root_tf,) = [c for c in cmds if c["type"] == "set_transform" and c["path"] == "/meshcat/designs/pose"]
    np.testing.assert_allclose(np.array(root_tf["matrix"]).reshape(4, 4).T[:3, 3], [1, 2, 3])
    tip = [c for c in cmds if c["type"] == "set_transform"
           and c["path"] == "/meshcat/designs/pose/visuals/arm_1"][-1]  # the last one wins
    np.testing.assert_allclose(np.array(tip["matrix"]).reshape(4, 4).T[:3, 3], _tip(*q), atol=1e-12)
    mats = [c["object"]["materials"][0] for c in cmds
            if c["type"] == "set_object" and c["path"].startswith("/meshcat/")]
    assert all(m["color"] == 0x00FF00 and m["transparent"] and m["opacity"] == 0.5 for m in mats)


def test_different_spans_share_one_clock_and_hold_end_pose(arm):
    model, visual = arm
    t1 = np.linspace(0.0, 1.0, 11)
    t2 = np.linspace(0.5, 2.0, 16)
    Q1 = np.c_[t1, 0 * t1]
    Q2 = np.c_[-t2, 0 * t2]
    doc, info = build_animation_html(model, visual, {"short": (t1, Q1), "late": (t2, Q2)}, fps=10)
    assert info.t0 == 0.0 and info.duration == 2.0 and info.n_frames == 21
    _, cmds = _payload(doc)
    (anim,) = [c for c in cmds if c["type"] == "set_animation"]
    clips = {a["path"]: a["clip"] for a in anim["animations"]}

    def tip_keys(d):
        return _track(clips[f"/meshcat/designs/{d}/visuals/arm_1"], ".position")[1]

    s, l8 = tip_keys("short"), tip_keys("late")
    assert s.shape == l8.shape == (21, 3)
    np.testing.assert_allclose(s[15], _tip(1.0, 0.0), atol=3e-7)  # held after t = 1 s
    np.testing.assert_allclose(l8[2], _tip(-0.5, 0.0), atol=3e-7)  # held before t = 0.5 s
    np.testing.assert_allclose(s[5], _tip(0.5, 0.0), atol=3e-7)
    # linear q(t) sampled off-grid is interpolated exactly (up to float32)
    np.testing.assert_allclose(l8[13], _tip(-1.3, 0.0), atol=3e-7)


def test_per_trajectory_models(arm, root, tmp_path):
    """A design with another mechanism parameter (boom 1.5 m, extra visual)."""
    model, visual = arm
    urdf = (root / URDF).read_text()
    urdf = urdf.replace('<origin xyz="1.2 0 0" rpy="0 0 0"/>\n    <axis', '<origin xyz="1.5 0 0" rpy="0 0 0"/>\n    <axis')
    urdf = urdf.replace("</robot>", '<link name="tag"><visual><geometry><sphere radius="0.05"/>'
                        '</geometry></visual></link><joint name="tag_j" type="fixed">'
                        '<parent link="arm"/><child link="tag"/><origin xyz="0.4 0 0.1"/></joint>'
                        "</robot>")
    path = tmp_path / "long.urdf"
    path.write_text(urdf)
    m2, _, v2 = pin.buildModelsFromUrdf(str(path))
    assert v2.ngeoms == visual.ngeoms + 1
    t, Q = _traj(11)
    doc, _ = build_animation_html(model, visual, {"nominal": (t, Q), "IROD": (t, Q)},
                                  models={"IROD": (m2, v2)}, fps=5)
    meta, cmds = _payload(doc)
    assert [len(g) for g in meta["geoms"]] == [5, 6]
    (anim,) = [c for c in cmds if c["type"] == "set_animation"]
    clips = {a["path"]: a["clip"] for a in anim["animations"]}
    nom = _track(clips["/meshcat/designs/nominal/visuals/arm_1"], ".position")[1]
    lng = _track(clips["/meshcat/designs/IROD/visuals/arm_1"], ".position")[1]
    for k in (0, 4, 10):
        a, b = Q[k]
        np.testing.assert_allclose(nom[k], _tip(a, b), atol=3e-7)
        c = math.cos(a)
        np.testing.assert_allclose(lng[k], _tip(a, b) + [0.3 * c, 0, -0.3 * math.sin(a)], atol=3e-7)
    assert "/meshcat/designs/IROD/visuals/tag_0" in clips
    with pytest.raises(VizInputError, match="models names unknown"):
        build_animation_html(model, visual, {"a": (t, Q)}, models={"b": (m2, v2)})
    with pytest.raises(VizInputError, match="pair"):
        build_animation_html(model, visual, {"a": (t, Q)}, models={"a": m2})


def test_max_frames_caps_the_key_count(arm):
    model, visual = arm
    t, Q = _traj(2001, T=100.0)
    _, info = build_animation_html(model, visual, {"x": (t, Q)}, fps=30, max_frames=101)
    assert info.n_frames == 101 and math.isclose(info.fps, 1.0)


def test_write_animation_file(arm, tmp_path):
    model, visual = arm
    t, Q = _traj(51)
    out = tmp_path / "sub" / "animation.html"
    info = write_animation(out, model, visual, {"nominal </script>": (t, Q), "IROD": (t, -Q)},
                           title="Two <designs>", caption="left & right")
    doc = out.read_text(encoding="utf-8")
    assert info.path == out and info.n_bytes == len(doc.encode("utf-8"))
    assert "<title>Two &lt;designs&gt;</title>" in doc and "left &amp; right" in doc
    assert "MeshCat" in doc and "irodAnimation" in doc
    # no network, no server: nothing fetched from elsewhere
    assert "ws://" not in doc.split("irod-scene")[1]
    assert not re.search(r'<script[^>]+src=', doc)
    assert doc.count("</script>") == 3  # bundle, payload, bootstrap; label escaped
    meta, _ = _payload(doc)
    assert meta["labels"] == ["nominal </script>", "IROD"]
    assert meta["slugs"] == ["nominal_script", "IROD"]
    assert [p.name for p in out.parent.iterdir()] == ["animation.html"]


def test_mesh_visuals_from_example_robot_data():
    """STL visuals (example-robot-data's double pendulum) are embedded, none skipped."""
    share = Path(pin.__file__).resolve()
    while share.name != "cmeel.prefix" and share != share.parent:
        share = share.parent
    urdf = share / "share/example-robot-data/robots/double_pendulum_description/urdf/double_pendulum.urdf"
    if not urdf.is_file():
        pytest.skip(f"example-robot-data URDF not found at {urdf}")
    model, _, visual = pin.buildModelsFromUrdf(str(urdf), str(share / "share"))
    t = np.linspace(0, 1, 5)
    Q = np.c_[t, -t]
    with _no_warning():
        doc, info = build_animation_html(model, visual, {"dp": (t, Q)})
    _, cmds = _payload(doc)
    objs = [c for c in cmds if c["type"] == "set_object" and c["path"].startswith("/meshcat/")]
    assert len(objs) == visual.ngeoms == 3
    assert all(o["object"]["geometries"][0]["type"] == "_meshfile"
               and o["object"]["geometries"][0]["format"] == "stl" for o in objs)


class _no_warning:
    def __enter__(self):
        import warnings

        self._c = warnings.catch_warnings(record=True)
        self.caught = self._c.__enter__()
        warnings.simplefilter("always")

    def __exit__(self, *exc):
        self._c.__exit__(*exc)
        msgs = [str(w.message) for w in self.caught if "not drawn" in str(w.message)]
        assert not msgs, msgs


@pytest.mark.parametrize(
    "traj, kw, match",
    [
        ({}, {}, "non-empty mapping"),
        ({"a": (np.arange(3.0), np.zeros((3, 3)))}, {}, r"expected \(3, 2\)"),
        ({"a": (np.array([0.0, 1.0, 1.0]), np.zeros((3, 2)))}, {}, "increase strictly"),
        ({"a": (np.arange(3.0), np.array([[0, 0], [np.nan, 0], [0, 0]]))}, {}, "non-finite"),
        ({"a": (np.arange(3.0), np.zeros((3, 2)))}, {"offsets": [[0, 0]]}, "offsets has shape"),
        ({"a": (np.arange(3.0), np.zeros((3, 2)))}, {"fps": 0}, "fps must be"),
        ({"a": (np.arange(3.0), np.zeros((3, 2)))}, {"colors": {"a": (1, 0, 0)}}, "RGBA"),
        ({"a": (np.arange(3.0), np.zeros((3, 2)))}, {"colors": {"b": (1, 0, 0, 1)}}, "unknown"),
        ({"a": np.zeros((3, 2))}, {}, "pair"),
        ({"": (np.arange(3.0), np.zeros((3, 2)))}, {}, "non-empty string"),
    ],
)
def test_bad_input_raises_clear_error(arm, traj, kw, match):
    model, visual = arm
    with pytest.raises(VizInputError, match=match):
        build_animation_html(model, visual, traj, **kw)


def test_bad_models(arm):
    model, visual = arm
    t, Q = _traj(5)
    with pytest.raises(VizInputError, match="trajectory 'a': model must be a pinocchio.Model"):
        build_animation_html(visual, visual, {"a": (t, Q)})
    with pytest.raises(VizInputError, match="GeometryModel"):
        build_animation_html(model, model, {"a": (t, Q)})
    with pytest.raises(VizInputError, match="no geometry"):
        build_animation_html(model, pin.GeometryModel(), {"a": (t, Q)})


def test_failed_write_leaves_no_file(arm, tmp_path):
    model, visual = arm
    out = tmp_path / "animation.html"
    with pytest.raises(VizInputError):
        write_animation(out, model, visual, {"a": (np.arange(2.0), np.zeros((2, 5)))})
    assert not out.exists() and list(tmp_path.iterdir()) == []


def test_import_viz_is_light(root):
    code = ("import sys, viz, viz.animation, viz.report, viz.browser, viz.errors; "
            "bad = [m for m in ('meshcat', 'matplotlib', 'zmq') if m in sys.modules]; "
            "print(bad); sys.exit(1 if bad else 0)")
    r = subprocess.run([sys.executable, "-c", code], cwd=root, capture_output=True, text=True,
                       env={"PYTHONPATH": str(root), "PATH": "/usr/bin:/bin"})
    assert r.returncode == 0, r.stdout + r.stderr


# ------------------------------------------------------------- side-view camera


def _camera_commands(meta, cmds):
    """(camera offset from the target in the world frame, z up [m], orthographic camera objects, target)."""
    cam = {c["property"]: c["value"] for c in cmds
           if c["type"] == "set_property" and c["path"] == "/Cameras/default/rotated/<object>"}
    ortho = [c["object"]["object"] for c in cmds
             if c["type"] == "set_object" and c["path"] == "/Cameras/default/rotated"]
    # meshcat's "rotated" frame (y up) back to the world (z up): (X, Z, -Y) -> (X, Y, Z)
    world = lambda p: np.array([p[0], -p[2], p[1]])  # noqa: E731
    target = world(meta["camera_target"])
    return world(cam["position"]) - target, ortho, target


def test_planar_arm_gets_an_orthographic_side_view(arm):
    """Joints about y: the camera looks along +y from -y, orthographic, and frames every pose."""
    model, visual = arm
    t, Q = _traj(41)
    doc, info = build_animation_html(model, visual, {"a": (t, Q), "b": (t, -Q)})
    meta, cmds = _payload(doc)
    assert info.camera == meta["camera"] == "side"
    np.testing.assert_allclose(info.view_direction, [0.0, -1.0, 0.0], atol=1e-12)
    offset, ortho, target = _camera_commands(meta, cmds)
    assert len(ortho) == 1 and ortho[0]["type"] == "OrthographicCamera"
    assert np.linalg.norm(np.cross(offset, [0.0, -1.0, 0.0])) < 1e-9 and offset[1] < 0
    # every geometry origin of both designs lies inside the view (x right, z up)
    (anim,) = [c for c in cmds if c["type"] == "set_animation"]
    roots = {c["path"]: np.array(c["matrix"]).reshape(4, 4).T[:3, 3]
             for c in cmds if c["type"] == "set_transform" and c["path"].count("/") == 3}
    hw, hh = meta["ortho"]["half_width"], meta["ortho"]["half_height"]
    for a in anim["animations"]:
        p = _track(a["clip"], ".position")[1] + roots["/".join(a["path"].split("/")[:4])]
        assert np.all(np.abs(p[:, 0] - target[0]) < hw) and np.all(np.abs(p[:, 2] - target[2]) < hh)
    assert ortho[0]["left"] == -hw and ortho[0]["top"] == hh


def test_non_planar_machine_keeps_the_perspective_camera():
    from viz._scene import _VIEW_DIRECTION, plane_normal

    model = pin.buildSampleModelManipulator()          # revolute axes x, y and z
    visual = pin.buildSampleGeometryModelManipulator(model)
    assert plane_normal(model, pin.neutral(model)) is None
    t = np.linspace(0.0, 1.0, 3)
    Q = np.tile(pin.neutral(model), (3, 1))
    doc, info = build_animation_html(model, visual, {"m": (t, Q)})
    meta, cmds = _payload(doc)
    assert info.camera == "perspective" and "ortho" not in meta
    offset, ortho, _ = _camera_commands(meta, cmds)
    assert ortho == []
    np.testing.assert_allclose(offset / np.linalg.norm(offset), _VIEW_DIRECTION / np.linalg.norm(_VIEW_DIRECTION))
    with pytest.raises(VizInputError, match="camera='side' needs a planar machine"):
        build_animation_html(model, visual, {"m": (t, Q)}, camera="side")
    with pytest.raises(VizInputError, match="camera must be"):
        build_animation_html(model, visual, {"m": (t, Q)}, camera="top")


def test_perspective_camera_on_request(arm):
    model, visual = arm
    t, Q = _traj(11)
    _, info = build_animation_html(model, visual, {"a": (t, Q)}, camera="perspective")
    assert info.camera == "perspective"


@pytest.mark.parametrize("machine", ["harvester", "excavator"])
def test_case_machines_viewed_square_to_their_plane(root, machine):
    """The shipped machines (planar = "xz", every revolute joint about y) get the side view along -y."""
    from irod_mb.multibody.mechanism import load_mechanism
    from irod_mb.multibody.operating import find_operating_point
    from viz._scene import plane_normal

    mech = load_mechanism(root / "urdf" / f"{machine}.toml")
    q = find_operating_point(mech).q
    # independent check: every revolute axis in the URDF is +-y, every prismatic axis has no y part
    data = mech.model.createData()
    pin.forwardKinematics(mech.model, data, q)
    for jid in range(1, mech.model.njoints):
        sub = mech.model.joints[jid].shortname()
        R = data.oMi[jid].rotation
        local = {"RY": [0, 1, 0], "PX": [1, 0, 0], "PZ": [0, 0, 1]}
        key = next((k for k in local if sub.endswith(k)), None)
        if key is None:   # unaligned joints: the axis is a model attribute
            axis = np.asarray(mech.model.joints[jid].extract().axis)
        else:
            axis = np.array(local[key], dtype=float)
        w = R @ axis
        if sub.startswith("JointModelR"):
            assert abs(abs(w[1]) - 1.0) < 1e-9, (mech.model.names[jid], w)
        else:
            assert abs(w[1]) < 1e-9, (mech.model.names[jid], w)
    np.testing.assert_allclose(plane_normal(mech.model, q), [0.0, -1.0, 0.0], atol=1e-9)
    doc, info = build_animation_html(mech.model, mech.visual_model, {"pose": ([0.0], q[None, :])})
    meta, cmds = _payload(doc)
    offset, ortho, _ = _camera_commands(meta, cmds)
    assert info.camera == "side" and len(ortho) == 1
    assert np.linalg.norm(np.cross(offset / np.linalg.norm(offset), [0.0, -1.0, 0.0])) < 1e-9
