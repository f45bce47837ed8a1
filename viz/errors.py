"""Exceptions raised by the visualization package :mod:`viz`.

All derive from the irod_mb hierarchy (:mod:`irod_mb.errors`), so the command
line prints them as one line ``error: ...``.
"""

from __future__ import annotations

from irod_mb.errors import InputError, IrodError

__all__ = ["VizError", "VizInputError", "BrowserError", "BrowserNotFoundError"]


class VizError(IrodError):
    """Base class of every deliberate error of :mod:`viz`."""


class VizInputError(VizError, InputError):
    """Bad input to a visualization routine (shapes, labels, sections...)."""


class BrowserError(VizError, RuntimeError):
    """Headless Chromium failed (crashed, timed out, wrote no screenshot)."""


class BrowserNotFoundError(BrowserError):
    """No Chromium executable was found (run ``sh viz/install_browser.sh``)."""
