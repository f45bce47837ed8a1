"""Headless Chromium: the animation and the report load and render.

Browser tests (marked ``browser``) skip only when no Chromium is installed
(``sh viz/install_browser.sh`` installs Debian's chromium). They check that

* the animation scene is drawn: the centre of a frame differs from the same
  page with the machines hidden (``#nodesigns``) on a sizeable area;
* two frames at different simulation times differ;
* the animation plays on its own (the page clock advances);
* the poses three.js evaluates in the browser equal Pinocchio's kinematics;
* the report's embedded images all decode and the page is not blank.
"""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from viz import browser as B
from viz.errors import BrowserNotFoundError, VizInputError

CHROMIUM = B.find_chromium()
needs_chromium = pytest.mark.skipif(
    CHROMIUM is None,
    reason="Chromium not installed (/usr/bin/chromium missing): run `sh viz/install_browser.sh`",
)
SIZE = (800, 600)
FPS = 20.0


def _traj():
    t = np.linspace(0.0, 4.0, 401)
    Q = np.c_[0.8 * np.sin(0.5 * np.pi * t), 1.2 * np.sin(np.pi * t)]
    return t, Q


@pytest.fixture(scope="module")
def arm(root):
    pin = pytest.importorskip("pinocchio")
    model, _, visual = pin.buildModelsFromUrdf(str(root / "tests/data/two_link_xz.urdf"))
    return model, visual


@pytest.fixture(scope="module")
def animation(arm, tmp_path_factory):
    from viz.animation import write_animation

    model, visual = arm
    t, Q = _traj()
    out = tmp_path_factory.mktemp("anim") / "animation.html"
    info = write_animation(out, model, visual, {"nominal": (t, Q), "IROD": (t, 0.5 * Q)},
                           fps=FPS, title="browser test")
    return out, info


# ----------------------------------------------------------- image helpers


def test_image_helpers_on_synthetic_images():
    img = np.zeros((100, 200, 3), np.uint8)
    img[:] = (10, 20, 30)
    assert B.is_blank(img)
    other = img.copy()
    other[40:60, 90:110] = (250, 0, 0)  # 400 of 20000 px = 2 %
    assert not B.is_blank(other)
    assert math.isclose(B.changed_fraction(img, other), 0.02)
    assert math.isclose(B.changed_fraction(B.center_region(img), B.center_region(other)), 0.08)
    assert B.center_region(img, 0.5).shape == (50, 100, 3)
    assert B.changed_fraction(img, img + 5) == 0.0  # below tolerance
    with pytest.raises(VizInputError, match="differ in shape"):
        B.changed_fraction(img, img[:50])


def test_missing_file_and_missing_browser(tmp_path, monkeypatch):
    with pytest.raises(VizInputError, match="no such HTML file"):
        B.screenshot(tmp_path / "nope.html", tmp_path / "x.png")
    page = tmp_path / "p.html"
    page.write_text("<p>x</p>")
    monkeypatch.setenv("IROD_CHROMIUM", str(tmp_path / "no-chromium"))
    monkeypatch.setattr(B, "_CANDIDATES", ())
    with pytest.raises(BrowserNotFoundError, match="install_browser.sh"):
        B.screenshot(page, tmp_path / "x.png")


# ----------------------------------------------------------------- browser


@pytest.mark.browser
@needs_chromium
def test_animation_scene_drawn_and_frames_differ(animation, tmp_path):
    html, info = animation
    t1, t2 = 0.5, 1.5
    f1, f2 = B.animation_frames(html, [t1, t2], tmp_path, size=SIZE)
    empty = B.screenshot(html, tmp_path / "empty.png", wait_ms=1500, size=SIZE,
                         fragment="t=0.5&nodesigns")
    a, b, e = (B.load_image(p) for p in (f1, f2, empty))
    assert a.shape == (SIZE[1], SIZE[0], 3)
    assert not B.is_blank(a) and not B.is_blank(e)
    drawn = B.changed_fraction(B.center_region(a), B.center_region(e))
    moved = B.changed_fraction(B.center_region(a), B.center_region(b))
    print(f"scene pixels in centre: {drawn:.3f}; changed between t={t1} and t={t2}: {moved:.3f}")
    assert drawn > 0.03, "the machines are not drawn in the centre of the view"
    assert moved > 0.005, "two animation frames at different times look the same"
    # the same time twice gives the same picture (frames are deterministic)
    again = B.load_image(B.screenshot(html, tmp_path / "again.png", wait_ms=1500, size=SIZE,
                                      fragment=f"t={t1}"))
    assert B.changed_fraction(a, again) < 0.002


@pytest.mark.browser
@needs_chromium
def test_animation_plays_by_itself(animation):
    html, info = animation
    dom = B.dump_dom(html, wait_ms=2500, size=SIZE)
    m = re.search(r'id="irod-clock" data-t="([^"]+)">([^<]*)<', dom)
    assert m is not None, "page clock missing"
    t = float(m.group(1))
    print(f"animation clock after 2.5 s of virtual time: {t:.3f} s ({m.group(2)!r})")
    assert 0.05 < t <= info.duration and "paused" not in m.group(2)
    assert 'data-irod-ready="1"' in dom


@pytest.mark.browser
@needs_chromium
def test_browser_poses_equal_pinocchio_kinematics(animation, arm):
    import pinocchio as pin

    model, visual = arm
    html, info = animation
    t_all, Q = _traj()
    data, gdata = model.createData(), visual.createData()
    for t, tol in ((1.25, 1e-5), (2.0 + 0.5 / FPS, 5e-3)):  # on a key (float32); between keys
        probe = B.animation_probe(html, t)
        assert abs(probe["t"] - t) < 1e-9
        q = np.array([0.8 * math.sin(0.5 * math.pi * t), 1.2 * math.sin(math.pi * t)])
        worst = 0.0
        for i, (label, scale) in enumerate((("nominal", 1.0), ("IROD", 0.5))):
            pin.forwardKinematics(model, data, scale * q)
            pin.updateGeometryPlacements(model, data, visual, gdata)
            for j, g in enumerate(visual.geometryObjects):
                got = np.array(probe["poses"][label][g.name])
                p_ref = gdata.oMg[j].translation + info.offsets[i]
                q_ref = pin.Quaternion(gdata.oMg[j].rotation).coeffs()
                err = max(np.abs(got[:3] - p_ref).max(),
                          min(np.abs(got[3:] - q_ref).max(), np.abs(got[3:] + q_ref).max()))
                worst = max(worst, err)
        print(f"t = {t:.3f} s: worst pose error browser vs Pinocchio {worst:.2e}")
        assert worst < tol


@pytest.mark.browser
@needs_chromium
def test_report_renders_with_images(tmp_path):
    from viz import report as R

    t = np.linspace(0, 10, 200)
    out = R.write_report(tmp_path / "report.html", "Browser test report", [
        R.Section("Table", [R.Table({"nominal": {"gamma": 1.5}, "IROD": {"gamma": 1.2}})]),
        R.Section("Figures", [R.time_plot(t, {"a": np.sin(t)}, ylabel="y"),
                              R.gamma_plot([1, 2, 3], [3, 2, 2.5])]),
    ])
    dom = B.dump_dom(out, wait_ms=500, size=(1000, 800))
    assert 'data-images-ok="2/2"' in dom, re.findall(r"data-images-ok=\"[^\"]*\"", dom)
    img = B.load_image(B.screenshot(out, tmp_path / "report.png", wait_ms=500, size=(1000, 1400)))
    assert not B.is_blank(img)
    # the figures (coloured lines) are painted, not only black text on white
    coloured = np.ptp(img.astype(int), axis=-1) > 60
    print(f"coloured pixel fraction in report screenshot: {coloured.mean():.4f}")
    assert coloured.mean() > 0.002
    # the blank check does fail on an empty page
    empty = tmp_path / "empty.html"
    empty.write_text("<!DOCTYPE html><html><body></body></html>")
    assert B.is_blank(B.load_image(B.screenshot(empty, tmp_path / "empty.png", wait_ms=100,
                                                size=(400, 300))))


# ------------------------------------------------------ install_browser.sh


def _stub(path, body):
    path.write_text("#!/bin/sh\n" + body)
    path.chmod(0o755)


@pytest.mark.parametrize("uid, with_sudo", [(0, False), (1000, True), (1000, False)])
def test_install_browser_script(root, tmp_path, uid, with_sudo):
    """The script is idempotent, calls apt-get (via sudo only when not root)."""
    import subprocess

    stubs = tmp_path / "bin"
    stubs.mkdir()
    log = tmp_path / "log"
    browser = tmp_path / "chromium"
    _stub(stubs / "id", f"echo {uid}\n")
    _stub(stubs / "apt-get", f'echo "apt-get $*" >> {log}\n'
          f'if [ "$1" = install ]; then printf \'#!/bin/sh\\necho Chromium 1.0\\n\' > {browser}; '
          f"/bin/chmod +x {browser}; fi\n")
    if with_sudo:
        _stub(stubs / "sudo", f'echo "sudo $*" >> {log}\n"$@"\n')
    env = {"PATH": str(stubs), "CHROMIUM_BIN": str(browser)}
    script = str(root / "viz" / "install_browser.sh")
    r = subprocess.run(["/bin/sh", script], env=env, capture_output=True, text=True)
    if uid != 0 and not with_sudo:
        assert r.returncode == 1 and "sudo is not available" in r.stderr
        assert not log.exists()
        return
    assert r.returncode == 0, r.stderr
    assert "installed Chromium 1.0" in r.stdout
    lines = log.read_text().splitlines()
    apt = [ln for ln in lines if ln.startswith("apt-get")]
    assert apt == ["apt-get update", "apt-get install -y chromium chromium-driver"]
    assert any(ln.startswith("sudo ") for ln in lines) == with_sudo
    # second run: nothing to do, apt-get not called again
    r2 = subprocess.run(["/bin/sh", script], env=env, capture_output=True, text=True)
    assert r2.returncode == 0 and "nothing to do" in r2.stdout
    assert log.read_text().splitlines() == lines
