"""Lint: ``ruff check`` passes on the whole repository (configuration: ``[tool.ruff]`` in pyproject.toml).

``ruff check --fix .`` fixes what it can itself. The formatter is configured too but not
enforced: its one-argument-per-line style would push about thirty of today's functions past
the 80-line limit of ``tests/test_code_size.py``, which matters more.
"""

from __future__ import annotations

import pathlib
import shutil
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]


def _ruff(*args: str) -> subprocess.CompletedProcess:
    exe = shutil.which("ruff")
    cmd = [exe] if exe else [sys.executable, "-m", "ruff"]
    try:
        return subprocess.run([*cmd, *args], cwd=ROOT, capture_output=True, text=True, timeout=300)
    except FileNotFoundError:  # pragma: no cover - ruff is in the test extra
        pytest.skip("ruff is not installed (pip install -e '.[test]')")


def test_ruff_check():
    r = _ruff("check", ".")
    assert r.returncode == 0, r.stdout + r.stderr
