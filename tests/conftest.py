"""Shared pytest configuration: paths to the project's data."""

from __future__ import annotations

import os
import pathlib

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
os.environ.setdefault("IROD_PROGRESS", "0")


@pytest.fixture(scope="session")
def root() -> pathlib.Path:
    """The repository root."""
    return ROOT


@pytest.fixture(scope="session")
def compleib_dir() -> pathlib.Path:
    """COMPleib JSON plants: ``irod_mb/data/compleib`` (shipped copy)."""
    return ROOT / "irod_mb" / "data" / "compleib"
