"""The neighbour search and the strain-rate pass alone, this checkout against another, in one process.

Usage::

    python benchmarks/bench_search.py [--against OTHER_CHECKOUT] [--rounds 11] [--particles 40000]

Builds the neighbour list of a jittered lattice (spacing 1, h = 1.3, about 20 neighbours, periodic
box, as ``bench_sph``) in lattice order and shuffled (a colony whose particle order no longer
follows space), and runs the strain-rate pass over it, on one thread and on two. ``--against DIR``
loads another checkout's ``pipeline.sph`` into the same process under another name (e.g.
``git worktree add /tmp/before <commit>``) and the two take turns call by call on the same arrays:
separate processes are no good here, since the same code's search takes 8 ms in one process and
14 ms in the next on this machine (where the arrays land), more than the versions differ. Each
entry is the median over ``--rounds`` of the mean of 5 calls, in milliseconds.
"""

from __future__ import annotations

import argparse
import importlib
import statistics
import sys
import time
import types
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def load_sph(checkout: Path, alias: str):
    """``pipeline.sph`` of ``checkout`` as the package ``alias.sph`` (its ``pipeline/__init__`` not run)."""
    pkg = types.ModuleType(alias)
    pkg.__path__ = [str(checkout / "pipeline")]
    sys.modules[alias] = pkg
    return importlib.import_module(f"{alias}.sph.neighbours"), importlib.import_module(f"{alias}.sph.equations")


def scene(n: int):
    side = int(np.ceil(np.sqrt(n)))
    xs = np.arange(side) + 0.5
    pos = np.stack(np.meshgrid(xs, xs), -1).reshape(-1, 2)[:n]
    pos = (pos + np.random.default_rng(0).uniform(-0.1, 0.1, pos.shape)) % side
    return pos, side


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--against", type=Path, default=None, help="another checkout, timed in the same process")
    ap.add_argument("--rounds", type=int, default=11)
    ap.add_argument("--particles", type=int, default=40_000)
    a = ap.parse_args()
    checkouts = {"this": ROOT}
    if a.against:
        other = a.against.resolve()
        if not (other / "pipeline" / "sph" / "neighbours.py").is_file():
            print(f"bench_search: error: {other} is not a fluidhand checkout", file=sys.stderr)
            return 2
        checkouts[other.name] = other
    import numba

    from pipeline.sph.kernels import gradient_scale, kernel_alpha

    versions = {name: load_sph(path, f"_bench_{k}") for k, (name, path) in enumerate(checkouts.items())}
    n = a.particles
    pos, side = scene(n)
    h = 1.3
    alpha, g = kernel_alpha("gaussian", h), gradient_scale("gaussian")
    rng = np.random.default_rng(1)
    u, v, m, rho = rng.normal(0, 1, n), rng.normal(0, 1, n), np.ones(n), rng.uniform(0.9, 1.1, n)
    e = [np.zeros(n) for _ in range(3)]
    times: dict[tuple, list[float]] = {}
    for order, p in (("lattice", pos), ("shuffled", pos[np.random.default_rng(2).permutation(n)])):
        x, y = p[:, 0].copy(), p[:, 1].copy()
        active = np.ones(n, bool)
        calls = {}
        for name, (nb, eq) in versions.items():
            search = nb.NeighbourSearch(0, h, alpha, (0, side, 0, side), (True, True), g)
            nl = search.build(x, y, active)
            calls[(name, "search")] = lambda s=search: s.build(x, y, active)
            calls[(name, "strain")] = lambda eq=eq, nl=nl: eq.strain_rate(x, y, u, v, m, rho, nl, side, side,
                                                                           True, True, *e)
        for threads in (1, 2):
            numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))
            for fn in calls.values():
                fn()
            for _ in range(a.rounds):
                for (name, what), fn in calls.items():  # the versions take turns: the same minute of the machine
                    t = time.perf_counter()
                    for _ in range(5):
                        fn()
                    times.setdefault((what, order, threads, name), []).append((time.perf_counter() - t) / 5 * 1e3)
    names = list(versions)
    print(f"N = {n}, ms per call, medians of {a.rounds} rounds, the versions taking turns in one process")
    print(f"{'pass':<8}{'particle order':<16}{'threads':>8}" + "".join(f"{nm[:14]:>16}" for nm in names)
          + ("   speed-up" if len(names) == 2 else ""))
    for what in ("search", "strain"):
        for order in ("lattice", "shuffled"):
            for threads in (1, 2):
                meds = [statistics.median(times[(what, order, threads, nm)]) for nm in names]
                line = f"{what:<8}{order:<16}{threads:>8}" + "".join(f"{md:>16.2f}" for md in meds)
                if len(meds) == 2:
                    line += f"   {meds[1] / meds[0]:.2f}x"
                print(line)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
