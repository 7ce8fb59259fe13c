"""Finger counts under camera and framing changes: how far the plain-photo accuracy carries.

Usage::

    python benchmarks/eval_variants.py DATASET_DIR [--limit K] [--out DIR] [--method tutorial] [--sessions S1,S2]
                                       [--variants "turned 90,turned 180"]

Each labelled photo of ``DATASET_DIR/labels.csv`` (as for ``eval_vision.py``)
is changed the way another camera, room or framing would change it, and
counted again: turned (90 and 180 degrees), mirrored (a left hand), the
skin darkened (Lab lightness x0.6 and x0.35 inside the hand's own mask: a
rough stand-in for darker skin, which the set lacks), under a
tungsten, a fluorescent or a cool (shade, blue x1.25) colour cast, one and two stops under-exposed (x0.73,
x0.53 in sRGB), through a dark and a bright tone curve (gamma 1.8 and 0.6:
shadows crushed, highlights washed out), with sensor noise (sigma 12), far from the camera (the photo set into
a frame 2.5 and 4 times its size made of its own background, the hand painted
out; fingers cut by the photo's top edge fade out there), and enlarged to 640 px. Prints
one row per variant (exact, within +-1, "no hand" said, over- and
under-counts, median ms) and writes ``DIR/variants.csv``. With ``--sessions`` (``hands-indoor``)
only the one-hand photos of those capture sessions are taken. Where the labels give the hand's box
(``xmin, ymin, xmax, ymax``), the box is moved with the photo (:data:`BOX_MOVES`) and each row also
gives how often the palm centre lies inside it ("no hand" counts as outside), with its 95 % Wilson
interval, and ``--misses FILE`` lists the photos whose palm does not (variant, file, count, palm).
"""

from __future__ import annotations

import argparse
import csv
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import cv2  # noqa: E402
import numpy as np  # noqa: E402

from pipeline.errors import FluidhandError  # noqa: E402
from pipeline.vision import load_image, perceive  # noqa: E402
from tables import rate, write_csv  # noqa: E402
from tutorial_counter import count_fingers  # noqa: E402


def _gains(img: np.ndarray, rgb: tuple[float, float, float]) -> np.ndarray:
    return np.clip(img.astype(np.float32) * np.array(rgb, np.float32), 0, 255).astype(np.uint8)


def _gamma(img: np.ndarray, g: float) -> np.ndarray:
    return (255.0 * (img / 255.0) ** g).astype(np.uint8)


def _far(img: np.ndarray, f: float) -> np.ndarray:
    """The photo at the bottom centre of a frame ``f`` times larger (the arm still enters from below).

    The frame is the photo's own background, the hand painted out
    (:func:`cv2.inpaint` over its dilated mask), its border carried outwards
    and blurred; the photo is blended in over a 6 px fade at its top and
    sides, so no seam is left.
    """
    h, w = img.shape[:2]
    try:
        hand = perceive(img).mask
    except FluidhandError:
        hand = np.zeros((h, w), np.uint8)
    hand = cv2.dilate(hand, np.ones((9, 9), np.uint8))
    bg = cv2.inpaint(img, hand, 5, cv2.INPAINT_TELEA)
    y0, x0 = int(h * (f - 1)), int(w * (f - 1) / 2)
    frame = cv2.copyMakeBorder(bg, y0, 0, x0, x0, cv2.BORDER_REPLICATE)
    frame = cv2.GaussianBlur(frame, (0, 0), w / 8).astype(np.float32)
    ramp = np.clip(np.minimum.outer(np.arange(h), np.minimum(np.arange(w), np.arange(w)[::-1])) / 6.0, 0, 1)
    frame[y0:, x0:x0 + w] = ramp[..., None] * img + (1 - ramp[..., None]) * frame[y0:, x0:x0 + w]
    return frame.astype(np.uint8)


def _skin(img: np.ndarray, lightness: float) -> np.ndarray:
    """The hand's skin darkened: its Lab lightness times ``lightness`` (its own mask, feathered by 2 px)."""
    try:
        hand = perceive(img).mask.astype(np.float32)
    except FluidhandError:
        return img
    alpha = cv2.GaussianBlur(hand, (5, 5), 0)[..., None]
    lab = cv2.cvtColor(img, cv2.COLOR_RGB2LAB).astype(np.float32)
    lab[..., 0] *= lightness
    dark = cv2.cvtColor(np.clip(lab, 0, 255).astype(np.uint8), cv2.COLOR_LAB2RGB).astype(np.float32)
    return (alpha * dark + (1 - alpha) * img).astype(np.uint8)


def _noise(img: np.ndarray, sigma: float, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.clip(img + rng.normal(0, sigma, img.shape), 0, 255).astype(np.uint8)


Box = tuple[float, float, float, float]
#: How each variant that moves the hand moves its box ``(x0, y0, x1, y1)`` in a ``w`` x ``h`` photo;
#: the others leave it where it was.
BOX_MOVES = {
    "turned 90": lambda b, w, h: (b[1], w - b[2], b[3], w - b[0]),  # np.rot90: (x, y) -> (y, w - x)
    "turned 180": lambda b, w, h: (w - b[2], h - b[3], w - b[0], h - b[1]),
    "mirrored": lambda b, w, h: (w - b[2], b[1], w - b[0], b[3]),
    "far 1/2.5": lambda b, w, h: _far_box(b, w, h, 2.5),
    "far 1/4": lambda b, w, h: _far_box(b, w, h, 4.0),
    "enlarged 640": lambda b, w, h: (b[0] * 640 / w, b[1] * 640 / h, b[2] * 640 / w, b[3] * 640 / h),
}


def _far_box(b: Box, w: int, h: int, f: float) -> Box:
    """The box of :func:`_far`'s photo: moved to where the photo sits in its larger frame."""
    dx, dy = int(w * (f - 1) / 2), int(h * (f - 1))
    return (b[0] + dx, b[1] + dy, b[2] + dx, b[3] + dy)


def moved_box(name: str, box: Box, w: int, h: int) -> Box:
    """``box`` of a ``w`` x ``h`` photo, in the pixels of the photo changed by variant ``name``.

    Examples
    --------
    >>> moved_box("turned 90", (10, 20, 30, 60), 640, 480)  # the top left corner goes to the bottom left
    (20, 610, 60, 630)
    >>> moved_box("noise 12", (10, 20, 30, 60), 640, 480)
    (10, 20, 30, 60)
    """
    move = BOX_MOVES.get(name)
    return tuple(box) if move is None else move(box, w, h)


VARIANTS = {
    "plain": lambda im, s: im,
    "turned 90": lambda im, s: np.ascontiguousarray(np.rot90(im)),
    "turned 180": lambda im, s: np.ascontiguousarray(im[::-1, ::-1]),
    "mirrored": lambda im, s: np.ascontiguousarray(im[:, ::-1]),
    "darker skin": lambda im, s: _skin(im, 0.6),
    "much darker skin": lambda im, s: _skin(im, 0.35),
    "tungsten cast": lambda im, s: _gains(im, (1.15, 1.0, 0.7)),
    "fluorescent cast": lambda im, s: _gains(im, (0.9, 1.05, 1.0)),
    "cool cast": lambda im, s: _gains(im, (0.8, 1.0, 1.25)),
    "1 stop under": lambda im, s: (im * 0.73).astype(np.uint8),
    "2 stops under": lambda im, s: (im * 0.53).astype(np.uint8),
    "dark tone curve": lambda im, s: _gamma(im, 1.8),
    "bright tone curve": lambda im, s: _gamma(im, 0.6),
    "noise 12": lambda im, s: _noise(im, 12.0, s),
    "far 1/2.5": lambda im, s: _far(im, 2.5),
    "far 1/4": lambda im, s: _far(im, 4.0),
    "enlarged 640": lambda im, s: cv2.resize(im, (640, 640), interpolation=cv2.INTER_CUBIC),
}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("dataset", type=Path)
    ap.add_argument("--limit", type=int, default=120, help="every k-th photo, about K of them (default 120)")
    ap.add_argument("--out", type=Path, default=Path("out/eval_variants"))
    ap.add_argument("--method", choices=("fluidhand", "tutorial"), default="fluidhand")
    ap.add_argument("--sessions", default=None,
                    help="comma-separated capture sessions to keep (hands-indoor; one-hand photos only)")
    ap.add_argument("--variants", default=None,
                    help="comma-separated names of the variants to run (default: all; 'plain' is always run)")
    ap.add_argument("--misses", type=Path, default=None,
                    help="write the photos whose palm centre lies outside the hand's box to this CSV")
    a = ap.parse_args()
    chosen = VARIANTS
    if a.variants:
        names = ["plain"] + [v.strip() for v in a.variants.split(",") if v.strip() != "plain"]
        unknown = [v for v in names if v not in VARIANTS]
        if unknown:
            print(f"eval_variants: error: unknown variant(s) {', '.join(map(repr, unknown))}; "
                  f"choose from {', '.join(VARIANTS)}", file=sys.stderr)
            return 2
        chosen = {v: VARIANTS[v] for v in names}
    labels = a.dataset / "labels.csv"
    if not labels.is_file():
        print(f"eval_variants: error: {labels} not found", file=sys.stderr)
        return 2
    if a.limit < 1:
        print("eval_variants: error: --limit must be at least 1", file=sys.stderr)
        return 2
    rows = [r for r in csv.DictReader(labels.open()) if r["finger_count"] not in ("none", "")]
    if a.sessions:
        keep = set(a.sessions.split(","))
        rows = [r for r in rows if r.get("session") in keep and r.get("hands_in_image", "1") in ("", "1")]
    if not rows:
        print(f"eval_variants: error: no labelled photos to change in {labels}", file=sys.stderr)
        return 2
    rows = rows[:: max(1, len(rows) // a.limit)][: a.limit]
    photos = []
    for r in rows:
        img = load_image(a.dataset / r["file"])
        photos.append((img, int(r["finger_count"]), _box(r, img.shape[1], img.shape[0])))
    boxed = all(box is not None for _, _, box in photos)
    if a.method == "fluidhand":
        def look(im):
            hand = perceive(im)
            return hand.finger_count, hand.palm_center
    else:
        def look(im):
            return count_fingers(im), None
    table, misses = [], []
    print(f"{a.dataset}  {len(photos)} photos, {a.method}")
    print(f"{'variant':18s} {'exact':>7s} {'+-1':>7s} {'no hand':>8s} {'over':>5s} {'under':>6s} {'ms':>7s}"
          + ("  palm in box [95 % interval]" if boxed and a.method == "fluidhand" else ""))
    for name, change in chosen.items():
        exact = near = none = over = under = inside = 0
        times = []
        for i, (img, truth, box) in enumerate(photos):
            changed = change(img, i)
            t = time.perf_counter()
            try:
                got, palm = look(changed)
            except FluidhandError:
                got = palm = None
            times.append(time.perf_counter() - t)
            b = moved_box(name, box, img.shape[1], img.shape[0]) if boxed else None
            if b is not None and palm is not None and b[0] <= palm[0] <= b[2] and b[1] <= palm[1] <= b[3]:
                inside += 1
            elif b is not None:
                misses.append({"variant": name, "file": rows[i]["file"], "finger_count": truth,
                               "predicted": "" if got is None else got,
                               "palm": "" if palm is None else f"{palm[0]:.0f} {palm[1]:.0f}"})
            if got is None:
                none += 1
                continue
            exact += got == truth
            near += abs(got - truth) <= 1
            over += got > truth
            under += got < truth
        n = len(photos)
        row = {"variant": name, "images": n, "exact_pct": round(100 * exact / n, 1),
               "within1_pct": round(100 * near / n, 1), "no_hand": none, "over": over, "under": under,
               "median_ms": round(1e3 * statistics.median(times), 2)}
        palm_words = ""
        if boxed and a.method == "fluidhand":
            row["palm_in_box_pct"] = round(100 * inside / n, 1)
            palm_words = "  " + rate(inside, n)
        table.append(row)
        print(f"{name:18s} {row['exact_pct']:6.1f}% {row['within1_pct']:6.1f}% {none:8d} {over:5d} {under:6d} "
              f"{row['median_ms']:7.2f}{palm_words}")
    a.out.mkdir(parents=True, exist_ok=True)
    write_csv(a.out / "variants.csv", table)
    print(f"wrote {a.out / 'variants.csv'}")
    if a.misses is not None and boxed and a.method == "fluidhand":
        a.misses.parent.mkdir(parents=True, exist_ok=True)
        write_csv(a.misses, misses, fields=["variant", "file", "finger_count", "predicted", "palm"])
        print(f"wrote {a.misses} ({len(misses)} palms outside their box)")
    return 0


def _box(row: dict, w: int, h: int) -> Box | None:
    """The labelled hand box of a ``labels.csv`` row in the pixels of its ``w`` x ``h`` photo as loaded
    (scaled where the row's ``width`` and ``height`` differ, a photo shrunk on loading), or None where it
    gives none."""
    try:
        x0, y0, x1, y1 = (float(row[k]) for k in ("xmin", "ymin", "xmax", "ymax"))
    except (KeyError, TypeError, ValueError):
        return None
    try:
        sx, sy = w / float(row["width"]), h / float(row["height"])
    except (KeyError, TypeError, ValueError, ZeroDivisionError):
        sx = sy = 1.0
    return (x0 * sx, y0 * sy, x1 * sx, y1 * sy)


if __name__ == "__main__":
    sys.exit(main())
