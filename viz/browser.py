"""Headless Chromium: screenshots and DOM dumps of local HTML files, image checks.

Chromium is Debian's ``chromium`` package (install with
``sh viz/install_browser.sh``). Every run starts a fresh browser with a new,
temporary ``--user-data-dir`` and the flags that work on a machine with no
network (no background networking, no component updates, no sync, no QUIC).
Rendering waits on Chromium's *virtual time* (``--virtual-time-budget``):
the page's timers and animation frames run for ``wait_ms`` of virtual time
before the screenshot or DOM dump is taken, which makes WebGL pages settle
without sleeping for wall-clock time.

Image helpers take ``numpy`` arrays of shape (H, W, 3), dtype uint8.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from viz.errors import BrowserError, BrowserNotFoundError, VizInputError

__all__ = [
    "CHROMIUM_FLAGS",
    "find_chromium",
    "file_url",
    "screenshot",
    "animation_frames",
    "dump_dom",
    "animation_probe",
    "load_image",
    "center_region",
    "is_blank",
    "changed_fraction",
]

#: Flags of every run (``--headless`` and the network-quiet set; SwiftShader
#: WebGL opted in explicitly, since the page is trusted local content).
CHROMIUM_FLAGS: tuple[str, ...] = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--disable-extensions",
    "--disable-default-apps",
    "--hide-scrollbars",
    "--mute-audio",
    "--enable-unsafe-swiftshader",
)

_CANDIDATES = ("/usr/bin/chromium", "chromium", "chromium-browser", "google-chrome",
               "google-chrome-stable")




# --------------------------------------------------------------------------
# public functions
# --------------------------------------------------------------------------


def find_chromium(explicit: str | os.PathLike | None = None) -> str | None:
    """Path of a Chromium executable, or None.

    Looks at ``explicit``, then ``$IROD_CHROMIUM``, then ``/usr/bin/chromium``
    and ``chromium``/``chromium-browser``/``google-chrome`` on ``PATH``.

    Parameters
    ----------
    explicit : path, optional
        Tried first.
    """
    order = [explicit, os.environ.get("IROD_CHROMIUM"), *_CANDIDATES]
    for cand in order:
        if not cand:
            continue
        cand = str(cand)
        if os.sep in cand:
            if os.path.isfile(cand) and os.access(cand, os.X_OK):
                return cand
        else:
            found = shutil.which(cand)
            if found:
                return found
    return None


def file_url(path: str | os.PathLike, fragment: str = "") -> str:
    """``file://`` URL of a local file, with an optional ``#fragment``.

    Parameters
    ----------
    path : path
        A local file.
    fragment : str
        Fragment appended after ``#`` (none if empty).
    """
    p = Path(path)
    if not p.is_file():
        raise VizInputError(f"no such HTML file: {p}")
    url = p.resolve().as_uri()
    if fragment:
        url += "#" + fragment.lstrip("#")
    return url


def screenshot(
    html_path: str | os.PathLike,
    png_path: str | os.PathLike,
    *,
    wait_ms: int = 2000,
    size: Sequence[int] = (1024, 768),
    fragment: str = "",
    chromium: str | os.PathLike | None = None,
    timeout_s: float = 60.0,
) -> Path:
    """Screenshot a local HTML file in headless Chromium.

    Parameters
    ----------
    html_path : path
        The HTML file (opened as a ``file://`` URL).
    png_path : path
        Output PNG (parent directories created; overwritten).
    wait_ms : int, default 2000
        Virtual time [ms] the page runs before the capture.
    size : (int, int), default (1024, 768)
        Window (viewport) width and height [px].
    fragment : str, optional
        URL fragment, e.g. ``"t=2.5"`` to freeze an animation written by
        :func:`viz.animation.write_animation` at 2.5 s.
    chromium : path, optional
        Chromium executable (default: :func:`find_chromium`).
    timeout_s : float, default 60
        Wall-clock limit for the browser process [s].

    Returns
    -------
    pathlib.Path
        ``png_path``.

    Raises
    ------
    BrowserNotFoundError, BrowserError, VizInputError
    """
    w, h = _check_size(size)
    if not (isinstance(wait_ms, int) and 0 <= wait_ms <= 600_000):
        raise VizInputError(f"wait_ms must be an integer number of ms in [0, 600000], got {wait_ms!r}")
    out = Path(png_path)
    out.parent.mkdir(parents=True, exist_ok=True)
    if out.exists():
        out.unlink()
    url = file_url(html_path, fragment)
    _run([f"--window-size={w},{h}", f"--virtual-time-budget={wait_ms}",
          f"--screenshot={out.resolve()}", url],
         chromium=chromium, timeout_s=timeout_s, expect=out)
    return out


def animation_frames(
    html_path: str | os.PathLike,
    times: Sequence[float],
    out_dir: str | os.PathLike,
    *,
    wait_ms: int = 1500,
    size: Sequence[int] = (800, 600),
    chromium: str | os.PathLike | None = None,
) -> list[Path]:
    """Screenshots of an animation page frozen at given simulation times.

    Uses the page's ``#t=<seconds>`` fragment (see :mod:`viz.animation`).

    Parameters
    ----------
    html_path : path
        The animation page.
    times : sequence of float
        Simulation times (s), one screenshot each.
    out_dir : path
        Where the PNG files are written.
    wait_ms : int
        Virtual time the page runs before each screenshot (ms).
    size : (int, int)
        Window size (pixels).
    chromium : path, optional
        Chromium executable (default :func:`find_chromium`).

    Returns
    -------
    list of pathlib.Path
        ``out_dir/frame_<i>.png``, one per time.
    """
    out_dir = Path(out_dir)
    return [
        screenshot(html_path, out_dir / f"frame_{i}.png", wait_ms=wait_ms, size=size,
                   fragment=f"t={float(t)!r}", chromium=chromium)
        for i, t in enumerate(times)
    ]


def animation_probe(
    html_path: str | os.PathLike,
    t: float,
    *,
    wait_ms: int = 1000,
    chromium: str | os.PathLike | None = None,
) -> dict:
    """Poses the browser computes for every drawn geometry at simulation time ``t``.

    Opens an animation page written by :func:`viz.animation.write_animation`
    with the fragment ``#t=<t>&probe`` and reads the JSON the page writes.

    Parameters
    ----------
    html_path : path
        The animation page.
    t : float
        Simulation time (s).
    wait_ms : int
        Virtual time the page runs before reading (ms).
    chromium : path, optional
        Chromium executable (default :func:`find_chromium`).

    Returns
    -------
    dict
        ``{"t": float, "poses": {label: {geometry name: [x, y, z, qx, qy, qz, qw]}}}``
        in meshcat's world frame (z up, metres), after the design offsets.
    """
    import html as _html
    import json
    import re

    dom = dump_dom(html_path, wait_ms=wait_ms, size=(640, 480), fragment=f"t={float(t)!r}&probe",
                   chromium=chromium)
    m = re.search(r'<pre id="irod-probe"[^>]*>(.*?)</pre>', dom, re.S)
    if m is None:
        raise BrowserError(f"{html_path}: the page wrote no pose probe (is it an irod_mb animation?)")
    return json.loads(_html.unescape(m.group(1)))


def dump_dom(
    html_path: str | os.PathLike,
    *,
    wait_ms: int = 2000,
    size: Sequence[int] = (1024, 768),
    fragment: str = "",
    chromium: str | os.PathLike | None = None,
    timeout_s: float = 60.0,
) -> str:
    """The page's serialized DOM after ``wait_ms`` of virtual time (scripts run).

    Parameters
    ----------
    html_path : path
        The page.
    wait_ms : int
        Virtual time the scripts run (ms).
    size : (int, int)
        Window size (pixels).
    fragment : str
        URL fragment (without ``#``).
    chromium : path, optional
        Chromium executable (default :func:`find_chromium`).
    timeout_s : float
        Wall-clock limit of the browser process (s).
    """
    w, h = _check_size(size)
    url = file_url(html_path, fragment)
    proc = _run([f"--window-size={w},{h}", f"--virtual-time-budget={int(wait_ms)}",
                 "--dump-dom", url], chromium=chromium, timeout_s=timeout_s, expect=None)
    dom = proc.stdout.decode("utf-8", "replace")
    if not dom.strip():
        tail = proc.stderr.decode("utf-8", "replace").strip().splitlines()[-3:]
        raise BrowserError(
            f"Chromium printed no DOM for {url} (exit status {proc.returncode}); "
            f"stderr ends: {' | '.join(tail)}"
        )
    return dom


def load_image(png_path: str | os.PathLike) -> np.ndarray:
    """RGB pixels of an image file, shape (H, W, 3), dtype uint8.

    Parameters
    ----------
    png_path : path
        An image file (PNG).
    """
    from PIL import Image

    with Image.open(png_path) as im:
        return np.asarray(im.convert("RGB"), dtype=np.uint8).copy()


def center_region(img: np.ndarray, frac: float = 0.5) -> np.ndarray:
    """The central ``frac`` x ``frac`` part of an image (a view).

    Parameters
    ----------
    img : ndarray, shape (H, W, ...)
        An image.
    frac : float
        Fraction of the height and width kept, in (0, 1].
    """
    if not 0.0 < frac <= 1.0:
        raise VizInputError(f"frac must be in (0, 1], got {frac}")
    h, w = img.shape[:2]
    dh, dw = int(round(h * (1 - frac) / 2)), int(round(w * (1 - frac) / 2))
    return img[dh:h - dh, dw:w - dw]


def is_blank(img: np.ndarray, *, tol: int = 8, min_fraction: float = 0.01) -> bool:
    """True if (almost) every pixel has the image's dominant colour.

    Parameters
    ----------
    img : ndarray, shape (H, W, 3)
        The image.
    tol : int
        Per-channel difference (0-255) still counted as the same colour.
    min_fraction : float
        The image is blank when fewer than this fraction of pixels differ
        from the dominant colour.
    """
    flat = img.reshape(-1, img.shape[-1]).astype(np.int16)
    colors, counts = np.unique(flat, axis=0, return_counts=True)
    mode = colors[np.argmax(counts)]
    differ = np.any(np.abs(flat - mode) > tol, axis=1)
    return float(differ.mean()) < min_fraction


def changed_fraction(a: np.ndarray, b: np.ndarray, *, tol: int = 24) -> float:
    """Fraction of pixels whose colour differs by more than ``tol`` in any channel.

    Parameters
    ----------
    a, b : ndarray, shape (H, W, 3)
        Two images of the same size.
    tol : int
        Per-channel difference (0-255) still counted as unchanged.
    """
    if a.shape != b.shape:
        raise VizInputError(f"images differ in shape: {a.shape} vs {b.shape}")
    d = np.abs(a.astype(np.int16) - b.astype(np.int16))
    return float(np.any(d > tol, axis=-1).mean())


# --------------------------------------------------------------------------
# private helpers
# --------------------------------------------------------------------------


def _run(args: list[str], *, chromium, timeout_s: float, expect: Path | None):
    exe = find_chromium(chromium)
    if exe is None:
        raise BrowserNotFoundError(
            "Chromium not found (looked at $IROD_CHROMIUM, /usr/bin/chromium, chromium on "
            "PATH); install it with `sh viz/install_browser.sh`"
        )
    with tempfile.TemporaryDirectory(prefix="irod-chromium-") as profile:
        cmd = [exe, *CHROMIUM_FLAGS, f"--user-data-dir={profile}", *args]
        try:
            proc = subprocess.run(cmd, capture_output=True, timeout=timeout_s)
        except subprocess.TimeoutExpired:
            raise BrowserError(
                f"Chromium did not finish within {timeout_s:g} s: {' '.join(args[-2:])}"
            ) from None
    if expect is not None and (not expect.is_file() or expect.stat().st_size == 0):
        tail = proc.stderr.decode("utf-8", "replace").strip().splitlines()[-3:]
        raise BrowserError(
            f"Chromium wrote no screenshot {expect} (exit status {proc.returncode}); "
            f"stderr ends: {' | '.join(tail)}"
        )
    return proc


def _check_size(size) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in size)
    except (TypeError, ValueError):
        raise VizInputError(f"size must be (width, height) in pixels, got {size!r}") from None
    if not (16 <= w <= 8192 and 16 <= h <= 16384):
        raise VizInputError(f"size {w}x{h} px is out of range (16..8192 x 16..16384)")
    return w, h
