"""One HTML page of a mechanism's pose: the meshcat scene and the labelled side view (``irod view``).

The 3-D scene is the animation page of :mod:`viz.animation` with a single
frame (same camera: the side view for planar machines); the side view of
:mod:`viz.side_view` is embedded in the same file as a PNG data URL, in a
panel on the right, with a table of the pose. The file opens from disk
(``file://``) in any WebGL browser; no server runs.
"""

from __future__ import annotations

import base64
import html
import os
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from viz._files import write_text_atomic
from viz.animation import build_animation_html
from viz.side_view import pose_markers, side_view_plot, view_plane

__all__ = ["GENERATOR", "build_pose_page", "write_pose_page"]

#: ``<meta name="generator">`` of every page written here: ``irod view`` only replaces such files.
GENERATOR = "irod view"

_CSS = """
#meshcat-pane { width: 58vw !important; }
.dg.main { right: 42vw !important; }
#irod-side { position: absolute; top: 0; right: 0; width: 42vw; height: 100vh; overflow: auto;
  background: #fff; border-left: 1px solid #bbb; font-family: "DejaVu Sans", Arial, sans-serif;
  font-size: 13px; box-sizing: border-box; padding: 8px 10px; }
#irod-side img { width: 100%; height: auto; display: block; }
#irod-side table { border-collapse: collapse; margin-top: 6px; }
#irod-side td, #irod-side th { border-bottom: 1px solid #ddd; padding: 1px 8px; text-align: left; }
"""


def _table(rows: Mapping[str, str]) -> str:
    body = "".join(f"<tr><th>{html.escape(k)}</th><td>{html.escape(v)}</td></tr>" for k, v in rows.items())
    return f"<table>{body}</table>"


def build_pose_page(mech, q: np.ndarray, *, title: str = "", notes: Mapping[str, str] | None = None) -> str:
    """The pose page of ``mech`` at ``q`` as an HTML string (see the module docstring).

    Parameters
    ----------
    mech : irod_mb.multibody.mechanism.Mechanism
        The mechanism.
    q : ndarray, shape (nq,)
        Configuration [m, rad] (an operating point's ``q``).
    title : str
        Page title (default: the mechanism's name).
    notes : mapping of str to str, optional
        Rows of the table under the side view (e.g. parameter values, actuator forces).

    Returns
    -------
    str
        The complete HTML document.
    """
    q = np.asarray(q, dtype=float)
    title = title or f"{mech.name}: operating pose"
    doc, info = build_animation_html(mech.model, mech.visual_model, {mech.name: ([0.0], q[None, :])},
                                     title=title, caption="drag to rotate, scroll to zoom")
    direction, how = view_plane(mech.model, q, mech.spec.plane_rows)
    fig = side_view_plot(mech.model, mech.visual_model, q, pose_markers(mech, q), direction=direction,
                         title=f"{mech.name}: side view ({how})")
    png = base64.b64encode(fig.png()).decode("ascii")
    rows = {"joints": ", ".join(f"{j} = {q[mech.joint_index(j)]:.4g}" for j in mech.joint_names)}
    rows.update(notes or {})
    panel = (f'<div id="irod-side"><img id="irod-side-view" alt="side view of {html.escape(mech.name)}" '
             f'src="data:image/png;base64,{png}" '
             'onload="this.setAttribute(\'data-width\', String(this.naturalWidth))">'
             f"{_table(rows)}</div>\n")
    head = f'<meta name="generator" content="{GENERATOR}">\n<style>{_CSS}</style>\n</head>'
    doc = doc.replace("</head>", head, 1)
    return doc.replace('<div id="meshcat-pane"></div>', '<div id="meshcat-pane"></div>\n' + panel, 1)


def write_pose_page(path: str | os.PathLike, mech, q: np.ndarray, *, title: str = "",
                    notes: Mapping[str, str] | None = None) -> Path:
    """Write :func:`build_pose_page` to ``path`` atomically (parents created).

    Parameters
    ----------
    path : str or os.PathLike
        The HTML file.
    mech, q, title, notes
        As for :func:`build_pose_page`.

    Returns
    -------
    pathlib.Path
        The file written.
    """
    return write_text_atomic(path, build_pose_page(mech, q, title=title, notes=notes))
