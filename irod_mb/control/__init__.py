"""Control layer: generalized plants, sensitivity augmentation, norms, synthesis, integrated design.

Data flow (thesis chapter 3)::

    plant (GeneralizedPlant) -> sensitivity (augmented loop, eq. 3.6)
        -> norms (certified H-infinity norm) -> synthesis (LMI starts, local BMI)
        -> design (outer loop over mechanism parameters, eq. 3.35)

Nothing here imports :mod:`irod_mb.multibody` or :mod:`irod_mb.cases`: a plant is
plain matrices, whatever produced them.
"""
