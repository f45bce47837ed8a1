"""irod view urdf/excavator.toml opens in headless Chromium with the pose drawn.

Skips only when no Chromium is installed (``sh viz/install_browser.sh``). Checks:

* the meshcat pane (left 58 % of the window) draws the machine: its centre
  differs from the same page with the machine hidden (``#nodesigns``) on a
  sizeable area;
* the embedded side view decodes (the image's natural width, set by its
  ``onload``, is the PNG's width) and the right-hand panel is not blank.
"""

from __future__ import annotations

import base64
import re
import struct

import pytest

from viz import browser as B

CHROMIUM = B.find_chromium()
needs_chromium = pytest.mark.skipif(
    CHROMIUM is None,
    reason="Chromium not installed (/usr/bin/chromium missing): run `sh viz/install_browser.sh`",
)
SIZE = (1200, 700)


@pytest.fixture(scope="module")
def page(root, tmp_path_factory):
    pytest.importorskip("pinocchio")
    from irod_mb.cli import main

    out = tmp_path_factory.mktemp("view") / "excavator_view.html"
    assert main(["view", str(root / "urdf/excavator.toml"), "--out", str(out)]) == 0
    return out


def _png_width(doc: str) -> int:
    m = re.search(r'id="irod-side-view"[^>]*src="data:image/png;base64,([A-Za-z0-9+/=]+)"', doc)
    assert m is not None, "side view image missing from the page"
    head = base64.b64decode(m.group(1)[:64])
    return struct.unpack(">I", head[16:20])[0]          # IHDR width


@pytest.mark.browser
@needs_chromium
def test_view_page_draws_the_pose(page, tmp_path):
    shot = B.load_image(B.screenshot(page, tmp_path / "view.png", wait_ms=1500, size=SIZE))
    empty = B.load_image(B.screenshot(page, tmp_path / "empty.png", wait_ms=1500, size=SIZE,
                                      fragment="nodesigns"))
    split = int(0.58 * SIZE[0])
    scene, scene0 = shot[:, :split], empty[:, :split]
    drawn = B.changed_fraction(B.center_region(scene, 0.7), B.center_region(scene0, 0.7))
    side = shot[:, split + 10:]
    print(f"machine pixels in the meshcat pane: {drawn:.3f}")
    assert not B.is_blank(scene) and not B.is_blank(side)
    assert drawn > 0.03, "the machine is not drawn in the meshcat pane"
    assert B.changed_fraction(side, empty[:, split + 10:]) < 0.002, "the side view depends on #nodesigns"


@pytest.mark.browser
@needs_chromium
def test_view_page_side_view_image_loads(page):
    dom = B.dump_dom(page, wait_ms=1500, size=SIZE)
    m = re.search(r'<img[^>]*id="irod-side-view"[^>]*>', dom)
    assert m is not None
    w = re.search(r'data-width="(\d+)"', m.group(0))
    assert w is not None, "the side view image did not load"
    assert int(w.group(1)) == _png_width(page.read_text()) > 100
    assert 'data-irod-ready="1"' in dom
