"""Cases layer: design runs that join the multibody and control layers.

Data flow (thesis chapter 4)::

    pipeline_spec (PipelineSpec from a pipelines/*.toml file)
        -> casestudy (mechanism + operating point + linear model per parameter value)
        -> machine_plant (weighted generalized plant, scaling, balancing)
        -> pipeline (nominal, robust and IROD designs, certified)
        -> scenario + simulate (nonlinear closed loop on the Pinocchio model, metrics)

:mod:`~irod_mb.cases.hydraulic` is thesis chapter 5 (robust feedback
linearization of a hydraulic actuator), built on :mod:`irod_mb.rfl`.
"""

__all__: list[str] = []
