"""Robots' limits (issue 44, part 4): the decentralised controller beside the global one, and obstacles.

Usage::

    python benchmarks/robots.py controls [--controls field,local] [--held 4] [--no-bundled]
                                         [--folder DIR --limit K] [--preset balanced] [--particles N] [--out DIR]
    python benchmarks/robots.py obstacles [--controls field,local] [--shapes star,R,hand] [--n 200,2000]
                                          [--seeds 2] [--preset balanced] [--out DIR]

``controls``: every image (the bundled photos and silhouettes of ``data/hands`` unless
``--no-bundled``, ``--held`` held-out ``hands-indoor`` photos of sessions 55 and 996, the
images of ``--folder`` as ``eval_imitation.py`` picks them) runs under each controller with
the same preset and budget, interleaved (each image runs every controller before the next, so
load drifts hit all alike; a photo where no hand is found is left out for all). ``local:R`` is
the decentralised controller with a sensing radius of ``R`` spacings (``local``: the setting's
default). Per controller: mean and worst IoU, the mean and largest IoU shortfall against the
first controller on the same image, on how many images it is within 0.01 of it, IoU / ceiling,
fingertip recall, median NN CV, steps and seconds of the simulation (and their ratio to the first).

``obstacles``: each shape of ``benchmarks/shape_assembly.py`` is drawn on the right of a wider
canvas; the colony starts on the left (``start=``), and a bar (30 px wide, open 40 px at top
and bottom) stands between them. Each case runs without and with the bar, and with a disc in the
middle of the shape (``pillar``: subtracted from the target). Per case: IoU against the target
(the shape less the obstacle), its ceiling, entering rate, the most particles inside the
obstacle at any step (``inside``, pixel-exact, every step and the end), the least clearance
from it over the run (spacings), steps and seconds.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from dataclasses import replace
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import cv2  # noqa: E402
import numpy as np  # noqa: E402

from evenness import BUNDLED, held_out, run as run_image  # noqa: E402
from shape_assembly import SHAPES  # noqa: E402
from pipeline.run.imitate import simulate  # noqa: E402
from pipeline.mapper.build import START_SPREAD, plan_for_mask  # noqa: E402
from pipeline.errors import FluidhandError  # noqa: E402
from pipeline.run.spec import RunSpec  # noqa: E402
from pipeline.scoring import Colony, score  # noqa: E402
from pipeline.vision import HandShape  # noqa: E402
from tables import write_csv  # noqa: E402


def control_settings(preset: str, particles: int | None, name: str):
    """``field``, ``targets``, ``local`` or ``local:R`` (sensing radius ``R`` spacings) under ``preset``, as
    ``--control`` gives it (:meth:`~pipeline.run.spec.RunSpec.of`)."""
    control, _, sense = name.partition(":")
    s = RunSpec.of(preset, particles=particles, control=control).settings
    return replace(s, sense=float(sense)) if sense else s


# ---------------------------------------------------------------------------------------------- controls
def controls(a) -> int:
    names = a.controls.split(",")
    paths = [] if a.no_bundled else sorted(p for p in BUNDLED.iterdir() if p.suffix in (".jpg", ".png"))
    paths += held_out(a.held)
    if a.folder is not None:
        from eval_imitation import images

        paths += [a.folder / rel for rel, _ in images(a.folder, a.limit)]
    rows, warm = [], False
    for p in paths:
        try:
            if not warm:  # compile every controller outside the timings
                for name in names:
                    run_image(p, control_settings(a.preset, a.particles, name))
                warm = True
            done = [run_image(p, control_settings(a.preset, a.particles, name)) for name in names]
        except FluidhandError as e:  # no hand found (a folder's no-hand photos): left out, for every controller
            print(f"  {p.name[:30]:30s} skipped: {e}", flush=True)
            continue
        for name, r in zip(names, done):
            r.update(image=p.name, control=name)
            rows.append(r)
            print(f"  {p.name[:30]:30s} {name:10s} iou={r['iou']:.4f} tips={r['tips']:.3f} nn_cv={r['nn_cv']:.3f} "
                  f"steps={r['steps']} s={r['s']:.2f}", flush=True)
    if a.out:
        a.out.mkdir(parents=True, exist_ok=True)
        write_csv(a.out / "robots_controls.csv", rows)
    ref = {r["image"]: r for r in rows if r["control"] == names[0]}
    budget = RunSpec.of(a.preset, particles=a.particles).settings.particles
    print(f"\n{len(rows) // len(names)} images, preset {a.preset}, budget {budget}; IoU and tip recall means, "
          f"the rest medians; shortfall = {names[0]}'s IoU - this IoU on the same image")
    print("| controller | mean IoU | worst IoU | mean shortfall | largest shortfall | within 0.01 | IoU / ceiling "
          "| tip recall | NN CV | steps | s | s ratio |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    t0 = None
    for name in names:
        rs = [r for r in rows if r["control"] == name]
        gap = [ref[r["image"]]["iou"] - r["iou"] for r in rs]
        s = float(np.median([r["s"] for r in rs]))
        t0 = s if t0 is None else t0
        print(f"| {name} | {np.mean([r['iou'] for r in rs]):.4f} | {min(r['iou'] for r in rs):.4f} | "
              f"{np.mean(gap):+.4f} | {max(gap):+.4f} | {sum(g <= 0.01 for g in gap)} / {len(gap)} | "
              f"{np.mean([r['iou'] / r['ceiling'] for r in rs]):.4f} | "
              f"{np.nanmean([r['tips'] for r in rs]):.3f} | {np.median([r['nn_cv'] for r in rs]):.3f} | "
              f"{np.median([r['steps'] for r in rs]):.0f} | {s:.3f} | {s / t0:.2f} |")
    return 0


# ---------------------------------------------------------------------------------------------- obstacles
BAR_W, GAP = 30, 40  # px: the bar's width, and the openings left above and below it


def scene(shape: str) -> tuple[np.ndarray, np.ndarray, np.ndarray, tuple[float, float]]:
    """``(target, bar, pillar, start)``: the shape on the right of a canvas, a bar between it and the start
    on the left, a disc in the shape's middle; ``start`` ``(x, y)`` px clears the bar by two spacings' room."""
    m = SHAPES[shape]()
    area = np.count_nonzero(m)
    r = START_SPREAD * math.sqrt(area / math.pi)  # the start disc's radius in pixels, whatever the budget
    left = int(2 * r + 20)
    h, w = max(m.shape[0], int(2 * r) + 10), left + BAR_W + 20 + m.shape[1]
    target = np.zeros((h, w), np.uint8)
    y0 = (h - m.shape[0]) // 2
    target[y0:y0 + m.shape[0], left + BAR_W + 20:] = m
    bar = np.zeros_like(target)
    bar[GAP:h - GAP, left:left + BAR_W] = 1
    pillar = np.zeros_like(target)
    ys, xs = np.nonzero(target)
    depth = cv2.distanceTransform(target, cv2.DIST_L2, 5)
    cv2.circle(pillar, (int(xs.mean()), int(ys.mean())), max(4, int(0.5 * depth.max())), 1, -1)
    return target, bar, pillar, (r + 5.0, h / 2)


def run_obstacle(target, obstacle, start, settings, seed: int) -> dict:
    t0 = time.perf_counter()
    plan = plan_for_mask(target, settings, seed, obstacle=obstacle, start=start)
    sim, _ = simulate(plan)
    wall = time.perf_counter() - t0
    st = sim.state
    ctrl = sim.body_force.__self__.ctrl
    colony = Colony(st.positions, st.velocities, st.rho.copy(), st.m.copy(), plan.scene.h, plan.dx, plan.scene.kernel)
    s = score(HandShape.from_mask(plan.mask), colony)
    out = dict(iou=float(s["iou"]), ceiling=float(s["iou_ceiling"]), entering=float(s["entering_rate"]),
               steps=sim.steps, s=wall, n=plan.n, inside=0, clearance=float("nan"))
    if obstacle is not None:
        ctrl.watch_obstacle(st)  # the end state too: the controller saw every step's start
        out.update(inside=ctrl.obstacle_hits, clearance=ctrl.obstacle_clearance)
    return out


def obstacles(a) -> int:
    names = a.controls.split(",")
    ns = [int(v) for v in a.n.split(",") if v]
    rows = []
    for shape in a.shapes.split(","):
        target, bar, pillar, start = scene(shape)
        for n in ns:
            for name in names:
                s = control_settings(a.preset, n, name)
                for case, ob in (("none", None), ("bar", bar), ("pillar", pillar)):
                    rs = [run_obstacle(target, ob, start, s, seed) for seed in range(a.seed, a.seed + a.seeds)]
                    r = {k: float(np.median([x[k] for x in rs])) for k in rs[0]}
                    r.update(inside=max(x["inside"] for x in rs), clearance=min(x["clearance"] for x in rs),
                             shape=shape, N=n, control=name, case=case)
                    rows.append(r)
                    print(f"  {shape:9s} N={n:<5d} {name:8s} {case:6s} iou={r['iou']:.4f} ceil={r['ceiling']:.4f} "
                          f"enter={r['entering']:.3f} inside={r['inside']} clear={r['clearance']:.2f} "
                          f"steps={r['steps']:.0f} s={r['s']:.2f}", flush=True)
    if a.out:
        a.out.mkdir(parents=True, exist_ok=True)
        write_csv(a.out / "robots_obstacles.csv", rows)
    print(f"\npreset {a.preset}, medians over {a.seeds} seed(s); inside: the most particles inside the obstacle at "
          "any step (max over seeds); clearance: the least distance from it over the run, spacings (min over seeds)")
    print("| shape | N | controller | IoU no obstacle | IoU bar | IoU pillar | ceiling (bar / pillar) | entering "
          "(bar / pillar) | inside (bar / pillar) | clearance (bar / pillar) | steps (none / bar) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    key = {(r["shape"], r["N"], r["control"], r["case"]): r for r in rows}
    for shape in a.shapes.split(","):
        for n in ns:
            for name in names:
                o, b, p = (key[(shape, n, name, c)] for c in ("none", "bar", "pillar"))
                print(f"| {shape} | {n} | {name} | {o['iou']:.4f} | {b['iou']:.4f} | {p['iou']:.4f} | "
                      f"{b['ceiling']:.4f} / {p['ceiling']:.4f} | {b['entering']:.3f} / {p['entering']:.3f} | "
                      f"{b['inside']} / {p['inside']} | {b['clearance']:.2f} / {p['clearance']:.2f} | "
                      f"{o['steps']:.0f} / {b['steps']:.0f} |")
    return 0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="what", required=True)
    c = sub.add_parser("controls", help="the decentralised controller beside the global one, on photos")
    c.add_argument("--controls", default="field,local")
    c.add_argument("--held", type=int, default=4)
    c.add_argument("--no-bundled", action="store_true")
    c.add_argument("--folder", type=Path)
    c.add_argument("--limit", type=int)
    c.add_argument("--particles", type=int)
    o = sub.add_parser("obstacles", help="a bar between start and shape, a pillar in the shape")
    o.add_argument("--controls", default="field,local")
    o.add_argument("--shapes", default="star,R,hand")
    o.add_argument("--n", default="200,2000")
    o.add_argument("--seed", type=int, default=0)
    o.add_argument("--seeds", type=int, default=2)
    for p in (c, o):
        p.add_argument("--preset", default="balanced")
        p.add_argument("--out", type=Path)
    a = ap.parse_args(argv)
    for name in a.controls.split(","):
        try:  # a bad name fails here, before any run
            control_settings(a.preset, None, name)
        except FluidhandError as e:
            print(f"robots: error: {e}", file=sys.stderr)
            return 2
    return controls(a) if a.what == "controls" else obstacles(a)


if __name__ == "__main__":
    sys.exit(main())
