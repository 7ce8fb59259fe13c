"""A typical tutorial finger counter, as the baseline ``eval_vision.py --method tutorial`` compares with.

Fixed YCrCb skin box (Cr 133-173, Cb 77-127), morphology, the largest blob,
convexity defects deeper than a tenth of the blob's height whose angle is
under 90 degrees; fingers = defects + 1 when there is any defect, else 0.
It never says "no hand" unless no pixel passes the skin box.
"""

from __future__ import annotations

import cv2
import numpy as np


def count_fingers(rgb: np.ndarray) -> int | None:
    """Finger count of the largest skin blob, or ``None`` when there is no skin pixel at all."""
    ycc = cv2.cvtColor(rgb, cv2.COLOR_RGB2YCrCb)
    mask = cv2.inRange(ycc, (0, 133, 77), (255, 173, 127))
    kernel = np.ones((3, 3), np.uint8)
    mask = cv2.morphologyEx(cv2.morphologyEx(mask, cv2.MORPH_OPEN, kernel), cv2.MORPH_CLOSE, kernel)
    cnts, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    if not cnts:
        return None
    c = max(cnts, key=cv2.contourArea)
    hull = cv2.convexHull(c, returnPoints=False)
    if len(hull) < 4:
        return 0
    try:
        defects = cv2.convexityDefects(c, hull)
    except cv2.error:
        return 0
    if defects is None:
        return 0
    height = cv2.boundingRect(c)[3]
    n = 0
    for s, e, f, d in np.asarray(defects).reshape(-1, 4):  # OpenCV 5: (N, 4); 4.x: (N, 1, 4)
        a, b, p = c[s][0].astype(float), c[e][0].astype(float), c[f][0].astype(float)
        u, v = a - p, b - p
        cos = u @ v / max(np.linalg.norm(u) * np.linalg.norm(v), 1e-9)
        if d / 256.0 > 0.1 * height and cos > 0:  # deeper than a tenth, angle under 90 degrees
            n += 1
    return min(5, n + 1) if n else 0
