"""Sweep the SPH core's throughput: particle count x threads, and the cost of each term.

Usage::

    python benchmarks/bench_sph.py [--repeats 3] [--steps 20] [--csv out.csv] [--quick]

Prints two tables (medians over repeats, measured in this one run):
1. particle-steps/s for N = 2.5k, 10k, 40k, 160k on one thread and on all threads,
   with time per step per particle (flat = linear in N);
2. at N = 40k on all threads, the cost as terms are switched off.
"""

from __future__ import annotations

import argparse
import csv
import statistics
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numba  # noqa: E402

from pipeline.sph.bench import ALL_TERMS, bench_sph  # noqa: E402

TERM_SETS = {
    "all four terms": ALL_TERMS,
    "no viscous stress": ("pressure", "artificial_viscosity", "body_force"),
    "pressure + body force": ("pressure", "body_force"),
    "pressure only": ("pressure",),
    "body force only": ("body_force",),
}


def median_run(repeats: int, **kw) -> dict:
    runs = [bench_sph(**kw) for _ in range(repeats)]
    out = dict(runs[0])
    out["particle_steps_per_s"] = statistics.median(r["particle_steps_per_s"] for r in runs)
    out["step_s_median"] = statistics.median(r["step_s_median"] for r in runs)
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--steps", type=int, default=20)
    ap.add_argument("--csv", type=Path, default=None)
    ap.add_argument("--quick", action="store_true", help="N up to 10k only")
    a = ap.parse_args()
    sizes = [2500, 10000] if a.quick else [2500, 10000, 40000, 160000]
    all_threads = numba.config.NUMBA_NUM_THREADS
    bench_sph(particles=400, steps=1)  # compile once, outside the timings
    rows = []
    print(f"{'N':>8} {'threads':>7} {'nbrs':>5} {'M p-steps/s':>12} {'step ms':>9} {'ns/particle':>11}")
    for n in sizes:
        for t in sorted({1, all_threads}):
            r = median_run(a.repeats, particles=n, steps=a.steps if n < 100_000 else max(5, a.steps // 2), threads=t)
            r["table"] = "scaling"
            rows.append(r)
            print(f"{r['particles']:>8} {t:>7} {r['neighbours_mean']:>5.1f} {r['particle_steps_per_s'] / 1e6:>12.3f} "
                  f"{r['step_s_median'] * 1e3:>9.2f} {r['step_s_median'] / r['particles'] * 1e9:>11.1f}")
    n = 10000 if a.quick else 40000
    print(f"\nterms at N = {n}, {all_threads} threads")
    print(f"{'terms':<24} {'M p-steps/s':>12} {'step ms':>9} {'vs all':>7}")
    base = None
    for name, terms in TERM_SETS.items():
        r = median_run(a.repeats, particles=n, steps=a.steps, threads=all_threads, terms=terms)
        r["table"] = "terms:" + name
        rows.append(r)
        base = base or r["step_s_median"]
        print(f"{name:<24} {r['particle_steps_per_s'] / 1e6:>12.3f} {r['step_s_median'] * 1e3:>9.2f} "
              f"{r['step_s_median'] / base:>7.2f}")
    if a.csv:
        with a.csv.open("w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=["table", "particles", "threads", "terms", "neighbours_mean",
                                              "step_s_median", "particle_steps_per_s"], extrasaction="ignore")
            w.writeheader()
            for r in rows:
                w.writerow({**r, "terms": "+".join(r["terms"])})
    return 0


if __name__ == "__main__":
    sys.exit(main())
