"""Certificates of designs: the closed loop rebuilt from the returned controller.

The closed loop is built independently of the optimizer's own LFT (through
:func:`irod_mb.control.sensitivity.sensitivity_closed_loop`), its stability checked
(spectral abscissa < 0) and its H-infinity norm computed by two methods and
confirmed by the Hamiltonian test (:mod:`irod_mb.control.norms`). A design whose
certificate fails is refused with :class:`~irod_mb.errors.CertificateError`.
"""

from __future__ import annotations

import dataclasses
from typing import Sequence

import numpy as np

from irod_mb.errors import CertificateError
from irod_mb.control.norms import NormResult, hamiltonian_test, hinf_norm_certified
from irod_mb.control.plant import GeneralizedPlant
from irod_mb.control.sensitivity import (Controller, closed_loop, sensitivity_closed_loop,
                                 spectral_abscissa)

__all__ = ["Certificate", "certify", "certify_models"]


@dataclasses.dataclass(frozen=True)
class Certificate:
    """Independent check of one controller on one or several (augmented) plants.

    Attributes
    ----------
    gamma : float
        Certified H-infinity norm (worst over models) of the closed loop
        from w to ``[z; z_b1; ...]``: ``gamma <= ||T|| < gamma (1 + rtol)``.
    spectral_abscissa : float
        Largest real part of the closed-loop poles (worst over models), 1/s.
    norms : tuple of NormResult
        Per model.
    refused_below : bool
        The Hamiltonian test refuses ``gamma (1 - tight)`` (tightness).
    tight : float
        Relative distance used for ``refused_below``.
    """

    gamma: float
    spectral_abscissa: float
    norms: tuple
    refused_below: bool
    tight: float


def certify_models(models: Sequence[tuple], controller: Controller, *, claimed: float | None = None,
                   claimed_rtol: float = 1e-6, tight: float = 1e-3) -> Certificate:
    """Certify ``controller`` on every ``(plant, dplants, weights)`` model.

    Parameters
    ----------
    models : sequence of (plant, dplants, weights)
    controller : Controller
    claimed : float, optional
        A bound the optimizer claims; refused if the certified norm exceeds
        ``claimed (1 + claimed_rtol)``.
    tight : float
        ``gamma (1 - tight)`` must be refused by the Hamiltonian test.

    Raises
    ------
    CertificateError
        Unstable closed loop, norm above the claim, or a failed tightness check.
    """
    norms, alphas, sys_worst, gworst = [], [], None, -np.inf
    for pl, dps, ws in models:
        T = sensitivity_closed_loop(pl, dps, controller, ws) if len(dps) else closed_loop(pl, controller)
        a = spectral_abscissa(np.asarray(T.A))
        alphas.append(a)
        if not a < 0:
            raise CertificateError(f"{pl.name}: closed loop is not stable (spectral abscissa "
                                   f"{a:.3g} >= 0); the design is refused")
        r: NormResult = hinf_norm_certified(T)
        norms.append(r)
        if r.value > gworst:
            gworst, sys_worst = r.value, T
    if not np.isfinite(gworst):
        raise CertificateError("closed-loop H-infinity norm is infinite; the design is refused")
    if claimed is not None and gworst > claimed * (1 + claimed_rtol):
        raise CertificateError(f"certified closed-loop norm {gworst:.8g} exceeds the optimizer's "
                               f"claim {claimed:.8g}; the design is refused")
    refused = not hamiltonian_test(sys_worst, gworst * (1 - tight))
    if not refused:
        raise CertificateError(f"tightness check failed: the Hamiltonian test accepts "
                               f"{gworst * (1 - tight):.8g} < certified norm {gworst:.8g}")
    return Certificate(float(gworst), float(max(alphas)), tuple(norms), refused, tight)


def certify(plant: GeneralizedPlant, dplants: Sequence[GeneralizedPlant], controller: Controller,
            weights=None, **kw) -> Certificate:
    """Certify ``controller`` on ``plant`` (and its sensitivity blocks); see :func:`certify_models`."""
    return certify_models([(plant, list(dplants), weights)], controller, **kw)
