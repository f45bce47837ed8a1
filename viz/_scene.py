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
#: A planar machine is viewed square to its plane (side view) when the plane
#: normal is at most this far from horizontal (|n_z| below it); a plane close
#: to horizontal (a top view) keeps the perspective camera.
_SIDE_VIEW_MAX_NZ = 0.7
#: Margin of the orthographic side view around the scene (fraction of its half size).
_ORTHO_MARGIN = 1.08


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


def _auto_offsets(boxes: list[tuple[np.ndarray, np.ndarray]], right: np.ndarray) -> np.ndarray:
    """Side-by-side offsets along the view's ``right`` direction (world x for the shipped views) [m]."""
    n = len(boxes)
    widths = np.array([np.abs(right) @ (hi - lo) for lo, hi in boxes])
    sizes = np.array([np.max(hi - lo) for lo, hi in boxes])
    spacing = float(np.max(widths) + max(0.5, 0.3 * np.max(sizes)))
    centres = np.array([right @ (0.5 * (lo + hi)) for lo, hi in boxes])
    offsets = np.zeros((n, 3))
    for i in range(n):
        offsets[i] = ((i - 0.5 * (n - 1)) * spacing - centres[i]) * right
    return offsets


def plane_normal(model, q: np.ndarray, tol: float = 1e-6) -> np.ndarray | None:
    """Unit normal of the plane of motion of a planar mechanism, or None.

    The mechanism is planar when every revolute joint axis (in the world frame at
    configuration ``q``) is parallel to one axis ``n`` and every prismatic joint
    axis is perpendicular to it; ``n`` is then the normal of the plane of motion.
    The sign is chosen so that ``n`` points from the scene towards the default
    camera (``n . _VIEW_DIRECTION > 0``; for the x-z machines ``n = -y``).

    Parameters
    ----------
    model : pinocchio.Model
        Kinematic tree (1-DOF joints only; anything else is not planar here).
    q : ndarray, shape (nq,)
        Configuration [m, rad].
    tol : float
        Tolerance on the sine of the angle between axes.

    Returns
    -------
    ndarray, shape (3,), or None
        The normal, or None if the joints are not planar (or there is no revolute joint).
    """
    import pinocchio as pin

    data = model.createData()
    pin.computeJointJacobians(model, data, np.asarray(q, dtype=float))
    revolute, prismatic = [], []
    for jid in range(1, model.njoints):
        if model.joints[jid].nv != 1:
            return None
        col = pin.getJointJacobian(model, data, jid, pin.ReferenceFrame.WORLD)[:, model.idx_vs[jid]]
        lin, ang = np.asarray(col[:3]), np.asarray(col[3:])
        if np.linalg.norm(ang) > 0.5:
            revolute.append(ang / np.linalg.norm(ang))
        else:
            prismatic.append(lin / max(np.linalg.norm(lin), 1e-300))
    if not revolute:
        return None
    n = revolute[0]
    if any(np.linalg.norm(np.cross(a, n)) > tol for a in revolute) or any(abs(a @ n) > tol for a in prismatic):
        return None
    return -n if n @ _VIEW_DIRECTION < 0 else n


def side_view_direction(model, q: np.ndarray) -> np.ndarray | None:
    """Camera direction of the side view of a planar machine, or None (see :func:`plane_normal`).

    Parameters
    ----------
    model : pinocchio.Model
        Kinematic tree.
    q : ndarray, shape (nq,)
        Configuration [m, rad].

    Returns
    -------
    ndarray, shape (3,), or None
        Unit vector from the scene centre to the camera (the plane normal), or None
        when the machine is not planar or its plane is close to horizontal.
    """
    n = plane_normal(model, q)
    if n is None or abs(n[2]) > _SIDE_VIEW_MAX_NZ:
        return None
    return n


def _view_basis(direction: np.ndarray):
    """(right, up, forward) unit vectors of a camera looking along ``-direction`` with world z up.

    A view along world z (a top view) has world x to the right.
    """
    forward = -direction / np.linalg.norm(direction)
    right = np.cross(forward, [0.0, 0.0, 1.0])
    if np.linalg.norm(right) < 1e-9:          # looking straight down or up: x to the right
        right = np.array([1.0, 0.0, 0.0])
    right /= np.linalg.norm(right)
    return right, np.cross(right, forward), forward


def _ortho_camera(points: np.ndarray, direction: np.ndarray):
    """Orthographic side view: target, camera offset, half width and height of the view, far plane [m]."""
    lo, hi = points.min(axis=0), points.max(axis=0)
    target = 0.5 * (lo + hi)
    right, up, forward = _view_basis(direction)
    rel = points - target
    half_w = _ORTHO_MARGIN * max(float(np.max(np.abs(rel @ right))), 0.05)
    half_h = _ORTHO_MARGIN * max(float(np.max(np.abs(rel @ up))), 0.05)
    extent = float(np.max(hi - lo))
    d = float(np.max(-(rel @ forward))) + max(1.0, extent)  # everything in front of the camera
    return target, d * direction / np.linalg.norm(direction), half_w, half_h, 2.0 * d + 2.0 * extent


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
    right, up, forward = _view_basis(direction)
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


def _record(trajs: list[_Entry], offsets, fps, max_frames, colors, loop, camera="auto"):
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
    side = _choose_view(trajs, camera)
    if offsets is None:
        offsets = _auto_offsets(boxes, _view_basis(_VIEW_DIRECTION if side is None else side)[0])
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

    view = _set_camera(vis, mtf, np.vstack(view_points), side)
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
        **view,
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


def _choose_view(trajs: list[_Entry], camera: str) -> np.ndarray | None:
    """The side-view direction (``camera`` "auto" or "side") or None (perspective view)."""
    if camera not in ("auto", "side", "perspective"):
        raise VizInputError(f"camera must be 'auto', 'side' or 'perspective', got {camera!r}")
    if camera == "perspective":
        return None
    dirs = [side_view_direction(e.model, e.Q[0]) for e in trajs]
    if all(d is not None for d in dirs) and all(np.allclose(d, dirs[0], atol=1e-6) for d in dirs):
        return dirs[0]
    if camera == "side":
        raise VizInputError("camera='side' needs a planar machine (all revolute axes parallel, prismatic "
                            "axes in the plane, plane not horizontal) in every trajectory; use camera='auto'")
    return None


def _set_camera(vis, mtf, points: np.ndarray, side: np.ndarray | None) -> dict:
    """Aim meshcat's default camera at ``points`` (world frame, m); returns the page's camera metadata.

    ``side`` None: the perspective camera from :data:`_VIEW_DIRECTION`. Otherwise an
    orthographic camera looking along ``-side`` (the plane normal of a planar machine); the page
    script keeps the view centred and the scene inside it when the window's aspect changes.
    """
    import meshcat.geometry as mg

    if side is None:
        target, cam_offset, far = _camera(points)
        view = {"camera": "perspective", "view_direction": (_VIEW_DIRECTION / np.linalg.norm(_VIEW_DIRECTION)).tolist()}
    else:
        target, cam_offset, half_w, half_h, far = _ortho_camera(points, side)
        vis["/Cameras/default/rotated"].set_object(
            mg.OrthographicCamera(-half_w, half_w, half_h, -half_h, 0.01, float(far)))
        view = {"camera": "side", "view_direction": side.tolist(), "ortho": {"half_width": half_w,
                                                                               "half_height": half_h}}
    cam = vis["/Cameras/default/rotated/<object>"]
    # The camera lives in meshcat's y-up "rotated" frame, which is three.js's world frame:
    # world (X, Y, Z) -> (X, Z, -Y). The page script points the orbit controls at the target.
    pos = target + cam_offset
    cam.set_property("position", [float(pos[0]), float(pos[2]), float(-pos[1])])
    cam.set_property("far", float(far))
    view["camera_target"] = [float(target[0]), float(target[2]), float(-target[1])]
    return view
