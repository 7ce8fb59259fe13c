"""Evaluate the vision stage on a labelled folder.

Usage::

    python benchmarks/eval_vision.py DATASET_DIR [--limit K] [--out DIR] [--work-side N] [--method tutorial]

``DATASET_DIR/labels.csv`` has columns ``file`` and ``finger_count``, optionally
``gesture`` (preshape ground truth where it maps to ours) and ``mask`` (a mask
file for mask IoU). Prints finger-count accuracy (exact and within +-1),
preshape accuracy, per-gesture accuracy, mask IoU, a confusion matrix (also
saved as PNG) and the median time per image; writes ``DIR/vision_eval.csv``.
"""

from __future__ import annotations

import argparse
import csv
import sys
import time
from collections import Counter, defaultdict
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import cv2  # noqa: E402
import numpy as np  # noqa: E402

from pipeline.errors import FluidhandError  # noqa: E402
from pipeline.vision import load_image, perceive  # noqa: E402
from tutorial_counter import count_fingers  # noqa: E402
from tables import write_csv  # noqa: E402

# dataset gesture names -> our preshape labels (only those that are the same hand shape)
GESTURE_TO_PRESHAPE = {"O_ring": "O_ring", "point": "point", "V": "V", "four": "four", "open_palm": "open_palm",
                       "ok": "ok", "fist": "fist", "five": "open_palm", "peace": "V"}


def confusion_png(conf: Counter, path: Path) -> None:
    counts = list(range(6))
    labels = ([-1] if any(g < 0 for g, _ in conf) else []) + counts  # rows; -1: no hand in view
    cell = 48
    img = np.full(((len(labels) + 2) * cell, (len(counts) + 3) * cell, 3), 255, np.uint8)
    top = max(conf.values()) if conf else 1
    for i, g in enumerate(labels):
        cv2.putText(img, "none" if g < 0 else str(g), (4, (i + 2) * cell - cell // 3), cv2.FONT_HERSHEY_SIMPLEX, 0.6, 0, 1)
        for j, p in enumerate([-1] + counts):
            v = conf.get((g, p), 0)
            shade = int(255 - 200 * v / top)
            x0, y0 = (j + 1) * cell + cell // 2, (i + 1) * cell
            cv2.rectangle(img, (x0, y0), (x0 + cell - 2, y0 + cell - 2), (shade, shade, 255), -1)
            cv2.putText(img, str(v), (x0 + 8, y0 + 30), cv2.FONT_HERSHEY_SIMPLEX, 0.5, 0, 1)
    for j, p in enumerate(["none"] + counts):
        cv2.putText(img, str(p), ((j + 1) * cell + cell // 2 + 8, cell - 12), cv2.FONT_HERSHEY_SIMPLEX, 0.5, 0, 1)
    cv2.putText(img, "rows: true count, columns: predicted", (8, img.shape[0] - 16), cv2.FONT_HERSHEY_SIMPLEX,
                0.5, 0, 1)
    cv2.imwrite(str(path), img)


def main() -> int:
    ap = argparse.ArgumentParser(description="evaluate the vision stage on a labelled folder")
    ap.add_argument("dataset", type=Path)
    ap.add_argument("--limit", type=int, default=None, help="evaluate every k-th image to keep about K")
    ap.add_argument("--out", type=Path, default=Path("out/eval_vision"))
    ap.add_argument("--work-side", type=int, default=None)
    ap.add_argument("--method", choices=("fluidhand", "tutorial"), default="fluidhand",
                    help="tutorial: the fixed-threshold baseline of benchmarks/tutorial_counter.py")
    a = ap.parse_args()
    labels = a.dataset / "labels.csv"
    if not labels.is_file():
        print(f"eval_vision: error: {labels} not found", file=sys.stderr)
        return 2
    rows = list(csv.DictReader(labels.open()))
    if a.limit and len(rows) > a.limit:
        rows = rows[:: max(1, len(rows) // a.limit)][: a.limit]
    a.out.mkdir(parents=True, exist_ok=True)
    conf, per, times, ious, shape_ok, out_rows = Counter(), defaultdict(list), [], [], [], []
    kw = {"work_side": a.work_side} if a.work_side else {}
    for r in rows:
        path = a.dataset / r["file"]
        truth = -1 if r["finger_count"] == "none" else int(r["finger_count"])  # none: no hand in view
        t = time.perf_counter()
        try:
            if a.method == "tutorial":
                c = count_fingers(load_image(path))
                hand, pred, label, err = None, -1 if c is None else c, "", ""
            else:
                hand = perceive(path, **kw)
                pred, label, err = hand.finger_count, hand.preshape, ""
        except FluidhandError as e:
            hand, pred, label, err = None, -1, "none", str(e)
        times.append(time.perf_counter() - t)
        conf[(truth, pred)] += 1
        gesture = r.get("gesture") or r.get("label") or ""
        per[gesture].append(pred == truth)
        if gesture in GESTURE_TO_PRESHAPE:
            shape_ok.append(label == GESTURE_TO_PRESHAPE[gesture])
        iou = float("nan")
        if r.get("mask"):  # a hand we did not find scores 0
            m = load_image(a.dataset / r["mask"])[:, :, 0] > 127
            found = hand.mask > 0 if hand is not None else np.zeros_like(m)
            iou = np.count_nonzero(m & found) / max(1, np.count_nonzero(m | found))
            ious.append(iou)
        out_rows.append({"file": r["file"], "finger_count": truth, "predicted": pred, "preshape": label,
                         "gesture": gesture, "error": err, "mask_iou": round(iou, 4), "ms": round(1e3 * times[-1], 2)})
    n = len(rows)
    exact = sum(v for (g, p), v in conf.items() if g == p) / n
    within = sum(v for (g, p), v in conf.items() if (g == p) or (g >= 0 and p >= 0 and abs(g - p) <= 1)) / n
    print(f"dataset {a.dataset}  images {n}")
    print(f"finger count exact      {100 * exact:6.1f} %")
    print(f"finger count within +-1 {100 * within:6.1f} %")
    if shape_ok and a.method != "tutorial":
        print(f"preshape (where labels map) {100 * np.mean(shape_ok):6.1f} %  ({len(shape_ok)} images)")
    if ious:
        print(f"mask IoU mean {np.mean(ious):.3f}, at least 0.8 on {100 * np.mean(np.array(ious) >= 0.8):.1f} % "
              f"({len(ious)} masks; a hand not found counts 0)")
    print(f"no hand found           {sum(v for (g, p), v in conf.items() if p < 0)}")
    empty = sum(v for (g, p), v in conf.items() if g < 0)
    if empty:
        print(f"  of {empty} scenes without a hand, said 'no hand' on "
              f"{conf.get((-1, -1), 0)} ({100 * conf.get((-1, -1), 0) / empty:.1f} %)")
    print(f"median time per image   {1e3 * np.median(times):.1f} ms")
    print("\nper gesture")
    for g, v in sorted(per.items()):
        print(f"  {g:<20} {100 * np.mean(v):6.1f} %  ({len(v)})")
    print("\nconfusion (rows true none,0..5, columns predicted none,0..5)")
    for g in range(-1 if empty else 0, 6):
        print(f"  {'none' if g < 0 else g:>4}: " + " ".join(f"{conf.get((g, p), 0):4d}" for p in range(-1, 6)))
    confusion_png(conf, a.out / "confusion.png")
    write_csv(a.out / "vision_eval.csv", out_rows)
    print(f"\nwrote {a.out}/confusion.png and vision_eval.csv")
    return 0


if __name__ == "__main__":
    sys.exit(main())
