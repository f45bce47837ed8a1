"""Visualization and reporting for irod_mb results (never imported by irod_mb).

Modules
-------
viz.animation
    :func:`~viz.animation.write_animation`: self-contained meshcat HTML
    animation of Pinocchio trajectories, side by side.
viz.report
    :func:`~viz.report.write_report`: self-contained HTML report (tables,
    embedded matplotlib figures).
viz.browser
    Headless Chromium screenshots of local HTML files and image checks.

Heavy dependencies (meshcat, matplotlib) are imported only when used.
"""

__all__ = ["animation", "browser", "report", "errors"]
