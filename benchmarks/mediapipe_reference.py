"""MediaPipe's own runtime on a list of images: the reference that our cv2.dnn landmarker is checked against.

Runs inside the anchor venv (``make mediapipe-venv``: ``mediapipe==0.10.21`` with its own
pins), never in the project's: it imports only mediapipe, OpenCV and numpy.

Usage::

    .venv-mediapipe/bin/python benchmarks/mediapipe_reference.py OUT.json IMAGE [IMAGE ...] [--lite] [--time]

Writes, per image, the first hand's 21 landmarks in photo pixels (``null`` when MediaPipe
finds none) and its handedness score; with ``--time``, the median milliseconds per image
(the graph in static-image mode, one hand, so the palm detector runs on every image).
"""

from __future__ import annotations

import json
import sys
import time

import cv2
import mediapipe as mp
import numpy as np


def main(argv: list[str]) -> int:
    flags = {a for a in argv if a.startswith("--")}
    args = [a for a in argv if not a.startswith("--")]
    out, images = args[0], args[1:]
    hands = mp.solutions.hands.Hands(static_image_mode=True, max_num_hands=1,
                                     model_complexity=0 if "--lite" in flags else 1,
                                     min_detection_confidence=0.5)
    rows, times = [], []
    for path in images:
        bgr = cv2.imread(path, cv2.IMREAD_COLOR)
        rgb = cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
        h, w = rgb.shape[:2]
        t = time.perf_counter()
        res = hands.process(rgb)
        times.append(time.perf_counter() - t)
        if not res.multi_hand_landmarks:
            rows.append({"image": path, "points": None})
            continue
        lm = res.multi_hand_landmarks[0].landmark
        cls = res.multi_handedness[0].classification[0]
        rows.append({"image": path, "points": [[p.x * w, p.y * h] for p in lm],
                     "handedness": cls.label, "handedness_score": cls.score})
    doc = {"mediapipe": mp.__version__, "opencv": cv2.__version__, "rows": rows}
    if "--time" in flags:
        doc["median_ms"] = float(np.median(times[1:] if len(times) > 1 else times) * 1e3)
    with open(out, "w") as f:
        json.dump(doc, f)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
