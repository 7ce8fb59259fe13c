"""Vision speed at 640x480: median time of ``perceive`` per image, after imports and warm-up.

Usage::

    python benchmarks/bench_vision.py [--repeats 20]

Uses the bundled photos of ``data/hands`` resized to 640x480 (arrays, so file
decoding is excluded; the first line also reports it with decoding from JPEG).
"""

from __future__ import annotations

import argparse
import io
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import cv2  # noqa: E402
import numpy as np  # noqa: E402
from PIL import Image  # noqa: E402

from pipeline.vision import load_image, perceive  # noqa: E402

DATA = Path(__file__).resolve().parents[1] / "data" / "hands"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=20)
    a = ap.parse_args()
    cv2.setNumThreads(1)
    photos = [cv2.resize(load_image(p), (640, 480), interpolation=cv2.INTER_CUBIC) for p in sorted(DATA.glob("*.jpg"))]
    perceive(photos[0])  # warm-up
    arr, jpg = [], []
    for img in photos:
        buf = io.BytesIO()
        Image.fromarray(img).save(buf, format="JPEG", quality=90)
        path = Path("/tmp") / "fluidhand_bench_vision.jpg"
        path.write_bytes(buf.getvalue())
        for _ in range(a.repeats):
            t = time.perf_counter()
            perceive(img)
            arr.append(time.perf_counter() - t)
            t = time.perf_counter()
            perceive(path)
            jpg.append(time.perf_counter() - t)
    print(f"640x480, {len(photos)} photos x {a.repeats}, OpenCV on 1 thread")
    print(f"  perceive(array)      median {1e3 * statistics.median(arr):6.2f} ms   p90 {1e3 * np.percentile(arr, 90):6.2f} ms")
    print(f"  perceive(JPEG file)  median {1e3 * statistics.median(jpg):6.2f} ms   p90 {1e3 * np.percentile(jpg, 90):6.2f} ms")
    return 0


if __name__ == "__main__":
    sys.exit(main())
