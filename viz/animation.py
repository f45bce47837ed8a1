"""Self-contained browser animation of Pinocchio trajectories (meshcat, no server).

:func:`write_animation` turns a Pinocchio model, its visual
:class:`pinocchio.GeometryModel` and one or more joint trajectories into one
HTML file that plays the motion in any WebGL browser, opened straight from
disk (``file://``): no meshcat/zmq server runs, at write time or at view time.

How it works (read off meshcat 0.3 and pinocchio 4.1 sources):

* ``meshcat.Visualizer(window=...)`` accepts any object with a ``send(command)``
  method; here a recorder keeps each lowered command as msgpack bytes instead
  of sending it over zmq.
* The geometry objects are converted by pinocchio's own
  ``pinocchio.visualize.MeshcatVisualizer.loadViewerModel`` (boxes, cylinders
  rotated from three.js's y axis to coal's z axis, spheres, capsules, meshes),
  one copy per trajectory under ``/meshcat/designs/<label>``.
* The motion is meshcat's ``set_animation`` command (as lowered by
  ``meshcat.animation.Animation``): one clip per geometry node with
  ``position`` (vector3) and ``quaternion`` ([x, y, z, w]) tracks. Key times
  are frame numbers; three.js's ``AnimationClip.parse`` scales them by
  ``1/fps``, so a key at frame ``k`` plays at ``k/fps`` seconds after the
  first frame. Tracks are stored as float32 ``times``/``values`` arrays (the
  form ``THREE.KeyframeTrack`` also parses; three.js keeps float32 anyway),
  about 4x smaller than meshcat's per-key maps. All trajectories are resampled (Lie-group interpolation,
  ``pinocchio.interpolate``) on one common grid, so every clip has the same
  duration and the designs stay in step while the animation loops.
* The page inlines meshcat's ``main.min.js`` and replays the recorded commands
  synchronously through ``viewer.handle_command_bytearray`` (meshcat's own
  ``static_html`` uses asynchronous ``fetch`` of data URLs, whose completion
  order is not guaranteed).

The page also shows a clock and a legend, floating labels above each design,
and can be driven from its URL or from JavaScript (used by the browser tests):

* ``animation.html#t=2.5`` -- pause at simulation time 2.5 s;
* ``#paused`` -- start paused at the first frame; ``#speed=0.5`` -- slow motion;
* ``#nodesigns`` -- hide the machines (an empty reference scene);
* ``window.irodAnimation.seek(t)``, ``.play()``, ``.pause()``, ``.time()``.

meshcat is imported lazily (only when an animation is written).
"""

from __future__ import annotations

import base64
import html
import importlib.resources
import json
import math
import os
import re
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from viz._files import write_text_atomic
from viz.errors import VizInputError

__all__ = ["AnimationInfo", "build_animation_html", "write_animation"]

#: Vertical field of view of meshcat's default perspective camera [deg].
_CAMERA_VFOV_DEG = 75.0
#: Direction from the scene centre to the camera (world frame, z up): in
#: front of the x-z plane of the planar machines and above it, square to the
#: x axis, so that designs offset along x appear side by side at one scale.
_VIEW_DIRECTION = np.array([0.0, -1.0, 0.40])

#: Style of the page (meshcat pane full-window, overlay box, floating labels).
_CSS = """
body { margin: 0; font-family: "DejaVu Sans", Arial, sans-serif; }
#meshcat-pane { width: 100vw; height: 100vh; overflow: hidden; }
#irod-overlay { position: absolute; left: 8px; bottom: 8px; z-index: 10;
  background: rgba(255,255,255,0.85); color: #111; padding: 6px 10px;
  border-radius: 4px; font-size: 13px; line-height: 1.35; max-width: 45vw; }
#irod-title { font-weight: bold; }
#irod-clock { font-family: "DejaVu Sans Mono", monospace; }
.irod-label { position: absolute; z-index: 9; transform: translate(-50%, -100%);
  background: rgba(0,0,0,0.7); color: #fff; padding: 2px 7px; border-radius: 3px;
  font-size: 13px; white-space: nowrap; pointer-events: none; }
"""

#: The page's script (``viz/animation.js``, shipped as package data): replays the
#: recorded commands, then the clock, legend, floating labels, URL controls
#: (#t=, #paused, #speed=, #nodesigns, #probe).
_BOOTSTRAP_FILE = "animation.js"


@dataclass(frozen=True)
class AnimationInfo:
    """What :func:`write_animation` wrote.

    Attributes
    ----------
    path : pathlib.Path or None
        The HTML file (None for :func:`build_animation_html`).
    labels : tuple of str
        Trajectory labels, in display order.
    offsets : numpy.ndarray, shape (n_traj, 3)
        World translation of each design's copy [m].
    t0 : float
        Simulation time of the first frame [s].
    duration : float
        Time span of the animation [s] (0 for a single pose).
    fps : float
        Key frames per second of simulation time.
    n_frames : int
        Number of key frames per trajectory.
    n_bytes : int
        Size of the HTML document [bytes].
    """

    path: Path | None
    labels: tuple[str, ...]
    offsets: np.ndarray
    t0: float
    duration: float
    fps: float
    n_frames: int
    n_bytes: int


# --------------------------------------------------------------------------
# public functions
# --------------------------------------------------------------------------


def build_animation_html(
    model,
    visual_model,
    trajectories: Mapping[str, tuple[Sequence[float], np.ndarray]],
    *,
    offsets: np.ndarray | Sequence[Sequence[float]] | None = None,
    fps: float = 30.0,
    speed: float = 1.0,
    loop: bool = True,
    colors: Mapping[str, Sequence[float]] | None = None,
    models: Mapping[str, tuple[object, object]] | None = None,
    title: str = "irod_mb animation",
    caption: str = "",
    max_frames: int = 1500,
) -> tuple[str, AnimationInfo]:
    """Build the animation page as a string; see :func:`write_animation`.

    Parameters
    ----------
    model, visual_model, trajectories
        As for :func:`write_animation`.
    offsets, fps, speed, loop, colors, models, title, caption, max_frames
        As for :func:`write_animation`.

    Returns
    -------
    html : str
        The complete, self-contained HTML document.
    info : AnimationInfo
        Summary (``path`` is None).
    """
    trajs = _check_trajectories(model, visual_model, trajectories, models)
    if not (isinstance(fps, (int, float)) and math.isfinite(fps) and fps > 0):
        raise VizInputError(f"fps must be a positive number of frames per second, got {fps!r}")
    if not (isinstance(speed, (int, float)) and math.isfinite(speed) and speed > 0):
        raise VizInputError(f"speed must be a positive playback rate, got {speed!r}")
    if not (isinstance(max_frames, int) and max_frames >= 2):
        raise VizInputError(f"max_frames must be an integer >= 2, got {max_frames!r}")
    if colors is not None:
        unknown = [k for k in colors if k not in trajectories]
        if unknown:
            raise VizInputError(
                f"colors names unknown trajectories {unknown}; labels are {list(trajectories)}"
            )
        for label, c in colors.items():
            c = np.asarray(c, dtype=float)
            if c.shape != (4,) or np.any(c < 0) or np.any(c > 1):
                raise VizInputError(
                    f"colors[{label!r}] must be RGBA with 4 values in [0, 1], got {c.tolist()}"
                )

    commands, meta, offsets = _record(trajs, offsets, float(fps), max_frames, colors, loop)
    meta["speed"] = float(speed)
    payload = {"commands": [base64.b64encode(c).decode("ascii") for c in commands], "meta": meta}
    payload_json = json.dumps(payload, separators=(",", ":")).replace("</", "<\\/")
    doc = (
        "<!DOCTYPE html>\n<html>\n<head>\n<meta charset=\"utf-8\">\n"
        f"<title>{html.escape(title)}</title>\n<style>{_CSS}</style>\n</head>\n<body>\n"
        "<div id=\"meshcat-pane\"></div>\n"
        "<div id=\"irod-overlay\">"
        f"<div id=\"irod-title\">{html.escape(title)}</div>"
        + (f"<div id=\"irod-caption\">{html.escape(caption)}</div>" if caption else "")
        + "<div id=\"irod-clock\">t = 0.00 s</div><div id=\"irod-legend\"></div></div>\n"
        f"<script>\n{_meshcat_js()}\n</script>\n"
        f"<script id=\"irod-scene\" type=\"application/json\">{payload_json}</script>\n"
        f"<script>\n{_bootstrap_js()}</script>\n</body>\n</html>\n"
    )
    info = AnimationInfo(
        path=None,
        labels=tuple(meta["labels"]),
        offsets=offsets,
        t0=meta["t0"],
        duration=meta["duration"],
        fps=meta["fps"],
        n_frames=meta["n_frames"],
        n_bytes=len(doc.encode("utf-8")),
    )
    return doc, info


def write_animation(
    path: str | os.PathLike,
    model,
    visual_model,
    trajectories: Mapping[str, tuple[Sequence[float], np.ndarray]],
    *,
    offsets: np.ndarray | Sequence[Sequence[float]] | None = None,
    fps: float = 30.0,
    speed: float = 1.0,
    loop: bool = True,
    colors: Mapping[str, Sequence[float]] | None = None,
    models: Mapping[str, tuple[object, object]] | None = None,
    title: str = "irod_mb animation",
    caption: str = "",
    max_frames: int = 1500,
) -> AnimationInfo:
    """Write a self-contained HTML animation of one or more trajectories.

    Each trajectory is drawn with its own copy of the visual model, offset in
    space (side by side along world x by default) and labelled; all play on
    one clock. The file opens from disk in a WebGL browser with no server.

    Parameters
    ----------
    path : str or os.PathLike
        Output HTML file (written atomically; parent directories created).
    model : pinocchio.Model or None
        Kinematic model (``mech.model``) of every trajectory without an entry
        in ``models``.
    visual_model : pinocchio.GeometryModel or None
        Visual geometry of ``model`` (``mech.visual_model``).
    trajectories : mapping of str to (times, Q)
        ``{label: (t, Q)}`` with ``t`` of shape (N,) [s], strictly increasing,
        and ``Q`` of shape (N, model.nq) (Pinocchio configurations). Order is
        display order (left to right). Trajectories may cover different time
        spans; each holds its first/last pose outside its own span.
    offsets : array_like, shape (n_traj, 3), optional
        World translation of each copy [m]. Default: side by side along x
        with a gap, centred on the origin.
    fps : float, default 30
        Key frames per second of simulation time (three.js interpolates
        between keys while playing).
    speed : float, default 1
        Playback rate (simulation seconds per wall-clock second).
    loop : bool, default True
        Repeat forever (True) or play once and hold the last pose.
    colors : mapping of str to RGBA, optional
        Override the URDF colours of a trajectory's copy, values in [0, 1].
    models : mapping of str to (pinocchio.Model, pinocchio.GeometryModel), optional
        Per-trajectory models, for designs whose mechanism parameters differ
        (e.g. ``{"IROD": (mech_irod.model, mech_irod.visual_model)}``); ``Q``
        of that trajectory has shape (N, that model's nq).
    title, caption : str
        Text shown in the page's overlay (escaped).
    max_frames : int, default 1500
        Upper bound on key frames per trajectory (fps is lowered if needed).

    Returns
    -------
    AnimationInfo
        Labels, offsets [m], t0 [s], duration [s], fps, frames, file size.

    Raises
    ------
    VizInputError
        Wrong model types, shapes, non-finite or non-increasing samples,
        bad offsets, fps, speed or colours.
    """
    doc, info = build_animation_html(
        model, visual_model, trajectories, offsets=offsets, fps=fps, speed=speed, loop=loop,
        colors=colors, models=models, title=title, caption=caption, max_frames=max_frames,
    )
    out = write_text_atomic(path, doc)
    return AnimationInfo(out, info.labels, info.offsets, info.t0, info.duration, info.fps,
                         info.n_frames, info.n_bytes)


# --------------------------------------------------------------------------
# private helpers
# --------------------------------------------------------------------------


@dataclass
class _Entry:
    """One checked trajectory and the models it is drawn with."""

    label: str
    t: np.ndarray
    Q: np.ndarray
    model: object
    visual_model: object


class _RecordingWindow:
    """Stands in for meshcat's ``ViewerWindow``: keeps commands, sends nothing."""

    def __init__(self) -> None:
        self.commands: list[bytes] = []

    def send(self, command) -> None:
        import umsgpack  # a dependency of meshcat

        self.commands.append(umsgpack.packb(command.lower()))


def _check_models(model, visual_model, where: str) -> None:
    import pinocchio as pin

    if not isinstance(model, pin.Model):
        raise VizInputError(
            f"{where}: model must be a pinocchio.Model, got {type(model).__name__}; "
            "pass mech.model"
        )
    if not isinstance(visual_model, pin.GeometryModel):
        raise VizInputError(
            f"{where}: visual_model must be a pinocchio.GeometryModel, got "
            f"{type(visual_model).__name__}; pass mech.visual_model"
        )
    if visual_model.ngeoms == 0:
        raise VizInputError(
            f"{where}: visual_model has no geometry objects: nothing to draw; "
            "give the URDF links <visual> elements"
        )


def _check_trajectories(model0, visual0, trajectories, models) -> list[_Entry]:
    if not isinstance(trajectories, Mapping) or len(trajectories) == 0:
        raise VizInputError(
            "trajectories must be a non-empty mapping {label: (times [s], Q (N, nq))}"
        )
    models = {} if models is None else models
    if not isinstance(models, Mapping):
        raise VizInputError("models must be a mapping label -> (model, visual_model)")
    unknown = [k for k in models if k not in trajectories]
    if unknown:
        raise VizInputError(
            f"models names unknown trajectories {unknown}; labels are {list(trajectories)}"
        )
    out = []
    for label, value in trajectories.items():
        if not isinstance(label, str) or not label.strip():
            raise VizInputError(f"trajectory label {label!r} must be a non-empty string")
        if label in models:
            try:
                model, visual_model = models[label]
            except (TypeError, ValueError):
                raise VizInputError(
                    f"models[{label!r}] must be a pair (model, visual_model)"
                ) from None
        else:
            model, visual_model = model0, visual0
        _check_models(model, visual_model, f"trajectory {label!r}")
        try:
            t, Q = value
        except (TypeError, ValueError):
            raise VizInputError(
                f"trajectory {label!r} must be a pair (times, Q), got {type(value).__name__}"
            ) from None
        t = np.asarray(t, dtype=float)
        Q = np.asarray(Q, dtype=float)
        if Q.ndim == 1 and model.nq != 1 and Q.shape[0] == model.nq:
            Q = Q[None, :]  # a single configuration
        if Q.ndim == 1 and model.nq == 1:
            Q = Q[:, None]
        t = np.atleast_1d(t)
        if t.ndim != 1:
            raise VizInputError(f"trajectory {label!r}: times must be 1-D, got shape {t.shape}")
        if Q.ndim != 2 or Q.shape != (t.shape[0], model.nq):
            raise VizInputError(
                f"trajectory {label!r}: Q has shape {Q.shape}, expected "
                f"({t.shape[0]}, {model.nq}) = (len(times), model.nq)"
            )
        if t.shape[0] == 0:
            raise VizInputError(f"trajectory {label!r} is empty")
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(Q))):
            bad = int(np.argmax(~np.isfinite(Q).all(axis=1) | ~np.isfinite(t)))
            raise VizInputError(
                f"trajectory {label!r} has a non-finite time or configuration at "
                f"sample {bad}; a diverged simulation cannot be animated"
            )
        if t.shape[0] > 1 and np.any(np.diff(t) <= 0.0):
            i = int(np.argmax(np.diff(t) <= 0.0))
            raise VizInputError(
                f"trajectory {label!r}: times must increase strictly "
                f"(t[{i}] = {t[i]:g} s, t[{i + 1}] = {t[i + 1]:g} s)"
            )
        out.append(_Entry(label, t, Q, model, visual_model))
    return out


def _slug(label: str, used: set[str]) -> str:
    base = re.sub(r"[^A-Za-z0-9_-]+", "_", label).strip("_") or "design"
    slug, k = base, 2
    while slug in used:
        slug, k = f"{base}_{k}", k + 1
    used.add(slug)
    return slug


def _time_grid(trajs, fps: float, max_frames: int) -> np.ndarray:
    t0 = min(float(e.t[0]) for e in trajs)
    t1 = max(float(e.t[-1]) for e in trajs)
    duration = t1 - t0
    if duration <= 0.0:
        return np.array([t0])
    n_int = max(1, int(math.ceil(duration * fps - 1e-9)))
    n_int = min(n_int, max_frames - 1)
    return t0 + duration * np.arange(n_int + 1) / n_int


def _sample(model, t: np.ndarray, Q: np.ndarray, grid: np.ndarray) -> np.ndarray:
    """Configurations at the grid times (held constant outside [t[0], t[-1]])."""
    import pinocchio as pin

    out = np.empty((grid.shape[0], model.nq))
    for k, tau in enumerate(grid):
        if tau <= t[0]:
            out[k] = Q[0]
        elif tau >= t[-1]:
            out[k] = Q[-1]
        else:
            i = int(np.searchsorted(t, tau, side="right")) - 1
            alpha = (tau - t[i]) / (t[i + 1] - t[i])
            out[k] = pin.interpolate(model, Q[i], Q[i + 1], float(alpha))
    return out


def _local_corners(geometry_object) -> np.ndarray:
    """Corners (8, 3) of the object's bounding box in its own frame [m]."""
    scale = np.asarray(geometry_object.meshScale, dtype=float).reshape(3)
    try:
        g = geometry_object.geometry
        g.computeLocalAABB()
        lo = np.asarray(g.aabb_local.min_, dtype=float)
        hi = np.asarray(g.aabb_local.max_, dtype=float)
        if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))) or np.any(hi - lo > 1e3):
            raise ValueError("unbounded geometry")
    except Exception:  # a geometry without a usable box: a 0.1 m cube
        lo, hi = -0.05 * np.ones(3), 0.05 * np.ones(3)
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])
                        for z in (lo[2], hi[2])])
    return corners * scale


def _placements(model, visual_model, Qs: np.ndarray):
    """Geometry placements per frame and the trajectory's bounding box.

    Returns
    -------
    positions : ndarray (n_frames, n_geoms, 3) [m]
    quaternions : ndarray (n_frames, n_geoms, 4), [x, y, z, w]
    lo, hi : ndarray (3,) [m]
        Bounding box over all frames.
    first : (ndarray (3,), ndarray (3,))
        Bounding box of the first frame [m].
    """
    import pinocchio as pin

    data = model.createData()
    gdata = visual_model.createData()
    n_g = visual_model.ngeoms
    corners = [_local_corners(g) for g in visual_model.geometryObjects]
    pos = np.empty((Qs.shape[0], n_g, 3))
    quat = np.empty((Qs.shape[0], n_g, 4))
    lo = np.full(3, np.inf)
    hi = np.full(3, -np.inf)
    first = None
    for k, q in enumerate(Qs):
        pin.forwardKinematics(model, data, q)
        pin.updateGeometryPlacements(model, data, visual_model, gdata)
        for j in range(n_g):
            M = gdata.oMg[j]
            R = np.asarray(M.rotation)
            p = np.asarray(M.translation)
            pos[k, j] = p
            quat[k, j] = pin.Quaternion(R).coeffs()  # x, y, z, w
            world = corners[j] @ R.T + p
            lo = np.minimum(lo, world.min(axis=0))
            hi = np.maximum(hi, world.max(axis=0))
        if k == 0:
            first = (lo.copy(), hi.copy())
    return pos, quat, lo, hi, first


def _auto_offsets(boxes: list[tuple[np.ndarray, np.ndarray]]) -> np.ndarray:
    """Side-by-side offsets along world x, centred on x = 0 [m]."""
    n = len(boxes)
    widths = np.array([hi[0] - lo[0] for lo, hi in boxes])
    sizes = np.array([np.max(hi - lo) for lo, hi in boxes])
    spacing = float(np.max(widths) + max(0.5, 0.3 * np.max(sizes)))
    centres_x = np.array([0.5 * (lo[0] + hi[0]) for lo, hi in boxes])
    offsets = np.zeros((n, 3))
    for i in range(n):
        offsets[i, 0] = (i - 0.5 * (n - 1)) * spacing - centres_x[i]
    return offsets


def _camera(points: np.ndarray):
    """Camera target, camera offset from the target (world) and far plane.

    The camera looks along ``-_VIEW_DIRECTION`` at the centre of the points'
    bounding box, from the smallest distance at which every point (bounding
    box corners, label anchors) lies inside 90 % of meshcat's 75 deg vertical
    field of view in a 4:3 (or wider) window.
    """
    lo, hi = points.min(axis=0), points.max(axis=0)
    target = 0.5 * (lo + hi)
    direction = _VIEW_DIRECTION / np.linalg.norm(_VIEW_DIRECTION)
    forward = -direction
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    tan_v = 0.9 * math.tan(math.radians(_CAMERA_VFOV_DEG) / 2.0)
    tan_h = tan_v * 4.0 / 3.0
    rel = points - target
    x, y, z = rel @ right, rel @ up, rel @ forward  # depth = d + z
    d = float(np.max(np.concatenate([np.abs(x) / tan_h - z, np.abs(y) / tan_v - z, [0.5]])))
    d = max(d, float(np.max(-z)) + 0.2)  # everything in front of the camera
    extent = float(np.max(hi - lo))
    return target, d * direction, max(100.0, 4.0 * d + 2.0 * extent)


def _box_corners(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    return np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])
                     for z in (lo[2], hi[2])])


def _bootstrap_js() -> str:
    """The page's own script, read from the package data file ``viz/animation.js``."""
    return importlib.resources.files("viz").joinpath(_BOOTSTRAP_FILE).read_text(encoding="utf-8")


def _meshcat_js() -> str:
    meshcat, _ = _import_meshcat()

    path = Path(meshcat.__file__).parent / "viewer" / "dist" / "main.min.js"
    if not path.is_file():
        raise VizInputError(f"meshcat's viewer bundle is missing: {path}; reinstall meshcat")
    return path.read_text(encoding="utf-8").replace("</script", "<\\/script")


def _float32_ext(x: np.ndarray):
    """A Float32Array for meshcat's msgpack decoder (extension type 0x17)."""
    import umsgpack

    return umsgpack.Ext(0x17, np.ascontiguousarray(x, dtype="<f4").tobytes())


def _track(name: str, jstype: str, frames: np.ndarray, values: np.ndarray) -> dict:
    """A three.js keyframe track: key times in frames, values flattened per key.

    Equivalent to meshcat's ``AnimationTrack.lower()`` (``keys`` of
    ``{time, value}``), in the compact ``times``/``values`` form that
    ``THREE.KeyframeTrack`` parsing also accepts, as float32 typed arrays.
    """
    return {"name": name, "type": jstype, "times": _float32_ext(frames),
            "values": _float32_ext(values.reshape(-1))}


class _SetAnimation:
    """The ``set_animation`` command of ``meshcat.commands.SetAnimation``."""

    def __init__(self, clips: list[dict], *, play: bool = True, repetitions: float = 1):
        self.clips, self.play, self.repetitions = clips, play, repetitions

    def lower(self) -> dict:
        return {"type": "set_animation", "animations": self.clips,
                "options": {"play": self.play, "repetitions": self.repetitions}, "path": ""}


def _import_meshcat():
    with warnings.catch_warnings():
        # meshcat 0.3 imports zmq.eventloop.ioloop (deprecated in pyzmq) at import
        warnings.simplefilter("ignore", DeprecationWarning)
        import meshcat
        import meshcat.transformations
        from pinocchio.visualize import MeshcatVisualizer
    return meshcat, MeshcatVisualizer


def _record(trajs: list[_Entry], offsets, fps, max_frames, colors, loop):
    import pinocchio as pin

    meshcat, MeshcatVisualizer = _import_meshcat()
    mtf = meshcat.transformations

    grid = _time_grid(trajs, fps, max_frames)
    t0 = float(grid[0])
    duration = float(grid[-1] - grid[0])
    fps_eff = (grid.shape[0] - 1) / duration if duration > 0 else float(fps)

    placements = [_placements(e.model, e.visual_model, _sample(e.model, e.t, e.Q, grid))
                  for e in trajs]
    boxes = [(lo, hi) for _, _, lo, hi, _ in placements]
    if offsets is None:
        offsets = _auto_offsets(boxes)
    else:
        offsets = np.asarray(offsets, dtype=float)
        if offsets.shape != (len(trajs), 3) or not np.all(np.isfinite(offsets)):
            raise VizInputError(
                f"offsets has shape {offsets.shape}, expected ({len(trajs)}, 3) finite "
                "values [m]: one world translation per trajectory"
            )

    window = _RecordingWindow()
    vis = meshcat.Visualizer(window=window)
    slugs = _load_models(vis, MeshcatVisualizer, trajs, colors)

    view_points = []
    clips = []
    names_all = []
    frames = np.arange(grid.shape[0], dtype=np.float32)
    for i, (e, slug) in enumerate(zip(trajs, slugs)):
        names = [g.name for g in e.visual_model.geometryObjects]
        scales = [np.asarray(g.meshScale, dtype=float).reshape(3)
                  for g in e.visual_model.geometryObjects]
        names_all.append(names)
        pos, quat, lo, hi, (lo0, hi0) = placements[i]
        root = f"designs/{slug}"
        vis[root].set_transform(mtf.translation_matrix(offsets[i]))
        # label above the machine in its first pose
        top = np.array([0.5 * (lo0[0] + hi0[0]), 0.5 * (lo0[1] + hi0[1]), hi0[2]])
        top[2] += 0.08 * max(float(np.max(hi - lo)), 0.2)
        vis[f"{root}/label_anchor"].set_transform(mtf.translation_matrix(top))
        view_points.append(_box_corners(lo, hi) + offsets[i])
        view_points.append((top + offsets[i])[None, :])
        for j, name in enumerate(names):
            node = f"{root}/visuals/{name}"
            T = pin.SE3(pin.Quaternion(*np.roll(quat[0, j], 1)).matrix(), pos[0, j]).homogeneous
            T = T @ np.diag(np.concatenate((scales[j], [1.0])))
            vis[node].set_transform(T)
            if pos.shape[0] > 1:
                clips.append({
                    "path": vis[node].path.lower(),
                    "clip": {"fps": fps_eff, "name": "default", "tracks": [
                        _track(".position", "vector3", frames, pos[:, j]),
                        _track(".quaternion", "quaternion", frames, quat[:, j]),
                    ]},
                })
    if len(grid) > 1:
        window.send(_SetAnimation(clips, repetitions=math.inf if loop else 1))

    _set_camera(vis, mtf, np.vstack(view_points))
    meta = {
        "labels": [e.label for e in trajs],
        "slugs": slugs,
        "t0": t0,
        "duration": duration,
        "fps": fps_eff,
        "n_frames": int(grid.shape[0]),
        "speed": 1.0,
        "offsets": offsets.tolist(),
        "geoms": names_all,
    }
    return window.commands, meta, offsets


def _load_models(vis, MeshcatVisualizer, trajs: list[_Entry], colors) -> list[str]:
    """Load each trajectory's visual model under ``designs/<slug>``; returns the slugs.

    Geometry meshcat cannot draw is reported in one warning instead of one per object.
    """
    used: set[str] = set()
    slugs = []
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        for e in trajs:
            slug = _slug(e.label, used)
            slugs.append(slug)
            color = None
            if colors is not None and e.label in colors:
                color = list(np.asarray(colors[e.label], dtype=float).reshape(4))
            pviz = MeshcatVisualizer(e.model, None, e.visual_model)
            pviz.initViewer(viewer=vis)
            pviz.loadViewerModel(rootNodeName=f"designs/{slug}", visual_color=color)
    skipped = [str(w.message) for w in caught if "not supported" in str(w.message)
               or "Unsupported" in str(w.message) or "Error while loading" in str(w.message)]
    if skipped:
        warnings.warn("animation: some geometry objects are not drawn: " + "; ".join(skipped),
                      UserWarning, stacklevel=4)
    return slugs


def _set_camera(vis, mtf, points: np.ndarray) -> None:
    """Aim meshcat's default camera at ``points`` (world frame, m) from :data:`_VIEW_DIRECTION`."""
    target, cam_offset, far = _camera(points)
    vis["/Cameras/default"].set_transform(mtf.translation_matrix(target))
    cam = vis["/Cameras/default/rotated/<object>"]
    # The camera lives in meshcat's y-up "rotated" frame: world (X, Y, Z) -> (X, Z, -Y).
    cam.set_property("position", [float(cam_offset[0]), float(cam_offset[2]), float(-cam_offset[1])])
    cam.set_property("far", float(far))
