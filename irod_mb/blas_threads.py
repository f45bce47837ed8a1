"""One BLAS thread for the design runs: small dense matrices lose time to threading.

The synthesis works on matrices of a few dozen rows (closed loops of 10 to 70
states): a multi-threaded OpenBLAS only wakes, spins and synchronizes its
threads for each such call. Measured on the excavator's augmented closed loop
(32 states, 2 cores), one certified inner-loop norm costs 12 ms of CPU with one
BLAS thread and 160 ms with two when another process keeps the second core busy.
:func:`single_blas_thread` limits every OpenBLAS that numpy and scipy loaded to
one thread for the ``with`` block (and sets ``OPENBLAS_NUM_THREADS=1`` for the
worker processes started in it), then restores the previous settings.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
from collections.abc import Iterator

__all__ = ["single_blas_thread"]

_SETTERS = ("openblas_set_num_threads", "scipy_openblas_set_num_threads", "scipy_openblas_set_num_threads64_",
            "openblas_set_num_threads64_")
_GETTERS = ("openblas_get_num_threads", "scipy_openblas_get_num_threads", "scipy_openblas_get_num_threads64_",
            "openblas_get_num_threads64_")


def _loaded_openblas() -> list[tuple]:
    """``(set, get)`` thread functions of every OpenBLAS library loaded in this process (Linux)."""
    try:
        with open("/proc/self/maps") as f:
            paths = sorted({ln.split()[-1] for ln in f if "openblas" in ln.lower() and ".so" in ln})
    except OSError:
        return []
    found = []
    for path in paths:
        try:
            lib = ctypes.CDLL(path)
        except OSError:
            continue
        setter = next((getattr(lib, s) for s in _SETTERS if hasattr(lib, s)), None)
        getter = next((getattr(lib, s) for s in _GETTERS if hasattr(lib, s)), None)
        if setter is not None and getter is not None:
            setter.argtypes, getter.restype = [ctypes.c_int], ctypes.c_int
            found.append((setter, getter))
    return found


@contextlib.contextmanager
def single_blas_thread() -> Iterator[None]:
    """Run the ``with`` block with one OpenBLAS thread (see the module docstring).

    ``IROD_BLAS_THREADS`` set to a number uses that many threads instead (0: leave
    the libraries as they are).

    Yields
    ------
    None
        Control returns to the ``with`` block.
    """
    n = int(os.environ.get("IROD_BLAS_THREADS", "1"))
    if n <= 0:
        yield
        return
    import numpy  # noqa: F401 - load the libraries whose threads are limited
    import scipy.linalg  # noqa: F401

    libs = _loaded_openblas()
    before = [get() for _, get in libs]
    env_before = os.environ.get("OPENBLAS_NUM_THREADS")
    os.environ["OPENBLAS_NUM_THREADS"] = str(n)
    for setter, _ in libs:
        setter(n)
    try:
        yield
    finally:
        for (setter, _), k in zip(libs, before):
            setter(k)
        if env_before is None:
            os.environ.pop("OPENBLAS_NUM_THREADS", None)
        else:
            os.environ["OPENBLAS_NUM_THREADS"] = env_before
