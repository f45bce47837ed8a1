"""The optional fourth design of a case study: H2 or mixed H2/H-infinity at the IROD mechanism.

``[designs] objective`` in a pipeline file (:data:`OBJECTIVES`):

- ``"hinf"`` (default): the thesis's three designs only.
- ``"h2"``: at the IROD mechanism, the controller that minimizes the H2 norm
  of the sensitivity-augmented loop from ``h2_signals`` to ``h2_outputs``
  and their weighted sensitivities (random terrain or operator input, RMS
  tracking and control energy are H2 quantities).
- ``"mixed"``: at the IROD mechanism, the controller that minimizes the H2
  norm from ``h2_signals`` to ``h2_outputs`` of the nominal loop while the
  augmented H-infinity norm stays within ``mixed_level`` times IROD's
  (the trade the thesis's single H-infinity objective cannot make).

Both start from the IROD controller (order and ``Dc`` kept free), so the
H2 channels must have no direct term through ``D12 Dc D21``: a chosen
signal may not reach a measurement directly. :func:`check_objective`
refuses such a choice before any design.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from irod_mb.cases.pipeline_spec import PipelineError, PipelineSpec
from irod_mb.control.plant import GeneralizedPlant
from irod_mb.control.sensitivity import Controller
from irod_mb.control.synthesis.mixed import Channels, MixedDesign, mixed_design
from irod_mb.parallel import SerialExecutor

__all__ = ["OBJECTIVES", "ObjectiveDesign", "check_objective", "h2_channels", "objective_design", "read_objective"]


#: ``[designs] objective``: "hinf" (the thesis's designs only), or a fourth design at the IROD
#: mechanism started from the IROD controller: "h2" (H2 of the sensitivity-augmented loop on the
#: chosen channels) or "mixed" (H2 of the chosen nominal channels, augmented H-infinity norm within
#: ``mixed_level`` times IROD's).
OBJECTIVES = ("hinf", "h2", "mixed")


def read_objective(t, signals: list[str], outputs: list[str]) -> dict:
    """The ``objective`` keys of a pipeline's ``[designs]`` table (see :data:`OBJECTIVES`).

    Parameters
    ----------
    t : irod_mb.tomltable.Table
        The ``[designs]`` table (keys read are marked used).
    signals : list of str
        The pipeline's signal names.
    outputs : list of str
        Its performance output names.

    Returns
    -------
    dict
        ``kind``, ``h2_signals``, ``h2_outputs``, ``mixed_level``, ``iterations``.
    """
    kind = t.get("objective", str, default="hinf", choices=OBJECTIVES)
    sig = t.get("h2_signals", "strlist", default=list(signals))
    out = t.get("h2_outputs", "strlist", default=list(outputs))
    level = t.get("mixed_level", float, default=1.05, lo=1.0, hi=100.0)
    iters = t.get("objective_iterations", int, default=60, lo=1, hi=10_000)
    for name, given, known in (("h2_signals", sig, signals), ("h2_outputs", out, outputs)):
        bad = [g for g in given if g not in known]
        if bad or not given:
            raise t.err(f"'{name}' must name at least one of {known}, found {given!r}")
    return {"kind": kind, "h2_signals": list(sig), "h2_outputs": list(out), "mixed_level": float(level),
            "iterations": int(iters)}


@dataclasses.dataclass(frozen=True)
class ObjectiveDesign:
    """The fourth design's controller and what it optimized.

    Attributes
    ----------
    controller : Controller
        On the scaled controls of the synthesis plant.
    h2 : float
        Certified H2 norm of the H2 channels.
    hinf : float
        Certified H-infinity norm of the H-infinity channels (the whole augmented loop).
    objective : str
        What was minimized, in words.
    seconds : float
        Wall time of the design, s.
    """

    controller: Controller
    h2: float
    hinf: float
    objective: str
    seconds: float


def h2_channels(spec: PipelineSpec, plant: GeneralizedPlant, augmented: bool) -> Channels:
    """The loop channels of ``spec.objective``'s ``h2_signals`` and ``h2_outputs``.

    Parameters
    ----------
    spec : PipelineSpec
    plant : GeneralizedPlant
        The case's synthesis plant (its ``w_names`` and ``z_names``).
    augmented : bool
        Include the weighted sensitivity rows of the chosen outputs (``z`` then has
        ``2 nz`` rows: ``[z; W dz/db]``).

    Returns
    -------
    Channels
    """
    obj = spec.objective
    w = tuple(list(plant.w_names).index(s) for s in obj["h2_signals"])
    z = [list(plant.z_names).index(o) for o in obj["h2_outputs"]]
    if augmented:
        z += [plant.nz + i for i in z]
    return Channels(w=w, z=tuple(z))


def check_objective(spec: PipelineSpec, plant: GeneralizedPlant) -> None:
    """Refuse H2 channels with a direct term (before any design).

    Parameters
    ----------
    spec : PipelineSpec
    plant : GeneralizedPlant
        The synthesis plant at the nominal parameters.

    Raises
    ------
    PipelineError
        A chosen signal reaches a measurement (``D21``) or a chosen output directly (``D11``).
    """
    if spec.objective["kind"] == "hinf":
        return
    ch = h2_channels(spec, plant, augmented=False)
    w, z = list(ch.w), list(ch.z)
    if np.any(plant.D21[:, w]):
        bad = [plant.w_names[j] for j in w if np.any(plant.D21[:, j])]
        raise PipelineError(f"{spec.path}: [designs] h2_signals {bad} reach a measurement directly, so the "
                            "H2 norm is infinite for a controller with a direct term; choose disturbance "
                            "signals that no sensor sees directly")
    if np.any(plant.D11[np.ix_(z, w)]):
        raise PipelineError(f"{spec.path}: [designs] h2_outputs depend directly on h2_signals (D11 != 0): "
                            "their H2 norm is infinite; choose other outputs")


def objective_design(spec: PipelineSpec, plant: GeneralizedPlant, dplant: GeneralizedPlant,
                     irod_controller: Controller, irod_gamma: float) -> ObjectiveDesign:
    """The H2 or mixed design of ``spec.objective`` at the IROD mechanism, from the IROD controller.

    Parameters
    ----------
    spec : PipelineSpec
        ``spec.objective["kind"]`` is ``"h2"`` or ``"mixed"``.
    plant, dplant : GeneralizedPlant
        The synthesis plant and ``dG/db`` at the IROD mechanism.
    irod_controller : Controller
        The IROD design (the start; its order is kept).
    irod_gamma : float
        IROD's certified augmented gamma (the mixed level's reference).

    Returns
    -------
    ObjectiveDesign
    """
    obj = spec.objective
    t0 = time.perf_counter()
    common = dict(dplants=[dplant], weights=[spec.sensitivity_weight], proper=True, maxiter=obj["iterations"],
                  executor=SerialExecutor())
    sig, out = ", ".join(obj["h2_signals"]), ", ".join(obj["h2_outputs"])
    if obj["kind"] == "h2":
        r: MixedDesign = mixed_design(plant, irod_controller.nc, [irod_controller], mode="h2",
                                      h2_channels=h2_channels(spec, plant, augmented=True), **common)
        text = f"H2 of the sensitivity-augmented loop from {sig} to {out}"
    else:
        level = obj["mixed_level"] * irod_gamma
        r = mixed_design(plant, irod_controller.nc, [irod_controller], mode="constrained", level=level,
                         h2_channels=h2_channels(spec, plant, augmented=False), **common)
        text = (f"H2 from {sig} to {out}, augmented H-infinity norm <= {obj['mixed_level']:g} x IROD's "
                f"({level:.4g})")
    return ObjectiveDesign(r.controller, float(r.h2.value), float(r.hinf.value), text, time.perf_counter() - t0)
