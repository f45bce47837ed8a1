"""irod_mb: Integrated Robust Optimal Design of controlled mechanisms.

The package follows the design pipeline, one concept per module::

    mechanism -> operating -> linearize -> plant -> sensitivity
              -> synthesis -> design -> simulate

See README.md (architecture section) for the map from the reference thesis
onto these modules.
"""

__version__ = "0.1.0"
