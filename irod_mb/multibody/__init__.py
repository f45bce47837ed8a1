"""Multibody layer: a URDF tree plus loop closures, down to a minimal linear model.

Data flow (thesis chapter 2)::

    spec (TOML + URDF) -> mechanism (Pinocchio model, loops, elements, parameters)
        -> operating (OperatingPoint: assembled pose in static equilibrium)
        -> linearize (LinearModel by coordinate partitioning)
        -> derivatives (d(A, B, C, D)/dp for a named parameter)

Nothing here imports :mod:`irod_mb.control` or :mod:`irod_mb.cases`.
"""
