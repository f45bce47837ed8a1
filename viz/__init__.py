"""Visualization and reporting for irod_mb results (never imported by irod_mb).

Modules
-------
viz.animation
    :func:`~viz.animation.write_animation`: self-contained meshcat HTML
    animation of Pinocchio trajectories, side by side (side-view camera for
    planar machines).
viz.pose_page, viz.side_view
    ``irod view``: one page of a mechanism's pose (meshcat scene and a
    labelled side view in the plane of motion).
viz.report
    :func:`~viz.report.write_report`: self-contained HTML report (tables,
    embedded matplotlib figures); :mod:`viz.case_plots` computes the case
    report's tracked-output plot from the nonlinear runs.
viz.browser
    Headless Chromium screenshots of local HTML files and image checks.

Heavy dependencies (meshcat, matplotlib) are imported only when used.
"""

__all__ = ["animation", "browser", "report", "errors"]
