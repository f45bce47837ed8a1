"""Result folders: checked before the work, written atomically, never replacing a user's files.

``irod run ... --out DIR`` promises that nothing is written or removed
unless the run succeeds, and that no file of the user's is ever lost:

* :func:`check_out_dir` runs before any computation. It refuses an ``--out``
  that is an existing file, a location that cannot be written (a read-only
  folder, a parent that is a file), and an existing non-empty folder that an
  earlier irod run did not write (it has no :data:`MARKER` file) unless
  ``force``.
* :func:`staged_dir` gives a temporary sibling folder to write into; on
  success it writes the marker and swaps the folder into place (the old
  one is removed only after the new one is in place); on any error, and on
  SIGINT or SIGTERM, the temporary folder is removed.
* Folders and files get the user's umask (``0o777 & ~umask``), not the
  0700/0600 of :mod:`tempfile`, so a report can be shared or served as is.
"""

from __future__ import annotations

import contextlib
import json
import os
import pathlib
import shutil
import signal
import tempfile
import threading
import time
from collections.abc import Iterator

from irod_mb.errors import InputError

__all__ = ["MARKER", "OutputDirError", "check_out_dir", "fix_mode", "staged_dir", "umask_mode"]

#: Written into every result folder; a folder with it may be replaced by a later run.
MARKER = ".irod-run"


class OutputDirError(InputError):
    """``--out`` names a file, a folder irod did not write, or a place that cannot be written."""


def umask_mode(directory: bool) -> int:
    """Permission bits a new file (``0o666``) or folder (``0o777``) gets under the current umask.

    Parameters
    ----------
    directory : bool
        A folder (else a file).

    Returns
    -------
    int
        The mode bits.
    """
    mask = os.umask(0)
    os.umask(mask)
    return (0o777 if directory else 0o666) & ~mask


def fix_mode(path: str | os.PathLike) -> None:
    """Give ``path`` (made by :mod:`tempfile`, 0700/0600) the user's umask permissions.

    Parameters
    ----------
    path : str or path
        The file or folder.
    """
    p = pathlib.Path(path)
    os.chmod(p, umask_mode(p.is_dir()))


def _nearest_existing(path: pathlib.Path) -> pathlib.Path:
    p = path
    while not p.exists() and p != p.parent:
        if p.is_symlink():          # a dangling symlink: refuse rather than write through it
            raise OutputDirError(f"--out {path}: {p} is a dangling symbolic link; give another --out")
        p = p.parent
    return p


def check_out_dir(out: str | os.PathLike, force: bool = False, inputs=()) -> pathlib.Path:
    """Check ``--out`` before any work: refuse within milliseconds what would fail or lose files.

    Parameters
    ----------
    out : path
        The result folder.
    force : bool
        Replace an existing non-empty folder even without the :data:`MARKER` file.
    inputs : iterable of path
        Input files of the run: ``out`` may not contain any of them (not even with ``force``).

    Returns
    -------
    pathlib.Path
        ``out`` made absolute.

    Raises
    ------
    OutputDirError
        ``out`` is an existing file; a parent is a file; the location is not
        writable; ``out`` is an existing folder irod did not write (without
        ``force``); ``out`` contains the working directory or an input file.
    """
    out = pathlib.Path(os.path.abspath(os.fspath(out)))
    if out.exists() and not out.is_dir():
        raise OutputDirError(f"--out {out} exists and is not a directory (a file irod will not replace); "
                             "give a new or an earlier result directory")
    base = _nearest_existing(out.parent)
    if not base.is_dir():
        raise OutputDirError(f"--out {out}: {base} is a file, not a directory, so the result directory "
                             "cannot be created there; give another --out")
    for inside in [pathlib.Path.cwd(), *map(pathlib.Path, inputs)]:
        inside = pathlib.Path(os.path.abspath(inside))
        if inside == out or out in inside.parents:
            raise OutputDirError(f"--out {out} contains {inside} (the working directory or an input file), "
                                 "which replacing it would delete; give another --out")
    if out.is_dir() and any(out.iterdir()) and not (out / MARKER).is_file() and not force:
        raise OutputDirError(f"--out {out} is an existing directory that no irod run wrote (no {MARKER} file); "
                             "it would be replaced: give a new directory, or pass --force to replace it")
    _probe_writable(base, out)
    return out


def _probe_writable(base: pathlib.Path, out: pathlib.Path) -> None:
    """Create and remove a folder in ``base`` (``os.access`` says yes to root on a read-only mount)."""
    try:
        probe = tempfile.mkdtemp(prefix=f".{out.name}-probe-", dir=base)
        os.rmdir(probe)
    except OSError as exc:
        raise OutputDirError(f"--out {out}: cannot write in {base} ({exc.strerror or exc}); "
                             "give a writable location") from None


class _Signals:
    """Turn SIGTERM (and SIGINT) into an exception while a temporary folder exists (main thread only)."""

    def __init__(self):
        self.old: dict = {}

    def __enter__(self):
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGTERM, signal.SIGINT):
                self.old[sig] = signal.signal(sig, self._raise)
        return self

    @staticmethod
    def _raise(signum, frame):
        if signum == signal.SIGINT:
            raise KeyboardInterrupt
        raise SystemExit(128 + signum)

    def __exit__(self, *exc):
        for sig, handler in self.old.items():
            signal.signal(sig, handler)
        return False


@contextlib.contextmanager
def _signals_blocked() -> Iterator[None]:
    """Hold SIGINT/SIGTERM during the two renames of the swap (delivered right after)."""
    sigs = {signal.SIGINT, signal.SIGTERM}
    if hasattr(signal, "pthread_sigmask"):
        old = signal.pthread_sigmask(signal.SIG_BLOCK, sigs)
        try:
            yield
        finally:
            signal.pthread_sigmask(signal.SIG_SETMASK, old)
    else:
        yield


def _swap(tmp: pathlib.Path, out: pathlib.Path) -> None:
    if out.exists() and not out.is_dir():        # appeared during the run: still never replaced
        raise OutputDirError(f"--out {out} became a file during the run; the results stay unwritten")
    with _signals_blocked():
        if out.exists():
            old = pathlib.Path(tempfile.mkdtemp(prefix=f".{out.name}-old-", dir=out.parent))
            os.replace(out, old / out.name)
            os.replace(tmp, out)
        else:
            old = None
            os.replace(tmp, out)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


@contextlib.contextmanager
def staged_dir(out: str | os.PathLike, info: dict | None = None) -> Iterator[pathlib.Path]:
    """Write a result folder atomically: ``with staged_dir(out) as tmp: write into tmp``.

    Parameters
    ----------
    out : path
        The result folder (checked with :func:`check_out_dir` beforehand by the CLI).
    info : dict, optional
        Written into the :data:`MARKER` file (JSON) beside ``{"written_by": "irod_mb", "time": ...}``.

    Yields
    ------
    pathlib.Path
        A temporary sibling folder with the user's umask permissions. When the
        block ends normally it gets the marker and replaces ``out``; on an
        exception, SIGINT or SIGTERM it is removed and ``out`` is untouched.
    """
    out = pathlib.Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    with _Signals():
        tmp = pathlib.Path(tempfile.mkdtemp(prefix=f".{out.name}-", dir=out.parent))
        try:
            fix_mode(tmp)
            yield tmp
            doc = {"written_by": "irod_mb", "time": time.strftime("%Y-%m-%dT%H:%M:%S%z"), **(info or {})}
            (tmp / MARKER).write_text(json.dumps(doc) + "\n")
            _swap(tmp, out)
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
