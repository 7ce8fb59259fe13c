"""Shape assembly on bare shapes: any mask, no hand perception, the field and targets controllers side by side.

Usage::

    python benchmarks/shape_assembly.py [--n 50,200,2000] [--big] [--controls field,targets]
                                        [--shapes R,B,star,snowflake,annulus,spiral,hand] [--preset balanced]
                                        [--seed 0] [--seeds 1] [--before] [--out DIR]

The shapes are drawn here (letters with ``cv2.putText``, a five-pointed star, a
six-armed snowflake with side branches, an annulus, a thin spiral), plus the
bundled open-palm silhouette ``data/hands/silhouette_five.png`` taken as a bare
mask (:func:`pipeline.geometry.binary_mask`), enlarged four times (``hand``; the
64-pixel file itself is ``hand64``, not run unless named). Each goes through
:func:`pipeline.mapper.build.plan_for_mask`, the preset's schedule and physics,
and :func:`pipeline.scoring.score` against the true mask. ``--big`` adds
N = 20 000 (slow: minutes per shape on two cores).

Per shape, N and controller it prints IoU, the ideal lattice's IoU with the same
N (the ceiling) and their gap, the nearest-neighbour CV, the share of particles
closer than half the median neighbour distance, the minimum separation (spacings),
mean-shift's coverage rate, entering rate and distribution variance (per robot,
spacings squared; see :mod:`pipeline.scoring.evenness`), the particles placed,
the seconds of the run (plan and simulation, numba compiled beforehand) and the
plan's notes (a thin part narrower than a spacing is one), each the median over
``--seeds`` seeds; then, per N and controller, how many shapes meet the
goals of issue 44 (IoU >= ceiling - 0.01, coverage rate >= 0.99, entering rate
>= 0.99). ``--before`` also runs each case as the controller was before the colony's
spacing followed the shape's area (``rest_area=None``: the spacing of the lattice held
half a spacing inside the edge, :func:`pipeline.mapper.build.rest_spacing`;
``wall_clear=0``: the kernel's wall at the edge in parts narrower than a spacing too,
:func:`pipeline.mapper.thin.kernel_wall_inset`), side by side (``.../before`` against
``.../now``); ``--shapes`` also takes ``text:K`` (a letter drawn as R and B are), ``cross``
and ``crescent``;
the ``t_end`` column is the schedule's end the plan ran to.
With ``--out`` it also writes ``shape_assembly.csv``.
"""

from __future__ import annotations

import argparse
import csv
import sys
import time
from dataclasses import replace
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import cv2  # noqa: E402
import numpy as np  # noqa: E402

from pipeline.errors import FluidhandError  # noqa: E402
from pipeline.geometry import binary_mask  # noqa: E402
from pipeline.run.imitate import simulate  # noqa: E402
from pipeline.mapper.build import plan_for_mask  # noqa: E402
from pipeline.run.spec import RunSpec  # noqa: E402
from pipeline.scoring import Colony, score  # noqa: E402
from pipeline.vision import HandShape, load_image  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SIDE = 300  # pixels: the drawn shapes' canvas


def letter(ch: str) -> np.ndarray:
    m = np.zeros((SIDE, SIDE), np.uint8)
    cv2.putText(m, ch, (45, 255), cv2.FONT_HERSHEY_SIMPLEX, 8.5, 1, 28)
    return m


def star(points: int = 5) -> np.ndarray:
    m = np.zeros((SIDE, SIDE), np.uint8)
    a = np.arange(2 * points) * np.pi / points - np.pi / 2
    r = np.where(np.arange(2 * points) % 2 == 0, 0.45 * SIDE, 0.19 * SIDE)
    poly = np.column_stack([SIDE / 2 + r * np.cos(a), SIDE / 2 + r * np.sin(a)])
    cv2.fillPoly(m, [np.round(poly).astype(np.int32)], 1)
    return m


def snowflake(arms: int = 6, width: int = 12) -> np.ndarray:
    m = np.zeros((SIDE, SIDE), np.uint8)
    c = np.array([SIDE / 2, SIDE / 2])
    for k in range(arms):
        a = 2 * np.pi * k / arms
        u = np.array([np.cos(a), np.sin(a)])
        tip = c + 0.45 * SIDE * u
        cv2.line(m, tuple(np.round(c).astype(int)), tuple(np.round(tip).astype(int)), 1, width)
        for along, side_len in ((0.5, 0.14), (0.75, 0.09)):  # two pairs of side branches per arm
            base = c + along * 0.45 * SIDE * u
            for turn in (-np.pi / 3, np.pi / 3):
                v = np.array([np.cos(a + turn), np.sin(a + turn)])
                end = base + side_len * SIDE * v
                cv2.line(m, tuple(np.round(base).astype(int)), tuple(np.round(end).astype(int)), 1, width * 3 // 4)
    cv2.circle(m, (SIDE // 2, SIDE // 2), SIDE // 12, 1, -1)
    return m


def annulus() -> np.ndarray:
    m = np.zeros((SIDE, SIDE), np.uint8)
    cv2.circle(m, (SIDE // 2, SIDE // 2), int(0.42 * SIDE), 1, -1)
    cv2.circle(m, (SIDE // 2, SIDE // 2), int(0.26 * SIDE), 0, -1)
    return m


def spiral(turns: float = 2.5, width: int = 9) -> np.ndarray:
    m = np.zeros((SIDE, SIDE), np.uint8)
    t = np.linspace(0.0, 1.0, 800)
    r = (0.06 + 0.38 * t) * SIDE
    a = 2 * np.pi * turns * t
    pts = np.column_stack([SIDE / 2 + r * np.cos(a), SIDE / 2 + r * np.sin(a)])
    cv2.polylines(m, [np.round(pts).astype(np.int32)], False, 1, width)
    return m


def hand(scale: int = 4) -> np.ndarray:
    """The bundled 64-pixel open-palm silhouette, enlarged ``scale`` times (smoothly, cut at one half) so that
    thousands of particles are not packed below a pixel apart; ``scale=1`` is the file as it is."""
    m = binary_mask(load_image(ROOT / "data" / "hands" / "silhouette_five.png")).astype(np.float32)
    if scale > 1:
        m = cv2.resize(m, None, fx=scale, fy=scale, interpolation=cv2.INTER_LINEAR)
    return (m > 0.5).astype(np.uint8)


def cross(arm: float = 0.14) -> np.ndarray:
    """A plus sign: two bars ``2 arm`` of the canvas wide."""
    m = np.zeros((SIDE, SIDE), np.uint8)
    lo, hi, w = int(0.08 * SIDE), int(0.92 * SIDE), int(arm * SIDE)
    m[lo:hi, SIDE // 2 - w:SIDE // 2 + w] = 1
    m[SIDE // 2 - w:SIDE // 2 + w, lo:hi] = 1
    return m


def crescent() -> np.ndarray:
    """A disc less a disc shifted to one side: a crescent tapering to two sharp horns."""
    m = np.zeros((SIDE, SIDE), np.uint8)
    cv2.circle(m, (SIDE // 2, SIDE // 2), int(0.42 * SIDE), 1, -1)
    cv2.circle(m, (SIDE // 2 + int(0.16 * SIDE), SIDE // 2 - int(0.05 * SIDE)), int(0.36 * SIDE), 0, -1)
    return m


def shape_mask(name: str) -> np.ndarray:
    """The mask of a named shape: one of :data:`SHAPES`, or ``text:K`` (any text, drawn as the letters are)."""
    if name.startswith("text:") and len(name) > 5:
        return letter(name[5:])
    return SHAPES[name]()


SHAPES = {"R": lambda: letter("R"), "B": lambda: letter("B"), "star": star, "snowflake": snowflake,
          "annulus": annulus, "spiral": spiral, "hand": hand, "hand64": lambda: hand(1), "cross": cross,
          "crescent": crescent}
COLUMNS = ("iou", "iou_ceiling", "uniformity", "close_pairs_median", "min_separation", "coverage_rate",
           "entering_rate", "distribution_variance")


#: ``--before``: the settings of the controller before its spacing followed the shape's area.
BEFORE = dict(rest_area=None, wall_clear=0.0)


def run(mask: np.ndarray, n: int, control: str, preset: str, seed: int, before: bool = False) -> dict:
    """One bare-shape run: its scores, the particles placed and the seconds it took (``before``: with
    :data:`BEFORE`)."""
    settings = RunSpec.of(preset, particles=n, control=control).settings
    if before:
        settings = replace(settings, **BEFORE)
    t0 = time.perf_counter()
    plan = plan_for_mask(mask, settings, seed)
    sim, _ = simulate(plan)
    st = sim.state
    colony = Colony(st.positions, st.velocities, st.rho.copy(), st.m.copy(), plan.scene.h, plan.dx, plan.scene.kernel)
    wall = time.perf_counter() - t0
    s = score(HandShape.from_mask(mask), colony)
    s.update(wall_s=wall, steps=sim.steps, notes=len(plan.notes), t_end=plan.t_end)
    return s


def goals(r: dict) -> bool:
    return r["iou"] >= r["iou_ceiling"] - 0.01 and r["coverage_rate"] >= 0.99 and r["entering_rate"] >= 0.99


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", default="50,200,2000", help="particle budgets, comma-separated")
    ap.add_argument("--big", action="store_true", help="also N = 20 000 (slow)")
    ap.add_argument("--controls", default="field,targets")
    ap.add_argument("--shapes", default=",".join(s for s in SHAPES if s not in ("hand64", "cross", "crescent")))
    ap.add_argument("--preset", default="balanced")
    ap.add_argument("--seed", type=int, default=0, help="first seed")
    ap.add_argument("--seeds", type=int, default=1, help="seeds per case; the table shows their medians")
    ap.add_argument("--before", action="store_true",
                    help="also run as before the colony's spacing followed the shape's area (side by side)")
    ap.add_argument("--out", type=Path)
    a = ap.parse_args(argv)
    modes = [True, False] if a.before else [False]
    cases = [(c, b) for c in a.controls.split(",") for b in modes]

    def label(control, before):
        return control if not a.before else f"{control}/{'before' if before else 'now'}"

    ns = [int(v) for v in a.n.split(",") if v] + ([20000] if a.big else [])
    shapes = [s for s in a.shapes.split(",") if s]
    bad = [s for s in shapes if s not in SHAPES and not (s.startswith("text:") and len(s) > 5)]
    if bad:
        print(f"unknown shape(s) {', '.join(bad)}; known: {', '.join(SHAPES)}, text:ANY", file=sys.stderr)
        return 2
    masks = {s: shape_mask(s) for s in shapes}
    for control in a.controls.split(","):  # compile the numba kernels once, outside the timings
        run(star(), 50, control, a.preset, a.seed)
    rows = []
    head = (f"{'shape':<10} {'N':>6} {'control':<12} {'placed':>6} {'IoU':>6} {'ceil':>6} {'gap':>7} {'NN CV':>6} "
            f"{'pairs':>6} {'minsep':>6} {'cover':>6} {'enter':>6} {'dvar':>7} {'t_end':>6} {'s':>7} notes")
    print(head)
    for n in ns:
        for control, before in cases:
            case = label(control, before)
            for name in shapes:
                runs = []
                for seed in range(a.seed, a.seed + a.seeds):
                    try:
                        runs.append(run(masks[name], n, control, a.preset, seed, before))
                    except FluidhandError as e:
                        print(f"{name:<10} {n:>6} {case:<12} seed {seed} failed: {e}")
                if not runs:
                    continue
                r = {k: float(np.median([q[k] for q in runs])) for k in (*COLUMNS, "particles", "coverage",
                                                                           "precision", "steps", "wall_s", "notes",
                                                                           "t_end")}
                r.update(shape=name, n=n, control=case, seeds=len(runs))
                rows.append(r)
                print(f"{name:<10} {n:>6} {case:<12} {r['particles']:>6.0f} {r['iou']:6.3f} {r['iou_ceiling']:6.3f} "
                      f"{r['iou'] - r['iou_ceiling']:+7.3f} {r['uniformity']:6.3f} {r['close_pairs_median']:6.3f} "
                      f"{r['min_separation']:6.3f} {r['coverage_rate']:6.3f} {r['entering_rate']:6.3f} "
                      f"{r['distribution_variance']:7.4f} {r['t_end']:6.1f} {r['wall_s']:7.1f} {r['notes']:.0f}",
                      flush=True)
    print("\ngoals (IoU >= ceiling - 0.01, coverage rate >= 0.99, entering rate >= 0.99): shapes meeting them")
    for n in ns:
        for control in (label(c, b) for c, b in cases):
            sel = [r for r in rows if r["n"] == n and r["control"] == control]
            if sel:
                med = {k: float(np.median([r[k] for r in sel])) for k in ("iou", "uniformity", "wall_s")}
                gap = float(np.median([r["iou"] - r["iou_ceiling"] for r in sel]))
                print(f"  N = {n:>6} {control:<12} {sum(goals(r) for r in sel)} of {len(sel)}   median IoU "
                      f"{med['iou']:.3f}, gap to ceiling {gap:+.3f}, NN CV {med['uniformity']:.3f}, "
                      f"{med['wall_s']:.1f} s")
    if a.out:
        a.out.mkdir(parents=True, exist_ok=True)
        keys = ("shape", "n", "control", "seeds", "particles", *COLUMNS, "coverage", "precision", "steps", "t_end",
                "wall_s", "notes")
        with open(a.out / "shape_assembly.csv", "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=keys, extrasaction="ignore")
            w.writeheader()
            w.writerows(rows)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
