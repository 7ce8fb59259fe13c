"""The step's body force computed on a worker thread while its pair passes run.

A callable body force (a controller's: sampling its fields at the particles, now and then rebuilding
a field) needs the step's positions, velocities and densities, but nothing the pair passes write.
A step on one thread leaves a second core idle, and the pair passes, compiled with ``nogil``, leave
the interpreter free: so the step starts the body force on a worker thread just before its pair
passes and takes the result when the forces are added. It is the same call on the same state, so
the same forces to the last bit; only the wall-clock time of the two overlaps.

Examples
--------
>>> import threading
>>> future = worker().submit(lambda: threading.current_thread().name)
>>> future.result().startswith("fluidhand-ahead")
True
"""

from __future__ import annotations

import os
import threading
from concurrent.futures import ThreadPoolExecutor

import numba

#: Whether a step on one thread computes a callable body force on the worker thread (where a second core is).
AHEAD = True

_POOL: tuple[int, ThreadPoolExecutor] | None = None
_LOCK = threading.Lock()


def worker() -> ThreadPoolExecutor:
    """The process's one worker thread (a new one in a forked child: the parent's threads are not there)."""
    global _POOL
    with _LOCK:
        if _POOL is None or _POOL[0] != os.getpid():
            _POOL = (os.getpid(), ThreadPoolExecutor(1, thread_name_prefix="fluidhand-ahead"))
        return _POOL[1]


def spare_core() -> bool:
    """Whether this process may use more than one core: more than one numba thread (``NUMBA_NUM_THREADS``,
    which a batch's workers set to their share of the cores) and more than one core to run on."""
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover (not Linux)
        cores = os.cpu_count() or 1
    return cores > 1 and numba.config.NUMBA_NUM_THREADS > 1
