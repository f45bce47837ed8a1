"""Mixed H2/H-infinity fixed-order design of a (sensitivity-augmented) loop.

Two forms, on channel subsets of the closed loop ``T(theta)`` from ``w`` to
``z`` (the augmented loop of eq. 3.6 when derivative plants are given):

- ``constrained``: minimize ``||T_2||_2`` subject to ``||T_inf||_inf <= level``,
  by a log barrier ``J_2 - mu log(1 - ||T_inf||_inf / level)`` whose weight
  ``mu`` falls in stages (each stage warm-started; the gap to the
  constrained optimum is at most ``mu``). Iterates stay strictly inside the
  level, so a start must already meet it (an H-infinity design does when the
  level is above its gamma).
- ``weighted``: minimize ``||T_2||_2^2 + weight ||T_inf||_inf^2``.
- ``h2``: minimize ``||T_2||_2`` alone (the H2 design of a channel subset,
  from the given starts; the H-infinity norm of ``T_inf`` is reported).

``T_2`` must have no feedthrough for any controller: with ``proper=True``
(``Dc`` free) the H2 channels must be ones that ``D12 Dc D21`` does not
reach (e.g. a disturbance that no sensor sees directly). The
H-infinity part is nonsmooth; its gradient at the peak frequency ``w*`` with
singular vectors ``(u, v)`` is ``Re(u^H dG(j w*) v)``, ``dG = C R dA R B +
dC R B + C R dB``, ``R = (j w* I - A)^-1`` (HIFOO's approach: BFGS still
makes progress on such functions). The returned design's H2 norm and
H-infinity norm are both certified, and the level is checked on the
certified value.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import numpy as np

from irod_mb.control.h2norm import H2NormResult, h2_norm_certified
from irod_mb.control.norms import NormResult, hinf_norm_certified
from irod_mb.control.plant import GeneralizedPlant
from irod_mb.control.sensitivity import Controller
from irod_mb.control.synthesis.h2_local import AffineLoop, affine_loop, default_min_decay, descend, h2_cost
from irod_mb.errors import CertificateError, InputError, SolverError
from irod_mb.parallel import map_ordered

__all__ = ["Channels", "MixedDesign", "mixed_design"]


@dataclasses.dataclass(frozen=True)
class Channels:
    """A channel subset of the closed loop.

    Attributes
    ----------
    w : tuple of int or None
        Input indices (from 0); ``None``: all inputs.
    z : tuple of int or None
        Output indices (from 0); ``None``: all outputs.
    """

    w: tuple[int, ...] | None = None
    z: tuple[int, ...] | None = None

    def indices(self, nw: int, nz: int) -> tuple[list[int], list[int]]:
        """The input and output indices of this subset.

        Parameters
        ----------
        nw : int
            Number of loop inputs.
        nz : int
            Number of loop outputs.

        Returns
        -------
        tuple of (list of int, list of int)
        """
        w = list(range(nw)) if self.w is None else [int(i) for i in self.w]
        z = list(range(nz)) if self.z is None else [int(i) for i in self.z]
        if not w or not z or max(w) >= nw or max(z) >= nz or min(w + z) < 0:
            raise InputError(f"channel subset w={self.w}, z={self.z} is out of range: the loop has "
                             f"{nw} inputs and {nz} outputs (indices from 0)")
        return w, z


def _subloop(loop: AffineLoop, ch: Channels) -> AffineLoop:
    w, z = ch.indices(loop.B0.shape[1], loop.C0.shape[0])
    return dataclasses.replace(loop, B0=loop.B0[:, w], C0=loop.C0[z, :], D0=loop.D0[np.ix_(z, w)],
                               JB=loop.JB[:, :, w], JC=loop.JC[:, z, :], JD=loop.JD[:, z][:, :, w])


def hinf_cost(loop: AffineLoop, theta: np.ndarray, min_decay: float) -> tuple[float, np.ndarray | None]:
    """``||T||_inf`` and its gradient at the peak; ``(inf, None)`` without the margin.

    Parameters
    ----------
    loop : AffineLoop
    theta : ndarray, shape (ntheta,)
    min_decay : float
        Required margin, 1/s.

    Returns
    -------
    tuple of (float, ndarray or None)
    """
    A, B, C = loop.matrices(theta)
    if not np.all(np.isfinite(A)) or np.max(np.linalg.eigvals(A).real) > -min_decay:
        return math.inf, None
    D = loop.feedthrough(theta)
    try:
        res = hinf_norm_certified((A, B, C, D), fast=True)
    except CertificateError:
        return math.inf, None
    if not math.isfinite(res.omega):  # the peak is at infinite frequency: only D matters
        R = np.zeros((A.shape[0], A.shape[0]), dtype=complex)
    else:
        R = np.linalg.inv(1j * res.omega * np.eye(A.shape[0]) - A)
    U, _, Vh = np.linalg.svd(C @ R @ B + D)
    u, v = U[:, 0], Vh[0].conj()
    a, b = u.conj() @ C @ R, R @ B @ v
    grad = (np.einsum("i,kij,j->k", a, loop.JA, b) + np.einsum("i,kij,j->k", u.conj(), loop.JC, b)
            + np.einsum("i,kij,j->k", a, loop.JB, v) + np.einsum("i,kij,j->k", u.conj(), loop.JD, v)).real
    return float(res.value), grad


@dataclasses.dataclass(frozen=True)
class _Problem:
    h2: AffineLoop
    hinf: AffineLoop
    mode: str
    level: float
    weight: float
    min_decay: float

    def cost(self, theta: np.ndarray, mu: float) -> tuple[float, np.ndarray | None]:
        J2, g2 = h2_cost(self.h2, theta, self.min_decay)
        if g2 is None or self.mode == "h2":
            return J2, g2
        gi, ggi = hinf_cost(self.hinf, theta, self.min_decay)
        if ggi is None:
            return math.inf, None
        if self.mode == "weighted":
            return J2 + self.weight * gi * gi, g2 + 2 * self.weight * gi * ggi
        slack = 1.0 - gi / self.level
        if slack <= 0:
            return math.inf, None
        return J2 - mu * math.log(slack), g2 + mu / (slack * self.level) * ggi


def _bfgs(prob: _Problem, theta: np.ndarray, mu: float, maxiter: int):
    theta, f, _ = descend(lambda th: prob.cost(th, mu), theta, maxiter, ftol=1e-10)
    return theta, f


def _run_start(args) -> tuple[np.ndarray, float]:
    prob, theta, maxiter = args
    if prob.mode in ("weighted", "h2"):
        return _bfgs(prob, theta, 0.0, maxiter)
    J2 = h2_cost(prob.h2, theta, prob.min_decay)[0]
    if not math.isfinite(J2):
        return theta, math.inf
    mu = 1e-2 * J2
    for _stage in range(4):  # mu: 1e-2, 1e-4, 1e-6, 1e-8 of the start's J2
        theta, _ = _bfgs(prob, theta, mu, maxiter)
        mu *= 1e-2
    return theta, prob.cost(theta, 0.0)[0]


@dataclasses.dataclass(frozen=True)
class MixedDesign:
    """A mixed H2/H-infinity design.

    Attributes
    ----------
    controller : Controller
        Strictly proper, of the requested order.
    h2 : H2NormResult
        Certified H2 norm of the H2 channels.
    hinf : NormResult
        Certified H-infinity norm of the H-infinity channels.
    mode : str
        ``"constrained"``, ``"weighted"`` or ``"h2"``.
    level : float
        The H-infinity level (constrained mode; ``nan`` otherwise).
    start_values : tuple of float
        Objective reached from each start (``inf``: infeasible start).
    """

    controller: Controller
    h2: H2NormResult
    hinf: NormResult
    mode: str
    level: float
    start_values: tuple[float, ...]


def _check_mode(mode: str, level: float | None, weight: float | None) -> tuple[float, float]:
    if mode == "constrained":
        if level is None or not (math.isfinite(level) and level > 0):
            raise InputError(f"a constrained mixed design needs a finite H-infinity level > 0, got {level!r}")
        return float(level), math.nan
    if mode == "weighted":
        if weight is None or not (math.isfinite(weight) and weight >= 0):
            raise InputError(f"a weighted mixed design needs a finite weight >= 0, got {weight!r}")
        return math.nan, float(weight)
    if mode == "h2":
        return math.nan, math.nan
    raise InputError(f"mixed design mode must be 'constrained', 'weighted' or 'h2', got {mode!r}")


def mixed_design(plant: GeneralizedPlant, order: int, starts: Sequence[Controller], *,
                 dplants: Sequence[GeneralizedPlant] = (), weights: Sequence | None = None,
                 h2_channels: Channels = Channels(), hinf_channels: Channels = Channels(),
                 mode: str = "constrained", level: float | None = None, weight: float | None = None,
                 proper: bool = False, min_decay: float | None = None, maxiter: int = 200,
                 executor=None) -> MixedDesign:
    """Fixed-order mixed H2/H-infinity design from the given starts (best kept, certified).

    Parameters
    ----------
    plant : GeneralizedPlant
        ``D22 = 0``; ``D11`` zero on the H2 channels.
    order : int
        Controller order (``1 <= order``).
    starts : sequence of Controller
        Starts of this order (strictly proper unless ``proper``); in constrained mode at least one must meet the level
        (e.g. the H-infinity design, with :func:`~irod_mb.control.synthesis.h2_local.h2_fixed_order`'s
        controller as a second start).
    dplants, weights
        Sensitivity augmentation (eq. 3.6) as in :func:`~irod_mb.control.sensitivity.sensitivity_augment`;
        channel indices then refer to the augmented loop's ``w`` and ``[z; z_b]``.
    h2_channels, hinf_channels : Channels
        The subsets measured by each norm (default: all channels).
    mode : {"constrained", "weighted", "h2"}
    level : float, optional
        H-infinity level (constrained mode).
    weight : float, optional
        Weight of ``||T_inf||_inf^2`` (weighted mode).
    proper : bool
        Let ``Dc`` vary too (starts may then have ``Dc != 0``).
    min_decay : float, optional
        Stability margin, 1/s (default 1e-6 of the plant's fastest mode).
    maxiter : int
        BFGS iterations per start and barrier stage.
    executor : concurrent.futures.Executor, optional
        Runs the starts (default: a process pool).

    Returns
    -------
    MixedDesign

    Raises
    ------
    InputError
        Bad mode, level, weight, channels or order.
    SolverError
        No start is feasible, or the certified result misses the level.
    """
    level_, weight_ = _check_mode(mode, level, weight)
    if not starts:
        raise InputError("a mixed design needs at least one strictly proper start of the requested order")
    min_decay = default_min_decay(plant) if min_decay is None else float(min_decay)
    loop = affine_loop(plant, int(order), dplants, weights, proper=proper)
    h2_loop = _subloop(loop, h2_channels)
    if h2_loop.has_feedthrough():
        raise InputError(f"{plant.name}: the H2 channels have a direct term from w to z (D11, or D12 Dc D21 "
                         "with a proper controller): their H2 norm is infinite; choose other channels or "
                         "proper=False")
    prob = _Problem(h2_loop, _subloop(loop, hinf_channels), mode, level_, weight_, min_decay)
    results = map_ordered(_run_start, [(prob, loop.theta(K), maxiter) for K in starts], executor)
    fs = [r[1] for r in results]
    k = int(np.argmin(fs))
    if not math.isfinite(fs[k]):
        raise SolverError(f"{plant.name}: no start meets the H-infinity level {level_:g} with margin "
                          f"{min_decay:g} 1/s; start from an H-infinity design whose gamma is below the level")
    return _certify(prob, loop.controller(results[k][0]), results[k][0], tuple(fs))


def _certify(prob: _Problem, K: Controller, theta: np.ndarray, fs: tuple[float, ...]) -> MixedDesign:
    A, B, C = prob.h2.matrices(theta)
    h2 = h2_norm_certified((A, B, C, np.zeros((C.shape[0], B.shape[1]))), rtol=1e-6, min_decay=prob.min_decay)
    A, B, C = prob.hinf.matrices(theta)
    hinf = hinf_norm_certified((A, B, C, prob.hinf.feedthrough(theta)))
    if prob.mode == "constrained" and hinf.value * (1 - hinf.rtol) > prob.level:
        raise SolverError(f"mixed design: certified H-infinity norm {hinf.value:.6g} is above the level "
                          f"{prob.level:.6g}")
    return MixedDesign(K, h2, hinf, prob.mode, prob.level, fs)
