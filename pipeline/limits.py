"""Size caps, checked before any work starts: memory a run would need, worker processes.

The memory estimate is deliberately simple and a little generous: a fixed base
(the interpreter, numba, OpenCV) plus bytes per particle measured on this
project's runs (``imitate`` keeps ~40 saved frames and renders a GIF; the bare
SPH benchmark keeps neighbour lists only; scoring rasterises footprints).
The limit is half the machine's memory unless ``FLUIDHAND_MEMORY_GB`` says
otherwise; ``FLUIDHAND_MAX_WORKERS`` raises the worker cap.
"""

from __future__ import annotations

import os

from .errors import FluidhandError

BASE_BYTES = 400e6
BYTES_PER_PARTICLE = {"imitate": 2500, "bench": 1000, "score": 1000}
WORKERS_PER_CORE = 2


class LimitExceeded(FluidhandError):
    """A run would need more memory or processes than the configured limit."""


def _physical_bytes() -> float:
    try:
        return float(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):  # pragma: no cover - not POSIX
        return 8e9


def memory_limit() -> tuple[float, str]:
    """``(bytes, where it comes from)``: ``FLUIDHAND_MEMORY_GB`` or half the physical memory."""
    env = os.environ.get("FLUIDHAND_MEMORY_GB")
    if env:
        try:
            gb = float(env)
        except ValueError:
            raise LimitExceeded(f"FLUIDHAND_MEMORY_GB={env!r} is not a number of gigabytes") from None
        if not gb > 0:
            raise LimitExceeded(f"FLUIDHAND_MEMORY_GB={env!r} must be positive")
        return gb * 1e9, f"FLUIDHAND_MEMORY_GB={env}"
    return 0.5 * _physical_bytes(), "half this machine's memory"


def estimate_bytes(particles: int, what: str = "imitate", processes: int = 1) -> float:
    """Memory ``processes`` runs of ``particles`` particles need, roughly (bytes)."""
    return processes * (BASE_BYTES + BYTES_PER_PARTICLE[what] * max(0, int(particles)))


def max_particles(what: str = "score") -> int:
    """The most particles one run of ``what`` may have under the current limit."""
    limit, _ = memory_limit()
    return max(0, int((limit - BASE_BYTES) // BYTES_PER_PARTICLE[what]))


def check_memory(particles: int, what: str = "imitate", processes: int = 1, label: str = "--particles") -> None:
    """Refuse a run whose memory estimate is over the limit, naming the limit and how to raise it."""
    need = estimate_bytes(particles, what, processes)
    limit, source = memory_limit()
    if need > limit:
        who = f"{label} {particles:,}" + (f" on {processes} workers" if processes > 1 else "")
        raise LimitExceeded(f"{who} needs about {need / 1e9:.1f} GB of memory, over the limit of "
                            f"{limit / 1e9:.1f} GB ({source}); set FLUIDHAND_MEMORY_GB to raise it")


def max_workers() -> tuple[int, str]:
    env = os.environ.get("FLUIDHAND_MAX_WORKERS")
    if env:
        try:
            return max(1, int(env)), f"FLUIDHAND_MAX_WORKERS={env}"
        except ValueError:
            raise LimitExceeded(f"FLUIDHAND_MAX_WORKERS={env!r} is not an integer") from None
    cores = os.cpu_count() or 1
    return WORKERS_PER_CORE * cores, f"{WORKERS_PER_CORE} x {cores} cores"


def check_workers(workers: int) -> None:
    cap, source = max_workers()
    if workers > cap:
        raise LimitExceeded(f"--workers {workers} is over the limit of {cap} ({source}); "
                            f"set FLUIDHAND_MAX_WORKERS to raise it")
