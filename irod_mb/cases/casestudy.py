"""A case study's models: the machine's generalized plant at any parameter values.

:class:`CaseStudy` holds a pipeline spec and its mechanism and answers
"what is the plant, and its derivative with respect to the uncertain
parameter, at these parameter values?" (:meth:`CaseStudy.model_at`). Each
call re-solves the operating point and re-linearizes, keeping the nominal
coordinate partition (so states mean the same at every parameter value and
the derivatives are meaningful). Time spent is accumulated per stage in
:attr:`CaseStudy.timing`.
"""

from __future__ import annotations

import dataclasses
import time
from collections import defaultdict

import numpy as np

from irod_mb.cases.machine_plant import (
    balancing_transform,
    machine_plant,
    machine_plant_derivative,
    transform_states,
)
from irod_mb.cases.pipeline_spec import PipelineSpec
from irod_mb.control.plant import GeneralizedPlant
from irod_mb.multibody.derivatives import ParameterDerivative, parameter_derivative
from irod_mb.multibody.linearize import LinearModel, linearize
from irod_mb.multibody.mechanism import Mechanism, load_mechanism
from irod_mb.multibody.operating import OperatingPoint, find_operating_point

__all__ = ["CaseModel", "CaseStudy", "with_parameters"]


@dataclasses.dataclass(frozen=True)
class CaseModel:
    """The machine at one set of parameter values.

    Attributes
    ----------
    params : dict
        Parameter values (``name -> value``) that differ from the spec's nominal.
    mech : Mechanism
        A copy with ``params`` applied.
    op : OperatingPoint
    lm : LinearModel
    plant : GeneralizedPlant
        Scaled controls (see :func:`irod_mb.cases.machine_plant.control_scales`).
    dplant : GeneralizedPlant
        ``dG/dp`` of the uncertain parameter.
    deriv : ParameterDerivative
    transform : tuple of ndarray or None
        ``(T, T_inv)`` of the state coordinates ``x = T x'`` of ``plant``.
    """

    params: dict
    mech: Mechanism
    op: OperatingPoint
    lm: LinearModel
    plant: GeneralizedPlant
    dplant: GeneralizedPlant
    deriv: ParameterDerivative
    transform: tuple | None = None


def with_parameters(mech: Mechanism, params: dict) -> Mechanism:
    """A copy of ``mech`` with ``params`` (``name -> value``) set; each value is validated.

    Parameters
    ----------
    mech : Mechanism
        Left unchanged.
    params : dict
        ``parameter name -> value`` (parameter units).
    """
    m = mech.copy()
    for k, v in params.items():
        m.set_parameter(k, float(v))
    return m


class CaseStudy:
    """Models of a pipeline's machine (see the module docstring).

    Parameters
    ----------
    spec : PipelineSpec
    mech : Mechanism, optional
        Default: loaded from ``spec.mechanism_path``.
    balance : bool
        Return plants in balanced state coordinates
        (:func:`irod_mb.cases.machine_plant.balancing_transform`), each with its own
        transformation (plant and derivative share it).
    """

    def __init__(self, spec: PipelineSpec, mech: Mechanism | None = None, balance: bool = True):
        self.spec = spec
        self.balance = balance
        self.mech = mech if mech is not None else load_mechanism(spec.mechanism_path)
        self.timing: dict[str, float] = defaultdict(float)
        self.nominal = dict(self.mech.parameters)
        t0 = time.perf_counter()
        op = find_operating_point(self.mech)
        self.partition = linearize(self.mech, op).partition
        self.timing["linearize"] += time.perf_counter() - t0

    def mechanism_at(self, params: dict) -> Mechanism:
        """A copy of the mechanism with ``params`` applied (validated by the mechanism).

        Parameters
        ----------
        params : dict
            ``parameter name -> value`` (parameter units).
        """
        return with_parameters(self.mech, params)

    def model_at(self, params: dict | None = None, transform: tuple | None = None) -> CaseModel:
        """Operating point, linear model, plant and plant derivative at ``params``.

        ``transform`` reuses given state coordinates ``(T, T_inv)`` (e.g. the
        nominal plant's, so the models of a robust design share them);
        default: the plant's own balanced coordinates.

        Parameters
        ----------
        params : dict, optional
            ``parameter name -> value``; default the nominal values.
        transform : tuple, optional
            ``(T, T_inv)`` state transformation applied to the plants (default: balance this plant).
        """
        params = dict(params or {})
        t0 = time.perf_counter()
        m = self.mechanism_at(params)
        op = find_operating_point(m)
        lm = linearize(m, op, partition=self.partition)
        d = parameter_derivative(m, self.spec.uncertain_parameter, op=op, partition=self.partition)
        self.timing["linearize"] += time.perf_counter() - t0
        plant = machine_plant(self.spec, lm)
        dplant = machine_plant_derivative(self.spec, lm, d)
        if self.balance:
            T, Ti = balancing_transform(plant) if transform is None else transform
            plant, dplant = transform_states(plant, T, Ti), transform_states(dplant, T, Ti)
            transform = (T, Ti)
        return CaseModel(params, m, op, lm, plant, dplant, d, transform)

    def uncertain_grid(self, n: int, center: dict | None = None) -> np.ndarray:
        """``n`` equally spaced values of the uncertain parameter around its value at ``center``.

        Parameters
        ----------
        n : int
            Number of values.
        center : dict, optional
            Parameter values the grid is centred on (default nominal).
        """
        p = self.spec.uncertain_parameter
        c = (center or {}).get(p, self.nominal[p])
        lo, hi = self.spec.uncertain_range(c)
        return np.linspace(lo, hi, int(n))
