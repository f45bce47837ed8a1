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

* The camera: for a planar machine (every revolute axis parallel, prismatic
  axes in the plane; :func:`viz._scene.plane_normal`) an orthographic camera
  looks along the plane normal, so a cylinder's inclination is seen true;
  otherwise meshcat's perspective camera from the front and above
  (``camera="auto"``, the default; ``"side"`` or ``"perspective"`` force one).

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
import dataclasses
import html
import importlib.resources
import json
import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from viz._files import write_text_atomic
from viz._scene import _Entry, _import_meshcat, _record
from viz.errors import VizInputError

__all__ = ["AnimationInfo", "build_animation_html", "write_animation"]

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
    camera : str
        ``"side"`` (orthographic, along the plane normal of a planar machine) or ``"perspective"``.
    view_direction : tuple of float
        Unit vector from the scene centre to the camera (world frame).
    """

    path: Path | None
    labels: tuple[str, ...]
    offsets: np.ndarray
    t0: float
    duration: float
    fps: float
    n_frames: int
    n_bytes: int
    camera: str = "perspective"
    view_direction: tuple[float, ...] = ()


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
    camera: str = "auto",
) -> tuple[str, AnimationInfo]:
    """Build the animation page as a string; see :func:`write_animation`.

    Parameters
    ----------
    model, visual_model, trajectories
        As for :func:`write_animation`.
    offsets, fps, speed, loop, colors, models, title, caption, max_frames, camera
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

    commands, meta, offsets = _record(trajs, offsets, float(fps), max_frames, colors, loop, camera)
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
        camera=meta["camera"],
        view_direction=tuple(meta["view_direction"]),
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
    camera: str = "auto",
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
    camera : {"auto", "side", "perspective"}, default "auto"
        ``"side"``: an orthographic camera along the plane normal of a planar machine
        (every revolute axis parallel, see :func:`viz._scene.plane_normal`), so lengths
        and angles in the plane of motion are seen true; ``"perspective"``: meshcat's
        perspective camera from the front and above; ``"auto"``: side for planar
        machines whose plane is not horizontal, perspective otherwise.

    Returns
    -------
    AnimationInfo
        Labels, offsets [m], t0 [s], duration [s], fps, frames, file size.

    Raises
    ------
    VizInputError
        Wrong model types, shapes, non-finite or non-increasing samples,
        bad offsets, fps, speed, colours or camera.
    """
    doc, info = build_animation_html(
        model, visual_model, trajectories, offsets=offsets, fps=fps, speed=speed, loop=loop,
        colors=colors, models=models, title=title, caption=caption, max_frames=max_frames, camera=camera,
    )
    out = write_text_atomic(path, doc)
    return dataclasses.replace(info, path=out)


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


def _bootstrap_js() -> str:
    """The page's own script, read from the package data file ``viz/animation.js``."""
    return importlib.resources.files("viz").joinpath(_BOOTSTRAP_FILE).read_text(encoding="utf-8")


def _meshcat_js() -> str:
    meshcat, _ = _import_meshcat()

    path = Path(meshcat.__file__).parent / "viewer" / "dist" / "main.min.js"
    if not path.is_file():
        raise VizInputError(f"meshcat's viewer bundle is missing: {path}; reinstall meshcat")
    return path.read_text(encoding="utf-8").replace("</script", "<\\/script")
