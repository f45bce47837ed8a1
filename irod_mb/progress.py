"""A small progress display for long runs, written to stderr.

It draws a one-line bar when stderr is a terminal and prints one line per
step otherwise (so CI logs stay readable). Set ``IROD_PROGRESS=0`` to
silence it.
"""

from __future__ import annotations

import os
import sys
import time

__all__ = ["Progress"]


class Progress:
    """Progress over ``total`` steps of a task named ``label``.

    Examples
    --------
    >>> with Progress("outer loop", total=3) as bar:   # doctest: +SKIP
    ...     for k in range(3):
    ...         bar.update(note=f"gamma={k}")
    """

    def __init__(self, label: str, total: int | None = None, stream=None):
        self.label, self.total, self.count = label, total, 0
        self.stream = stream if stream is not None else sys.stderr
        self.enabled = os.environ.get("IROD_PROGRESS", "1") != "0"
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.t0 = time.perf_counter()

    def __enter__(self) -> "Progress":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def update(self, n: int = 1, note: str = "") -> None:
        """Advance by ``n`` steps and show ``note`` beside the bar."""
        self.count += n
        if not self.enabled:
            return
        elapsed = time.perf_counter() - self.t0
        if self.total:
            frac = min(self.count / self.total, 1.0)
            bar = "#" * int(20 * frac) + "-" * (20 - int(20 * frac))
            text = f"{self.label} [{bar}] {self.count}/{self.total} {elapsed:6.1f}s {note}"
        else:
            text = f"{self.label} {self.count} {elapsed:6.1f}s {note}"
        if self.tty:
            self.stream.write("\r" + text[:120].ljust(120))
        else:
            self.stream.write(text + "\n")
        self.stream.flush()

    def close(self) -> None:
        if self.enabled and self.tty:
            self.stream.write("\n")
            self.stream.flush()
