"""The tutorial docs/your-machine.md, executed: its commands, outputs and Python, in an empty folder.

Each ```sh block's ``irod ...`` lines run in order (as ``python -m irod_mb``); a
```text block right after a command must appear in that command's output, line
by line (```text illustrative blocks are not compared); each ```python block
runs in the same folder. So the page cannot drift from what the code does.
"""

from __future__ import annotations

import os
import pathlib
import re
import shlex
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
TUTORIAL = ROOT / "docs" / "your-machine.md"
BLOCK = re.compile(r"^```([^\n]*)\n(.*?)^```", re.M | re.S)


def blocks(text: str) -> list[tuple[str, str]]:
    """``(info string, body)`` of every fenced block, in order."""
    return [(m.group(1).strip(), m.group(2)) for m in BLOCK.finditer(text)]


def steps(text: str) -> list[tuple[str, str, str | None]]:
    """``("sh", command, expected output or None)`` and ``("python", code, None)`` in page order."""
    out: list[tuple[str, str, str | None]] = []
    for info, body in blocks(text):
        if info == "sh":
            commands = [line.strip() for line in body.splitlines()]
            out += [("sh", c, None) for c in commands if c.startswith("irod ")]
        elif info == "text" and out and out[-1][0] == "sh":
            out[-1] = ("sh", out[-1][1], body)
        elif info == "python":
            out.append(("python", body, None))
    return out


def test_the_parser_finds_commands_outputs_and_code():
    s = steps("```sh\nirod a\n# no\n```\n```text\nout\n```\n```text illustrative\nx\n```\n"
              "```python\nprint(1)\n```\n```toml\nk = 1\n```\n")
    assert s == [("sh", "irod a", "out\n"), ("python", "print(1)\n", None)]


def _squash(line: str) -> str:
    return " ".join(line.split())


@pytest.mark.slow
def test_tutorial_runs_as_written(tmp_path):
    env = dict(os.environ, PYTHONPATH=str(ROOT), IROD_WORKERS="1", IROD_PROGRESS="0")
    todo = steps(TUTORIAL.read_text())
    kinds = [k for k, _, _ in todo]
    assert kinds.count("sh") >= 4 and "python" in kinds, "the tutorial lost its commands"
    assert any("irod run" in c and "--quick" in c for k, c, _ in todo if k == "sh")
    for kind, body, expected in todo:
        if kind == "sh":
            argv = [sys.executable, "-m", "irod_mb", *shlex.split(body)[1:]]
            proc = subprocess.run(argv, cwd=tmp_path, env=env, capture_output=True, text=True, check=False)
            assert proc.returncode == 0, f"{body}\n{proc.stdout}\n{proc.stderr}"
            assert "warning" not in proc.stderr.lower(), proc.stderr
            got = {_squash(line) for line in proc.stdout.splitlines()}
            for line in (expected or "").splitlines():
                assert _squash(line) in got, f"{body}: the page says\n  {line}\nbut it printed\n{proc.stdout}"
        else:
            cwd = os.getcwd()
            try:
                os.chdir(tmp_path)
                exec(compile(body, str(TUTORIAL), "exec"), {})
            finally:
                os.chdir(cwd)
