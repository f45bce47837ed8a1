"""Built-in case studies run by ``irod run CASE`` (see :mod:`irod_mb.commands.run`).

Modules: :mod:`~irod_mb.cases.hydraulic` (thesis chapter 5: robust feedback
linearization of a hydraulic actuator).
"""

__all__: list[str] = []
