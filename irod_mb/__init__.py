"""irod_mb: Integrated Robust Optimal Design of controlled mechanisms.

Three layers, each a subpackage, in the order the method runs::

    irod_mb.multibody   URDF + loops -> Mechanism -> OperatingPoint -> LinearModel
    irod_mb.control     GeneralizedPlant -> sensitivity loop -> certified norm
                        -> synthesis (LMI, BMI) -> integrated design
    irod_mb.cases       pipelines: the harvester, excavator and hydraulic studies

plus :mod:`irod_mb.rfl` (robust feedback linearization, chapter 5),
:mod:`irod_mb.cli` (the ``irod`` command), and the shared
:mod:`irod_mb.errors` (one ``IrodError`` base), :mod:`irod_mb.parallel`
(the executor seam) and :mod:`irod_mb.progress`. A lower layer never imports
a higher one; nothing in ``irod_mb`` imports ``viz``.
"""

__version__ = "0.1.0"
