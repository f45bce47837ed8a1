"""One BLAS thread for the design runs, and threads across independent models instead.

The synthesis works on matrices of a few dozen rows (closed loops of 10 to 70
states): a multi-threaded OpenBLAS only wakes, spins and synchronizes its
threads for each such call. Measured on the excavator's augmented closed loop
(32 states, 2 cores), one certified inner-loop norm costs 12 ms of CPU with one
BLAS thread and 160 ms with two when another process keeps the second core busy.
:func:`single_blas_thread` limits every BLAS that numpy and scipy loaded
(OpenBLAS, MKL, BLIS; through ``threadpoolctl``) to one thread for the ``with`` block (and sets ``OPENBLAS_NUM_THREADS=1`` for the
worker processes started in it), then restores the previous settings.

The cores are better used one level up: :func:`thread_map` runs independent
evaluations (the norms of a robust design's models, the certificates of a check
grid) on a few threads (``IROD_THREADS``, default ``min(2, cores)``); LAPACK
releases the GIL, so two such evaluations run at once.
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import os
import threading
from collections.abc import Callable, Iterable, Iterator

import numpy as np
from threadpoolctl import threadpool_limits

__all__ = ["single_blas_thread", "thread_map"]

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
    import scipy.linalg  # noqa: F401 - load the libraries whose threads are limited (numpy's is loaded)

    env_before = os.environ.get("OPENBLAS_NUM_THREADS")
    os.environ["OPENBLAS_NUM_THREADS"] = str(n)        # for the worker processes started in the block
    try:
        with threadpool_limits(limits=n, user_api="blas"):
            yield
    finally:
        if env_before is None:
            os.environ.pop("OPENBLAS_NUM_THREADS", None)
        else:
            os.environ["OPENBLAS_NUM_THREADS"] = env_before


def _with_errstate(fn, err):
    def run(item):
        with np.errstate(**err):       # numpy's error state is per thread: the caller's one applies
            return fn(item)
    return run


def thread_map(fn: Callable, items: Iterable, enabled: bool = True) -> list:
    """``[fn(item) for item in items]``, on ``IROD_THREADS`` threads when there are several items.

    Threads are started for the call and joined before it returns (no thread outlives it, so a
    process pool forked later inherits none); called from a thread other than the main one it
    runs serially (no nested pools). Exceptions are raised as by the loop (the first item's first).

    Parameters
    ----------
    fn : callable
        Function of one item; thread-safe (numpy and scipy routines are).
    items : iterable
        The items.
    enabled : bool
        False runs the loop serially (for work too small to pay for starting threads, ~0.2 ms).

    Returns
    -------
    list
        The results, in order.
    """
    items = list(items)
    n = min(len(items), int(os.environ.get("IROD_THREADS", "0")) or min(2, os.cpu_count() or 1))
    if not enabled or n <= 1 or threading.current_thread() is not threading.main_thread():   # no nested pools
        return [fn(item) for item in items]
    with cf.ThreadPoolExecutor(max_workers=n) as pool:
        return list(pool.map(_with_errstate(fn, np.geterr()), items))
