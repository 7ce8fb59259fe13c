"""Draw the synthetic morph sequence ``data/sequences/morph/``: a hand counting down 5 -> 0.

A palm disc with a wrist and five fanned fingers (as in ``tests/hands.py``); the
fingers fold one at a time, each fold taking one in-between frame (the finger at
45 % of its length), every count held for three frames. ``truth.csv`` gives the
exact finger count of each frame (a folding finger does not count).

    .venv/bin/python benchmarks/make_morph.py [OUT]
"""

from __future__ import annotations

import csv
import sys
from pathlib import Path

import cv2
import numpy as np

SIZE = 200
HOLD = 3
ANGLES = np.linspace(-75, 60, 5)  # thumb first


def draw(lengths: list[float], size: int = SIZE) -> np.ndarray:
    """The silhouette with finger ``k`` at ``lengths[k]`` of its full length (0: folded)."""
    img = np.zeros((size, size), np.uint8)
    c = np.array([size * 0.5, size * 0.62])
    r = size * 0.16
    cv2.circle(img, tuple(int(v) for v in c), int(r), 255, -1)
    cv2.rectangle(img, (int(c[0] - 0.8 * r), int(c[1])), (int(c[0] + 0.8 * r), size - 1), 255, -1)
    for a, f in zip(ANGLES, lengths):
        if f <= 0:
            continue
        t = np.deg2rad(a)
        d = np.array([np.sin(t), -np.cos(t)])
        tip = c + d * r * (1.0 + 1.6 * f)
        cv2.line(img, tuple(int(v) for v in c), tuple(int(v) for v in tip), 255, int(0.42 * r))
        cv2.circle(img, tuple(int(v) for v in tip), int(0.21 * r), 255, -1)
    return img


def sequence() -> list[tuple[np.ndarray, int]]:
    """``(image, true finger count)`` per frame: 5 fingers, then fold the little finger first ... the thumb last."""
    lengths = [1.0] * 5
    out = []
    for k in range(5, -1, -1):
        for _ in range(HOLD):
            out.append((draw(lengths), sum(v >= 1.0 for v in lengths)))
        if k > 0:
            fold = [4, 3, 2, 1, 0][5 - k]  # little, ring, middle, index, thumb
            lengths[fold] = 0.2
            out.append((draw(lengths), sum(v >= 1.0 for v in lengths)))
            lengths[fold] = 0.0
    return out


def main(out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    for i, (img, count) in enumerate(sequence()):
        name = f"frame_{i:03d}.png"
        cv2.imwrite(str(out / name), img)
        rows.append({"file": name, "finger_count": count})
    with open(out / "truth.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=["file", "finger_count"])
        w.writeheader()
        w.writerows(rows)
    print(f"{len(rows)} frames -> {out}")


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path(__file__).resolve().parents[1] / "data/sequences/morph")
