"""The spec-format documentation's Python example runs and prints what it claims.

Looks for the example in README.md (section "Mechanism spec format") and, until
the lead has pasted it there, in docs_draft/spec_format.md.
"""

from __future__ import annotations

import os
import re

import pytest
from mech_helpers import ROOT


def _example():
    for path in (ROOT / "docs" / "formats.md", ROOT / "README.md", ROOT / "docs_draft" / "spec_format.md"):
        if path.is_file():
            text = path.read_text()
            if "## Mechanism spec format" in text:
                section = text.split("## Mechanism spec format", 1)[1]
                blocks = re.findall(r"```python\n(.*?)```", section, flags=re.S)
                if blocks:
                    return path, blocks[0]
    return None, None


def test_python_example_runs():
    path, code = _example()
    if code is None:
        pytest.skip("no spec-format section with a python example found")
    cwd = os.getcwd()
    try:
        os.chdir(ROOT)
        ns: dict = {}
        exec(compile(code, str(path), "exec"), ns)
    finally:
        os.chdir(cwd)
    claimed = re.search(r'"tau_crank": (-?[0-9.]+)', code)
    assert claimed, "the example states the holding torque"
    assert ns["op"].u["tau_crank"] == pytest.approx(float(claimed.group(1)), abs=5e-4)
    assert ns["lm"].order == 2
    assert ns["mech"].parameters["d"] == 0.75
