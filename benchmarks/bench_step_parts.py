"""Where a warm still-image simulation's time goes, per step: SPH passes, the controller, the runner.

Usage::

    python benchmarks/bench_step_parts.py FOLDER [--preset balanced] [--against OTHER_CHECKOUT] [--rounds 1]

Imitates every photo of FOLDER (after one warm-up imitation) with timers wrapped round the parts
of a step, and prints per checkout the median over the photos of each part's milliseconds per
step and its share of the simulation (``simulate`` of ``imitate``'s timings):

* *search*: the neighbour search (binning, the cell scan, the kernel rows or the pair list);
* *density*: the summation density;
* *pair forces*: the compiled pair loop and every other term's pass (equation of state, sound
  speed, the attractors' and the body force's additions excluded);
* *fill field*: the field controller's rebuild of its fill field (colour on a grid, geodesic
  distance, descent), every ``fill_every`` steps, spread over all steps;
* *body force, rest*: the controller's per-step body force less the fill field (sampling the
  fields at the particles, the acceleration);
* *attractors*: the controller's attractors;
* *runner and step*: the rest of ``advance`` (the leapfrog kicks and drift, the boundaries, the
  time-step bound and checks, the runner's settle test, the Python between).

With ``--against`` the other checkout runs the same photos in its own process (its
``PYTHONPATH``), photo by photo in turn with this one. The timers cost about a microsecond a
call (a few per step): compare the two checkouts' columns, not this table against ``bench_warm``.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_warm import Worker as WarmWorker  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
PARTS = ("search", "density", "pair forces", "fill field", "body force, rest", "attractors", "runner and step")

_WORKER = r"""
import json, sys, time
from pipeline import imitate
from pipeline.mapper.field import FieldController
from pipeline.run import colony
from pipeline.sph import neighbours, simulation

acc = {}

def timed(owner, name, key):
    fn = getattr(owner, name)
    def wrapper(*a, **k):
        t = time.perf_counter()
        try:
            return fn(*a, **k)
        finally:
            acc[key] = acc.get(key, 0.0) + time.perf_counter() - t
    setattr(owner, name, wrapper)

timed(neighbours.NeighbourSearch, "build", "search")
try:  # a checkout whose step on one thread walks a pair list (pipeline/sph/pairs.py)
    from pipeline.sph import pairs
    timed(pairs.PairSearch, "build", "search")
    timed(pairs, "pair_density", "density")
except ImportError:
    pass
timed(simulation.eq, "summation_density", "density")
timed(simulation.Simulation, "_terms_and_forces", "terms")
timed(simulation.Simulation, "body_force_now", "body")
timed(simulation.Simulation, "attractors_now", "attractors")
timed(FieldController, "update_fill", "fill")
timed(colony, "advance", "advance")
for line in sys.stdin:
    job = json.loads(line)
    acc.clear()
    r = imitate(job["image"], preset=job["preset"])
    steps = max(1, r.scores["steps"])
    g = lambda k: acc.get(k, 0.0)
    parts = {"search": g("search"), "density": g("density"),
             "pair forces": g("terms") - g("body") - g("attractors"), "fill field": g("fill"),
             "body force, rest": g("body") - g("fill"), "attractors": g("attractors")}
    parts["runner and step"] = g("advance") - sum(parts.values())
    print(json.dumps({"steps": steps, "simulate": r.params["timings_s"]["simulate"], "iou": r.scores["iou"],
                      "ms": {k: 1e3 * v / steps for k, v in parts.items()}}), flush=True)
"""


def Worker(checkout: Path, python: str):
    """A warm process of ``checkout`` running this benchmark's worker (:class:`bench_warm.Worker`)."""
    return WarmWorker(checkout, python, script=_WORKER)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("folder", type=Path)
    ap.add_argument("--preset", default="balanced")
    ap.add_argument("--against", type=Path, default=None)
    ap.add_argument("--rounds", type=int, default=1, help="imitate each photo this many times")
    ap.add_argument("--python", default=sys.executable)
    a = ap.parse_args()
    images = sorted(p.resolve() for p in a.folder.iterdir() if p.suffix.lower() in (".jpg", ".jpeg", ".png"))
    if not images:
        raise SystemExit(f"error: no images in {a.folder}")
    checkouts = [ROOT] + ([a.against.resolve()] if a.against else [])
    workers = [Worker(c, a.python) for c in checkouts]
    rows: dict[Path, list[dict]] = {c: [] for c in checkouts}
    try:
        for w in workers:
            w.run(images[0], a.preset)  # warm-up
        for _ in range(a.rounds):
            for img in images:
                for w in workers:
                    rows[w.checkout].append(w.run(img, a.preset))
    finally:
        for w in workers:
            w.close()
    print(f"{a.preset}, {len(images)} photos of {a.folder.name} x {a.rounds}: median ms per step (share of simulate)")
    print(f"{'part':<18}" + "".join(f"{c.name[:20]:>22}" for c in checkouts))
    for part in PARTS:
        cells = []
        for c in checkouts:
            ms = statistics.median(r["ms"][part] for r in rows[c])
            share = statistics.median(r["ms"][part] * r["steps"] / 1e3 / r["simulate"] for r in rows[c])
            cells.append(f"{ms:>12.3f} ({100 * share:>4.0f} %)")
        print(f"{part:<18}" + "".join(f"{x:>22}" for x in cells))
    for label, key in (("simulate s", "simulate"), ("steps", "steps"), ("IoU (mean)", "iou")):
        f = statistics.fmean if key == "iou" else statistics.median
        print(f"{label:<18}" + "".join(f"{f(r[key] for r in rows[c]):>22.3f}" for c in checkouts))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
