"""Evaluate the vision stage on a labelled folder.

Usage::

    python benchmarks/eval_vision.py DATASET_DIR [--limit K] [--out DIR] [--work-side N] [--method tutorial]
        [--segmenter auto|learned|learned-colour|classical] [--no-count-network] [--sessions S1,S2]
        [--paint-out [--with-arms]]

``DATASET_DIR/labels.csv`` has columns ``file`` and ``finger_count`` (``none``:
no hand in view; empty: not labelled, the photo then counts only for its
boxes), optionally ``gesture`` (preshape ground truth where it maps to ours),
``mask`` (a mask file for mask IoU), hand boxes ``xmin, ymin, xmax, ymax`` and
``session``. Several rows of one file are several hands of one photo: its
finger count is scored only when it shows one hand. Prints finger-count
accuracy (exact and within +-1, per count and per session), preshape
accuracy, per-gesture accuracy, mask IoU, where boxes exist the palm centre
inside a true box and the IoU of the found hand's box (and the detector's)
with the best-matching true box, the "no hand" rate on empty scenes and the
false "no hand" rate on hand photos, a confusion matrix (also saved as PNG)
and the median time per image; writes ``DIR/vision_eval.csv``.

``--sessions`` keeps only those sessions (the held-out ones of the detector's
training: ``55,996``); ``--paint-out`` paints every labelled box out of its
photo (:func:`cv2.inpaint`, the hands-free rooms that measure "no hand"), and with
``--with-arms`` each box down to the photo's bottom edge too (``detector_data.arm_boxes``: the
forearm below a raised hand goes with it, so what is left is a room, not an arm whose
hand is smudged);
``--no-count-network`` leaves the learned path's count to the geometry (the count
network does not run: the version before it, for comparison).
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
from pipeline.vision.segmenters import Learned, choose  # noqa: E402


class WithoutCounter:
    """The segmenter ``method`` would choose, its learned path without the finger-count network."""

    name = "without-counter"

    def __init__(self, method: str):
        self.method = method

    def find(self, rgb, binary, work_side):
        chosen = choose(binary, "learned" if self.method == "learned-colour" else self.method)
        if isinstance(chosen, Learned):
            chosen = Learned(masker=None if self.method == "learned-colour" else "default", counter=None)
        return chosen.find(rgb, binary, work_side)
from tutorial_counter import count_fingers  # noqa: E402
from tables import rate, write_csv  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "training"))
from detector_data import arm_boxes, inpaint_boxes  # noqa: E402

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


def read_rows(labels: Path, sessions: set[str] | None) -> list[dict]:
    """One entry per file: its first row's fields, ``boxes`` (k, 4) and ``hands`` (rows of the file)."""
    by_file: dict[str, dict] = {}
    for r in csv.DictReader(labels.open()):
        if sessions and r.get("session") not in sessions:
            continue
        e = by_file.setdefault(r["file"], dict(r, boxes=[], hands=0))
        e["hands"] += 1
        if all(r.get(k) not in (None, "") for k in ("xmin", "ymin", "xmax", "ymax")):
            e["boxes"].append([float(r[k]) for k in ("xmin", "ymin", "xmax", "ymax")])
    return list(by_file.values())


def box_iou(a, b) -> float:
    ix = max(0.0, min(a[2], b[2]) - max(a[0], b[0]))
    iy = max(0.0, min(a[3], b[3]) - max(a[1], b[1]))
    inter = ix * iy
    return inter / max(1e-9, (a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - inter)


def truth_of(r: dict, painted: bool) -> int | None:
    """-1: no hand in view; 0-5: the count of a one-hand photo; None: not scored for the count."""
    fc = (r.get("finger_count") or "").strip()
    if painted or fc == "none":
        return -1
    if fc == "" or r["hands"] != 1:
        return None
    return int(fc)


def main() -> int:
    ap = argparse.ArgumentParser(description="evaluate the vision stage on a labelled folder")
    ap.add_argument("dataset", type=Path)
    ap.add_argument("--limit", type=int, default=None, help="evaluate every k-th image to keep about K")
    ap.add_argument("--out", type=Path, default=Path("out/eval_vision"))
    ap.add_argument("--work-side", type=int, default=None)
    ap.add_argument("--method", choices=("fluidhand", "tutorial"), default="fluidhand",
                    help="tutorial: the fixed-threshold baseline of benchmarks/tutorial_counter.py")
    ap.add_argument("--segmenter", choices=("auto", "learned", "learned-colour", "classical"), default="auto",
                    help="learned-colour: the detector's crop cut by the colour score, without the mask network")
    ap.add_argument("--no-count-network", action="store_true",
                    help="the learned path without the finger-count network: the geometry's count")
    ap.add_argument("--sessions", default=None, help="comma-separated sessions to keep")
    ap.add_argument("--paint-out", action="store_true", help="paint the labelled boxes out: empty rooms")
    ap.add_argument("--with-arms", action="store_true",
                    help="with --paint-out: paint each box out down to the photo's bottom edge (the forearm too)")
    a = ap.parse_args()
    if a.with_arms and not a.paint_out:
        print("eval_vision: error: --with-arms needs --paint-out", file=sys.stderr)
        return 2
    labels = a.dataset / "labels.csv"
    if not labels.is_file():
        print(f"eval_vision: error: {labels} not found", file=sys.stderr)
        return 2
    rows = read_rows(labels, set(a.sessions.split(",")) if a.sessions else None)
    if a.paint_out:
        rows = [r for r in rows if r["boxes"]]
    if a.limit and len(rows) > a.limit:
        rows = rows[:: max(1, len(rows) // a.limit)][: a.limit]
    if not rows:
        print(f"eval_vision: error: no rows to evaluate in {labels}", file=sys.stderr)
        return 2
    a.out.mkdir(parents=True, exist_ok=True)
    conf, per, times, ious, shape_ok, out_rows = Counter(), defaultdict(list), [], [], [], []
    per_session, in_box, box_ious, det_ious, paths, missed = defaultdict(list), [], [], [], Counter(), []
    kw = {"work_side": a.work_side} if a.work_side else {}
    if a.method == "fluidhand":
        kw["segmenter"] = Learned(masker=None) if a.segmenter == "learned-colour" else a.segmenter
        if a.no_count_network:
            kw["segmenter"] = WithoutCounter(a.segmenter)
    for r in rows:
        path = a.dataset / r["file"]
        truth = truth_of(r, a.paint_out)
        boxes = [] if a.paint_out else r["boxes"]
        src = path
        if a.paint_out:
            img = load_image(path)
            painted = np.array(r["boxes"], np.float32)
            src = inpaint_boxes(img, arm_boxes(painted, img.shape[0]) if a.with_arms else painted)
        t = time.perf_counter()
        try:
            if a.method == "tutorial":
                c = count_fingers(load_image(src))
                hand, pred, label, err = None, -1 if c is None else c, "", ""
            else:
                hand = perceive(src, **kw)
                pred, label, err = hand.finger_count, hand.preshape, ""
        except FluidhandError as e:
            hand, pred, label, err = None, -1, "none", str(e)
        times.append(time.perf_counter() - t)
        if hand is not None:
            paths[hand.path] += 1
        if truth is not None:
            conf[(truth, pred)] += 1
            per_session[r.get("session", "")].append(pred == truth)
        gesture = r.get("gesture") or r.get("label") or ""
        if truth is not None:
            per[gesture].append(pred == truth)
        if gesture in GESTURE_TO_PRESHAPE and truth is not None:
            shape_ok.append(label == GESTURE_TO_PRESHAPE[gesture])
        iou = float("nan")
        if r.get("mask"):  # a hand we did not find scores 0
            m = load_image(a.dataset / r["mask"])[:, :, 0] > 127
            found = hand.mask > 0 if hand is not None else np.zeros_like(m)
            iou = np.count_nonzero(m & found) / max(1, np.count_nonzero(m | found))
            ious.append(iou)
        inside, biou = "", float("nan")
        if boxes:
            missed.append(hand is None)
            if hand is not None:
                cx, cy = hand.palm_center
                inside = any(b[0] <= cx <= b[2] and b[1] <= cy <= b[3] for b in boxes)
                ys, xs = np.nonzero(hand.mask)
                hb = (xs.min(), ys.min(), xs.max() + 1, ys.max() + 1)
                biou = max(box_iou(hb, b) for b in boxes)
                box_ious.append(biou)
                if hand.detection_box is not None:
                    det_ious.append(max(box_iou(hand.detection_box, b) for b in boxes))
            in_box.append((bool(inside), truth, r.get("session", "")))
        out_rows.append({"file": r["file"], "finger_count": "" if truth is None else truth, "predicted": pred,
                         "preshape": label, "gesture": gesture, "error": err, "mask_iou": round(iou, 4),
                         "palm_in_box": inside, "box_iou": round(biou, 4),
                         "path": "" if hand is None else hand.path,
                         "detection": "" if hand is None or hand.detection is None else round(hand.detection, 3),
                         "network_count": "" if hand is None or hand.network_count is None else hand.network_count,
                         "ms": round(1e3 * times[-1], 2)})
    n = sum(conf.values())
    print(f"dataset {a.dataset}  images {len(rows)}  (finger count scored on {n})"
          + (f"  segmenter {a.segmenter}, paths {dict(paths)}" if a.method == "fluidhand" else ""))
    if n:
        k_exact = sum(v for (g, p), v in conf.items() if g == p)
        exact = k_exact / n
        within = sum(v for (g, p), v in conf.items() if (g == p) or (g >= 0 and p >= 0 and abs(g - p) <= 1)) / n
        print(f"finger count exact      {100 * exact:6.1f} %  (95 % interval {rate(k_exact, n).split(' % ')[1]})")
        print(f"finger count within +-1 {100 * within:6.1f} %")
    if shape_ok and a.method != "tutorial":
        print(f"preshape (where labels map) {100 * np.mean(shape_ok):6.1f} %  ({len(shape_ok)} images)")
    if ious:
        print(f"mask IoU mean {np.mean(ious):.3f}, at least 0.8 on {100 * np.mean(np.array(ious) >= 0.8):.1f} % "
              f"({len(ious)} masks; a hand not found counts 0)")
    if in_box:
        k_in = sum(x[0] for x in in_box)
        print(f"palm centre inside a true box {100 * k_in / len(in_box):6.1f} %  ({len(in_box)} photos "
              f"with boxes; 'no hand' counts as outside; 95 % interval {rate(k_in, len(in_box)).split(' % ')[1]})")
        print(f"false 'no hand' on photos with boxes {100 * np.mean(missed):.1f} %")
        if box_ious:
            print(f"found hand's box IoU mean {np.mean(box_ious):.3f}, >= 0.5 on "
                  f"{100 * np.mean(np.array(box_ious) >= 0.5):.1f} % (of the hands found)")
        if det_ious:
            print(f"detector's box IoU mean {np.mean(det_ious):.3f}, >= 0.5 on {100 * np.mean(np.array(det_ious) >= 0.5):.1f} %")
        print("  rates with their 95 % Wilson intervals: [low, high]")
        print("  | count | photos | palm in box | finger count exact |\n  |---|---|---|---|")
        for c in sorted({x[1] for x in in_box if x[1] is not None}) + [None]:
            v = [x[0] for x in in_box if x[1] == c]
            ok = [conf.get((c, c), 0), sum(conf.get((c, p), 0) for p in range(-1, 6))] if c is not None else [0, 0]
            if v:
                print(f"  | {'two hands / unlabelled' if c is None else c} | {len(v)} | {rate(sum(v), len(v))} | "
                      f"{rate(*ok)} |")
        sess = sorted({x[2] for x in in_box})
        if len(sess) > 1:
            print("  | session | photos | palm in box | finger count exact |\n  |---|---|---|---|")
            for s_ in sess:
                v = [x[0] for x in in_box if x[2] == s_]
                f = per_session.get(s_, [])
                print(f"  | {s_} | {len(v)} | {rate(sum(v), len(v))} | "
                      f"{f'{rate(sum(f), len(f))} ({len(f)})' if f else '-'} |")
    print(f"no hand found           {sum(v for (g, p), v in conf.items() if p < 0)}")
    empty = sum(v for (g, p), v in conf.items() if g < 0)
    if empty:
        print(f"  of {empty} scenes without a hand, said 'no hand' on "
              f"{conf.get((-1, -1), 0)} ({100 * conf.get((-1, -1), 0) / empty:.1f} %; "
              f"95 % interval {rate(conf.get((-1, -1), 0), empty).split(' % ')[1]})")
    hands = sum(v for (g, p), v in conf.items() if g >= 0)
    if hands:
        print(f"  of {hands} hand photos (scored for the count), said 'no hand' on "
              f"{sum(v for (g, p), v in conf.items() if g >= 0 > p)} "
              f"({100 * sum(v for (g, p), v in conf.items() if g >= 0 > p) / hands:.1f} %)")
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
