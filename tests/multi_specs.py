"""Lift arm pipelines with two uncertain parameters, and one per parameter, for the design-space tests.

``lift_multi`` lists ``m_payload`` and ``LB`` as ``[[uncertain]]`` entries (their weights and
sensitivity steps in the entries); ``lift_m`` is the shipped lift arm (``m_payload`` alone) and
``lift_lb`` the same with ``LB`` alone, each with the entry's weight and step, so every
per-parameter quantity of ``lift_multi`` has a one-parameter pipeline to be compared with. All
keep the shipped two scenarios (``lift``, ``push``); ``lift_one`` has only ``lift``.
"""

from __future__ import annotations

import pathlib
import re

ROOT = pathlib.Path(__file__).resolve().parents[1]
M_STEP, LB_STEP = 5.0, 0.005            # kg, m: the sensitivity steps
M_WEIGHT, LB_WEIGHT = 150.0, 0.05       # kg, m: the sensitivity weights

_UNCERTAIN = re.compile(r"\[uncertain\].*?\n\n", re.S)
_ENTRIES = f"""[[uncertain]]
parameter = "m_payload"
half_range_relative = 0.3
weight = {M_WEIGHT}
grid_design = 3
grid_check = 7
sensitivity_step = {M_STEP}
[[uncertain]]
parameter = "LB"
half_range = 0.05
weight = {LB_WEIGHT}
grid_design = 3
grid_check = 5
sensitivity_step = {LB_STEP}

"""


def _base() -> str:
    text = (ROOT / "pipelines" / "liftarm.toml").read_text()
    text = text.replace('mechanism = "../urdf/liftarm.toml"', f'mechanism = "{ROOT / "urdf" / "liftarm.toml"}"')
    assert _UNCERTAIN.search(text) and "sensitivity_weight = 150.0" in text and "sensitivity_step = 5.0" in text
    return text


def write_specs(tmp_path: pathlib.Path) -> dict:
    """Write the four pipelines into ``tmp_path``; ``name -> path``."""
    base = _base()
    multi = re.sub(r"\nsensitivity_weight = 150.0[^\n]*", "", base)
    multi = re.sub(r"\nsensitivity_step = 5.0[^\n]*", "", multi)
    multi = _UNCERTAIN.sub(lambda _: _ENTRIES, multi)
    lb = _UNCERTAIN.sub(lambda _: '[uncertain]\nparameter = "LB"\nhalf_range = 0.05\ngrid_design = 3\n'
                                  'grid_check = 5\n\n', base)
    lb = lb.replace("sensitivity_weight = 150.0", f"sensitivity_weight = {LB_WEIGHT}")
    lb = re.sub(r"sensitivity_step = 5.0[^\n]*", f"sensitivity_step = {LB_STEP}", lb)
    i, j = base.index('[[scenario]]\nname = "push"'), base.index("[quick]")
    one = (base[:i] + base[j:]).replace('[[scenario]]\nname = "lift"', '[scenario]\nname = "lift"')
    out = {}
    for name, text in (("lift_multi", multi), ("lift_m", base), ("lift_lb", lb), ("lift_one", one)):
        out[name] = tmp_path / f"{name}.toml"
        out[name].write_text(text)
    return out
