"""Writing a case's output directory atomically (no half-written results on error)."""

from __future__ import annotations

import contextlib
import os
import pathlib
import shutil
import tempfile
from typing import Iterator

__all__ = ["replace_directory"]


@contextlib.contextmanager
def replace_directory(out_dir: str | os.PathLike) -> Iterator[pathlib.Path]:
    """Yield a fresh temporary sibling of ``out_dir``; on success it replaces ``out_dir`` whole.

    Parameters
    ----------
    out_dir : path
        The directory to (re)create; its parent is created if needed.

    Yields
    ------
    pathlib.Path
        The temporary directory to write into. If the ``with`` block raises,
        it is removed and ``out_dir`` is left as it was.
    """
    out = pathlib.Path(out_dir)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = pathlib.Path(tempfile.mkdtemp(prefix=f".{out.name}-", dir=out.parent))
    try:
        yield tmp
        if out.exists():
            old = pathlib.Path(tempfile.mkdtemp(prefix=f".{out.name}-old-", dir=out.parent))
            os.replace(out, old / out.name)
            os.replace(tmp, out)
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
