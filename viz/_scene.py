"""Recording an animation scene: meshcat commands, key-frame tracks and the camera (see :mod:`viz.animation`).

The trajectories are sampled on one time grid, every visual geometry's world
placement is computed with Pinocchio, and the meshcat commands that load the
models, set their transforms, animate them and place the camera are recorded
(not sent) for the page to replay.
"""

from __future__ import annotations

import math
import re
import warnings
from dataclasses import dataclass

import numpy as np

from viz.errors import VizInputError

#: Vertical field of view of meshcat's default perspective camera [deg].
_CAMERA_VFOV_DEG = 75.0
#: Direction from the scene centre to the camera (world frame, z up): in
#: front of the x-z plane of the planar machines and above it, square to the
#: x axis, so that designs offset along x appear side by side at one scale.
_VIEW_DIRECTION = np.array([0.0, -1.0, 0.40])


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
