"""Measure the speed/accuracy trade, its Pareto front, and the stability map.

Usage::

    python benchmarks/tradeoff.py FOLDER [--out DIR] [--limit K] [--no-stability]

Sweeps, one knob at a time around the ``balanced`` preset (plus a particle-count
ladder at each kernel): particle count, h / spacing, kernel, CFL number, early
stopping tolerance (0 = run the whole schedule), artificial viscosity on/off,
schedule length, and the vision working size. For every configuration over
the images of FOLDER it records the median wall time per image, mean IoU,
re-recognition rate, mean Hausdorff95 and the divergence count.

Writes ``DIR/tradeoff.csv``, ``DIR/pareto.png`` (time on a log axis vs IoU,
Pareto front joined, presets marked), ``DIR/tradeoff.md`` (the front as a
Markdown table) and, unless ``--no-stability``, ``DIR/stability.csv`` and
``DIR/stability.png``: extreme settings (tiny and huge h, fixed dt far above
the bound, huge forces, very few and very many particles), each recorded as
finite+converged, finite, or the named error it stopped with.
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
import time
from dataclasses import replace
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import cv2  # noqa: E402
import numpy as np  # noqa: E402

from pipeline.errors import FluidhandError, NeighbourOverflow, SimulationDiverged  # noqa: E402
from pipeline.imitation import imitate  # noqa: E402
from pipeline.presets import PRESETS, SETTLE_TOL  # noqa: E402
from tables import write_csv  # noqa: E402

EXTS = {".jpg", ".jpeg", ".png", ".bmp", ".tif", ".tiff", ".webp"}


def controller_configs() -> list[tuple[str, dict]]:
    """Both controllers at the same budgets and schedules: the presets' choice of controller is read off these."""
    out = []
    for control in ("field", "targets"):
        for n in (400, 1000, 2000, 3000):
            out.append((f"{control} n{n}", {"settings": replace(PRESETS["balanced"], control=control, particles=n)}))
        out.append((f"{control} n400 short", {"settings": replace(PRESETS["fast"], control=control)}))
        out.append((f"{control} accurate", {"settings": replace(PRESETS["accurate"], control=control)}))
    return out


def configs(subset: str = "all") -> list[tuple[str, dict]]:
    base = PRESETS["balanced"]
    out = [("preset fast", {"settings": PRESETS["fast"]}), ("preset balanced", {"settings": base}),
           ("preset accurate", {"settings": PRESETS["accurate"]})]
    out += controller_configs()
    if subset == "controllers":
        return out
    for n in (200, 400, 700, 1500, 2000, 3000):
        out.append((f"particles {n}", {"settings": replace(base, particles=n)}))
    for n in (400, 1000):
        for k in ("cubic_spline", "wendland_c2"):
            out.append((f"{k} n{n}", {"settings": replace(base, particles=n, kernel=k)}))
    for hf in (1.0, 1.6, 2.0):
        out.append((f"h {hf} dx", {"settings": replace(base, hfac=hf)}))
    for c in (0.15, 0.6, 1.0):
        out.append((f"cfl {c}", {"settings": replace(base, cfl=c)}))
    for tol in (0.0, 0.005, 0.05, 0.1):
        out.append((f"settle_tol {tol:g}", {"settings": base, "settle_tol": tol}))
    for n in (300, 400, 700, 1000, 1500, 2000, 3000):  # the CFL number is the cheapest knob: ladder at 1.0
        out.append((f"cfl 1.0 n{n}", {"settings": replace(base, particles=n, cfl=1.0)}))
    for n in (400, 1000):
        out.append((f"cfl 1.0 n{n} short", {"settings": replace(base, particles=n, cfl=1.0, t_gather=1.0,
                                                                 t_branch=2.5, t_extend=5.0, t_end=8.0)}))
    out.append(("no artificial viscosity",
                {"settings": replace(base, terms=("pressure", "body_force", "attractors"))}))
    out.append(("short schedule", {"settings": replace(base, t_gather=1.0, t_branch=2.5, t_extend=5.0, t_end=8.0)}))
    out.append(("fast, short schedule", {"settings": replace(PRESETS["fast"], particles=300, t_gather=0.7,
                                                             t_branch=1.8, t_extend=3.5, t_end=6.0)}))
    for ws in (128, 512):
        out.append((f"vision {ws}px", {"settings": base, "work_side": ws}))
    return out


def stability_configs() -> list[tuple[str, dict]]:
    base = PRESETS["balanced"]
    out = []
    for hf in (0.3, 0.5, 3.0, 5.0):
        out.append((f"h {hf} dx", {"settings": replace(base, hfac=hf)}))
    for c in (2.0, 5.0, 20.0):
        out.append((f"cfl {c} (above the bound)", {"settings": replace(base, cfl=c)}))
    for g in (1e3, 1e4):
        out.append((f"attract {g:g}", {"settings": replace(base, attract=g)}))
        out.append((f"inward {g:g}", {"settings": replace(base, inward=g)}))
    out.append(("B 1000 (stiff)", {"settings": replace(base, B=1000.0)}))
    out.append(("particles 20", {"settings": replace(base, particles=20)}))
    out.append(("particles 10000", {"settings": replace(base, particles=10000, t_end=8.0, t_extend=6.0)}))
    return out


def run(files: list[Path], kw: dict) -> dict:
    times, ious, rerec, h95, diverged, failed, steps = [], [], [], [], 0, 0, []
    errors = set()
    for f in files:
        t = time.perf_counter()
        try:
            s = imitate(f, settle_tol=kw.get("settle_tol", SETTLE_TOL), settings=kw["settings"],
                        work_side=kw.get("work_side", 256)).scores
        except (SimulationDiverged, NeighbourOverflow) as e:
            diverged += 1
            errors.add(type(e).__name__)
            times.append(time.perf_counter() - t)
            continue
        except FluidhandError as e:
            failed += 1
            errors.add(type(e).__name__)
            continue
        times.append(time.perf_counter() - t)
        finite = all(math.isfinite(v) for v in (s["iou"], s["chamfer"]))
        if not finite:
            errors.add("non-finite score")
        ious.append(s["iou"])
        rerec.append(s["finger_count_colony"] == s["finger_count_target"])
        h95.append(s["hausdorff95"])
        steps.append(s["steps"])
    return {"images": len(files), "time_s_median": statistics.median(times) if times else float("nan"),
            "iou_mean": float(np.mean(ious)) if ious else float("nan"),
            "rerecognised": float(np.mean(rerec)) if rerec else float("nan"),
            "hausdorff95_mean": float(np.mean(h95)) if h95 else float("nan"),
            "steps_median": statistics.median(steps) if steps else 0, "diverged": diverged, "failed": failed,
            "errors": ";".join(sorted(errors))}


def dominated(r: dict, rows: list[dict], time_tol: float = 0.10, iou_tol: float = 0.002) -> bool:
    """Whether another configuration is clearly better: over 10 % faster and 0.002 IoU higher.

    The tolerances keep timing noise from pushing a configuration off the front
    (the same configuration measured twice differs by up to ~20 % here).
    """
    return any(o is not r and o["time_s_median"] < (1 - time_tol) * r["time_s_median"]
               and o["iou_mean"] > r["iou_mean"] + iou_tol for o in rows if math.isfinite(o["iou_mean"]))


def pareto(rows: list[dict]) -> list[dict]:
    pts = sorted((r for r in rows if math.isfinite(r["iou_mean"])), key=lambda r: r["time_s_median"])
    front, best = [], -1.0
    for r in pts:
        if r["iou_mean"] > best:
            front.append(r)
            best = r["iou_mean"]
    return front


def plot(rows: list[dict], front: list[dict], path: Path) -> None:
    w, h, m = 900, 560, 70
    img = np.full((h, w, 3), 255, np.uint8)
    ok = [r for r in rows if math.isfinite(r["iou_mean"]) and r["time_s_median"] > 0]
    t = np.log10([r["time_s_median"] for r in ok])
    q = np.array([r["iou_mean"] for r in ok])
    tx = (math.floor(t.min() * 2) / 2, math.ceil(t.max() * 2) / 2)
    qy = (math.floor(q.min() * 50) / 50, min(1.0, math.ceil(q.max() * 50) / 50 + 0.005))

    def xy(r):
        x = m + (math.log10(r["time_s_median"]) - tx[0]) / (tx[1] - tx[0]) * (w - 2 * m)
        y = h - m - (r["iou_mean"] - qy[0]) / (qy[1] - qy[0]) * (h - 2 * m)
        return int(x), int(y)

    cv2.rectangle(img, (m, m), (w - m, h - m), (0, 0, 0), 1)
    for e in np.arange(tx[0], tx[1] + 1e-9, 0.5):
        x = int(m + (e - tx[0]) / (tx[1] - tx[0]) * (w - 2 * m))
        cv2.line(img, (x, h - m), (x, h - m + 5), (0, 0, 0), 1)
        cv2.putText(img, f"{10 ** e:.2g}s", (x - 15, h - m + 22), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (0, 0, 0), 1)
    for v in np.linspace(qy[0], qy[1], 6):
        y = int(h - m - (v - qy[0]) / (qy[1] - qy[0]) * (h - 2 * m))
        cv2.putText(img, f"{v:.3f}", (8, y + 4), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (0, 0, 0), 1)
    cv2.putText(img, "median time per image (log)", (w // 2 - 110, h - 18), cv2.FONT_HERSHEY_SIMPLEX, 0.5, 0, 1)
    cv2.putText(img, "mean IoU", (8, m - 20), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 1)
    fp = [xy(r) for r in front]
    for a, b in zip(fp[:-1], fp[1:]):
        cv2.line(img, a, b, (40, 160, 40), 2, cv2.LINE_AA)
    for r in ok:
        p = xy(r)
        preset = r["config"].startswith("preset ")
        color = (200, 40, 40) if preset else ((40, 160, 40) if r in front else (120, 120, 120))
        cv2.circle(img, p, 6 if preset else 4, color, -1, cv2.LINE_AA)
        if preset or r in front:
            cv2.putText(img, r["config"], (p[0] + 7, p[1] - 5), cv2.FONT_HERSHEY_SIMPLEX, 0.4, color, 1)
    cv2.imwrite(str(path), cv2.cvtColor(img, cv2.COLOR_RGB2BGR))


def stability_plot(rows: list[dict], path: Path) -> None:
    cell, w = 28, 560
    img = np.full((cell * (len(rows) + 1), w, 3), 255, np.uint8)
    colors = {"converged": (60, 170, 60), "finite": (240, 190, 40), "error": (210, 60, 60)}
    for i, r in enumerate(rows):
        y = (i + 1) * cell
        cv2.rectangle(img, (4, y - cell + 4), (cell, y - 2), colors[r["outcome"]], -1)
        cv2.putText(img, f"{r['config']}: {r['outcome']} {r['detail']}"[:70], (cell + 8, y - 8),
                    cv2.FONT_HERSHEY_SIMPLEX, 0.45, (0, 0, 0), 1)
    cv2.putText(img, "green: finite and converged, yellow: finite, red: stopped with a named error",
                (4, img.shape[0] - 8), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (0, 0, 0), 1)
    cv2.imwrite(str(path), cv2.cvtColor(img, cv2.COLOR_RGB2BGR))


def main() -> int:
    ap = argparse.ArgumentParser(description="speed/accuracy trade, Pareto front and stability map")
    ap.add_argument("folder", type=Path)
    ap.add_argument("--out", type=Path, default=Path("out/tradeoff"))
    ap.add_argument("--limit", type=int, default=20, help="images used (evenly spaced)")
    ap.add_argument("--no-stability", action="store_true")
    ap.add_argument("--subset", choices=("all", "controllers"), default="all",
                    help="'controllers': only the presets and both controllers at each budget")
    a = ap.parse_args()
    files = sorted(p for p in a.folder.rglob("*") if p.suffix.lower() in EXTS)
    if not files:
        print(f"tradeoff: error: no images under {a.folder}", file=sys.stderr)
        return 2
    files = files[:: max(1, len(files) // a.limit)][: a.limit]
    a.out.mkdir(parents=True, exist_ok=True)
    imitate(files[0], preset="fast")  # compile outside the timings
    rows = []
    for name, kw in configs(a.subset):
        r = {"config": name, **run(files, kw)}
        rows.append(r)
        print(f"{name:<26} {r['time_s_median']:7.3f} s  IoU {r['iou_mean']:.4f}  rerec {r['rerecognised']:.2f}  "
              f"H95 {r['hausdorff95_mean']:.4f}  steps {r['steps_median']}  diverged {r['diverged']}", flush=True)
    write_csv(a.out / "tradeoff.csv", rows)
    front = pareto(rows)
    plot(rows, front, a.out / "pareto.png")
    md = ["| configuration | median s/image | mean IoU | re-recognised | Hausdorff95 | diverged |", "|---|---|---|---|---|---|"]
    for r in front:
        md.append(f"| {r['config']} | {r['time_s_median']:.3f} | {r['iou_mean']:.4f} | {r['rerecognised']:.2f} | "
                  f"{r['hausdorff95_mean']:.4f} | {r['diverged']} |")
    presets = [r for r in rows if r["config"].startswith("preset ")]
    md += ["", "| preset | median s/image | mean IoU | re-recognised | on the front |", "|---|---|---|---|---|"]
    for r in presets:
        md.append(f"| {r['config'][7:]} | {r['time_s_median']:.3f} | {r['iou_mean']:.4f} | {r['rerecognised']:.2f} | "
                  f"{'yes' if r in front else ('within noise' if not dominated(r, rows) else 'no')} |")
    (a.out / "tradeoff.md").write_text("\n".join(md) + "\n")
    print("\nPareto front\n" + "\n".join(md))
    if not a.no_stability:
        srows = []
        for name, kw in stability_configs():
            r = run(files[:3], kw)
            if r["errors"] and r["diverged"]:
                outcome, detail = "error", r["errors"]
            elif math.isfinite(r["iou_mean"]):
                outcome = "converged" if r["iou_mean"] > 0.8 else "finite"
                detail = f"IoU {r['iou_mean']:.3f}, {r['time_s_median']:.2f} s"
            else:
                outcome, detail = "error", r["errors"] or "failed"
            srows.append({"config": name, "outcome": outcome, "detail": detail, **r})
            print(f"stability {name:<28} {outcome:<9} {detail}", flush=True)
        write_csv(a.out / "stability.csv", srows)
        stability_plot(srows, a.out / "stability.png")
    print(f"\nwrote {a.out}/tradeoff.csv, pareto.png, tradeoff.md" + ("" if a.no_stability else ", stability.csv/png"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
