"""Side view of a mechanism's pose in its plane of motion, with its named parts labelled.

:func:`pose_markers` reads off a :class:`~irod_mb.multibody.mechanism.Mechanism`
at a configuration where each named part of its spec sits (world frame):

* every moving joint (revolute or prismatic) at its joint frame's origin;
* every ``[[loop]]`` closure at its two anchor points (they coincide on an
  assembled pose);
* every ``[[sensor]]`` at the joint or frame it reads (a distance sensor: both frames);
* every ``[[actuator]]``: a prismatic force as the segment from the joint's
  zero-stroke point to the moving frame (a cylinder: barrel pin to rod end), a
  joint torque at its joint, a point-to-point force between its two frames.

:func:`side_view_plot` projects the visual geometry (the bounding box of each
object, filled) and the markers onto the plane of motion: for a planar
machine the plane normal to the common revolute axis (:func:`viz._scene.plane_normal`),
seen from the side the animation's camera looks from; otherwise the spec's
``planar`` plane or the world x-z plane.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from viz._scene import _VIEW_DIRECTION, _local_corners, _view_basis, plane_normal
from viz.errors import VizInputError
from viz.items import Figure

__all__ = ["PoseMarker", "pose_markers", "side_view_plot", "view_plane"]

#: Marker style per kind: (matplotlib marker, colour, label prefix).
_STYLE = {
    "revolute": ("o", "#1f4e9c", ""),
    "prismatic": ("s", "#1f4e9c", ""),
    "loop": ("X", "#c0392b", "loop "),
    "sensor": ("D", "#16813b", "sensor "),
    "actuator": ("^", "#d35400", "actuator "),
}
#: Marker sizes (points) and drawing order: hollow markers around the joints they sit on.
_SIZE = {"revolute": 5, "prismatic": 5, "loop": 9, "sensor": 12, "actuator": 8}
_ZORDER = {"revolute": 5, "prismatic": 5, "loop": 4, "sensor": 3, "actuator": 4}
#: Markers closer than this fraction of the scene's size share one stack of labels.
_CLUSTER = 0.015


@dataclass(frozen=True)
class PoseMarker:
    """One labelled part of a mechanism at a pose.

    Attributes
    ----------
    kind : str
        ``"revolute"``, ``"prismatic"`` (joints), ``"loop"``, ``"sensor"`` or ``"actuator"``.
    name : str
        The joint, loop, sensor or actuator name of the spec.
    points : numpy.ndarray, shape (k, 3)
        World positions [m]: one point, or the ends of a segment (k = 2).
    """

    kind: str
    name: str
    points: np.ndarray


def _joint_kind(model, jid: int) -> str:
    return "revolute" if model.joints[jid].shortname().startswith("JointModelR") else "prismatic"


def pose_markers(mech, q: np.ndarray) -> list[PoseMarker]:
    """Where each joint, loop anchor, sensor and actuator of ``mech`` is at ``q``.

    Parameters
    ----------
    mech : irod_mb.multibody.mechanism.Mechanism
        The mechanism (its spec names the loops, sensors and actuators).
    q : ndarray, shape (nq,)
        Configuration [m, rad].

    Returns
    -------
    list of PoseMarker
        Joints (in ``mech.joint_names`` order), then loops, sensors and actuators in spec order.
    """
    import pinocchio as pin

    model = mech.model
    data = model.createData()
    pin.framesForwardKinematics(model, data, np.asarray(q, dtype=float))

    def at_joint(name):
        return np.asarray(data.oMi[model.getJointId(name)].translation)[None, :]

    def at_frame(name):
        return np.asarray(data.oMf[mech.frame_id(name)].translation)[None, :]

    out = [PoseMarker(_joint_kind(model, model.getJointId(j)), j, at_joint(j)) for j in mech.joint_names]
    for name, pts in mech.loop_anchor_positions(q).items():   # the two anchor points of each loop
        out.append(PoseMarker("loop", name, pts))
    for s in mech.spec.sensors:
        if s.type == "joint":
            pts = at_joint(s.joint)
        elif s.type == "distance":
            pts = np.vstack([at_frame(s.frame_a), at_frame(s.frame_b)])
        else:
            pts = at_frame(s.frame)
        out.append(PoseMarker("sensor", s.name, pts))
    for a in mech.spec.actuators:
        if a.type == "prismatic_force":
            jid = model.getJointId(a.joint)
            start = (data.oMi[model.parents[jid]] * model.jointPlacements[jid]).translation
            pts = np.vstack([np.asarray(start), at_joint(a.joint)])
        elif a.type == "joint_torque":
            pts = at_joint(a.joint)
        else:
            pts = np.vstack([at_frame(a.frame_a), at_frame(a.frame_b)])
        out.append(PoseMarker("actuator", a.name, pts))
    return out


def view_plane(model, q: np.ndarray, plane_rows: Sequence[int] | None = None) -> tuple[np.ndarray, str]:
    """Direction the side view looks from (unit, world) and how it was chosen.

    Parameters
    ----------
    model : pinocchio.Model
        Kinematic tree.
    q : ndarray, shape (nq,)
        Configuration [m, rad].
    plane_rows : sequence of int, optional
        The spec's ``planar`` rows (``(0, 2)`` for ``planar = "xz"``), used when the
        joints do not define a plane.

    Returns
    -------
    direction : ndarray, shape (3,)
        From the scene towards the viewer.
    how : str
        A short note for the caption.
    """
    n = plane_normal(model, q)
    if n is not None:
        return n, "plane normal to the common revolute axis"
    if plane_rows is not None and len(plane_rows) == 2:
        n = np.zeros(3)
        n[({0, 1, 2} - set(plane_rows)).pop()] = 1.0
        n = -n if n @ _VIEW_DIRECTION < 0 else n
        return n, "not planar by its joints: projected onto the spec's planar plane"
    return np.array([0.0, -1.0, 0.0]), "not planar: projected onto the world x-z plane"


def _hull(points: np.ndarray) -> np.ndarray:
    """Convex hull (counterclockwise) of 2-D points (Andrew's monotone chain)."""
    pts = sorted(set(map(tuple, np.round(points, 12))))
    if len(pts) < 3:
        return np.array(pts)

    def turn(o, a, b):   # z of (a - o) x (b - o): > 0 for a left turn
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    def half(seq):
        h = []
        for p in seq:
            while len(h) >= 2 and turn(h[-2], h[-1], p) <= 0:
                h.pop()
            h.append(p)
        return h

    lower, upper = half(pts), half(reversed(pts))
    return np.array(lower[:-1] + upper[:-1])


def _geometry_outlines(model, visual_model, q, right, up):
    """Projected outline (hull of the bounding-box corners) and RGBA colour of every visual object."""
    import pinocchio as pin

    data, gdata = model.createData(), visual_model.createData()
    pin.forwardKinematics(model, data, np.asarray(q, dtype=float))
    pin.updateGeometryPlacements(model, data, visual_model, gdata)
    out = []
    for j, g in enumerate(visual_model.geometryObjects):
        M = gdata.oMg[j]
        world = _local_corners(g) @ np.asarray(M.rotation).T + np.asarray(M.translation)
        color = np.clip(np.asarray(g.meshColor, dtype=float).reshape(4), 0.0, 1.0)
        out.append((_hull(np.c_[world @ right, world @ up]), color))
    return out


def _annotate(ax, labels) -> None:
    """Label every marker; labels of markers at (nearly) one point are stacked, one line each."""
    if not labels:
        return
    pts = np.array([p for p, _, _ in labels])
    tol = _CLUSTER * max(float(np.max(np.ptp(pts, axis=0))), 1e-3)
    anchors: list[np.ndarray] = []
    count: list[int] = []
    for p, text, color in labels:
        k = next((i for i, a in enumerate(anchors) if np.linalg.norm(p - a) <= tol), None)
        if k is None:
            anchors.append(p)
            count.append(0)
            k = len(anchors) - 1
        ax.annotate(text, anchors[k], xytext=(7, 5 - 9 * count[k]), textcoords="offset points", fontsize=7,
                    color=color, zorder=6)
        count[k] += 1


def _axis_label(v: np.ndarray) -> str:
    """``x [m]`` for a world axis, else ``along (a, b, c) [m]``."""
    for k, name in enumerate("xyz"):
        if abs(abs(v[k]) - 1.0) < 1e-12:
            return f"{'-' if v[k] < 0 else ''}{name} [m]"
    r = np.round(v, 3) + 0.0
    return f"along ({r[0]:g}, {r[1]:g}, {r[2]:g}) [m]"


def side_view_plot(model, visual_model, q: np.ndarray, markers: Sequence[PoseMarker], *,
                   direction: np.ndarray | None = None, title: str = "", caption: str = "",
                   figsize=(9.0, 6.5)) -> Figure:
    """Projection of a pose onto its plane of motion, with the markers labelled.

    Parameters
    ----------
    model : pinocchio.Model
        Kinematic tree.
    visual_model : pinocchio.GeometryModel
        Its visual geometry (each object is drawn as the outline of its bounding box).
    q : ndarray, shape (nq,)
        Configuration [m, rad].
    markers : sequence of PoseMarker
        From :func:`pose_markers`.
    direction : ndarray, shape (3,), optional
        From the scene towards the viewer (default: :func:`view_plane`).
    title, caption : str
        Axes title; caption under the figure.
    figsize : (float, float)
        Figure size [in].

    Returns
    -------
    Figure
        Axes in metres along the view's right and up directions (world x and z for the
        shipped x-z machines; x and y for a view along z), equal scale.

    Raises
    ------
    VizInputError
        ``direction`` is not a finite non-zero 3-vector.
    """
    from matplotlib.figure import Figure as MplFigure

    d = view_plane(model, q)[0] if direction is None else np.asarray(direction, dtype=float)
    if d.shape != (3,) or not np.all(np.isfinite(d)) or np.linalg.norm(d) == 0.0:
        raise VizInputError(f"side view direction must be a finite non-zero 3-vector, got {d}")
    right, up, _ = _view_basis(d)
    fig = MplFigure(figsize=figsize, layout="constrained")
    ax = fig.subplots()
    for outline, color in _geometry_outlines(model, visual_model, q, right, up):
        if len(outline) >= 3:
            ax.fill(outline[:, 0], outline[:, 1], color=color[:3], alpha=0.25, lw=0.6, ec=color[:3])
    seen: set[str] = set()
    labels = []
    for m in markers:
        marker, color, prefix = _STYLE[m.kind]
        xy = np.c_[m.points @ right, m.points @ up]
        if len(xy) == 2 and np.linalg.norm(xy[1] - xy[0]) > 1e-9:
            ax.plot(xy[:, 0], xy[:, 1], "-", color=color, lw=2.2 if m.kind == "actuator" else 1.0, alpha=0.8)
        group = {"revolute": "revolute joint", "prismatic": "prismatic joint"}.get(m.kind, m.kind)
        ax.plot(xy[-1, 0], xy[-1, 1], marker, zorder=_ZORDER[m.kind], ms=_SIZE[m.kind], mec=color,
                mfc=color if m.kind in ("revolute", "prismatic") else "none", mew=1.4,
                label=None if group in seen else group)
        seen.add(group)
        labels.append((xy[-1], prefix + m.name, color))
    _annotate(ax, labels)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel(_axis_label(right))
    ax.set_ylabel(_axis_label(up))
    ax.grid(True, alpha=0.3)
    if seen:
        ax.legend(loc="best", fontsize="small")
    if title:
        ax.set_title(title)
    return Figure(fig, caption)
