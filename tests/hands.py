"""Synthetic hand silhouettes with known finger counts (drawn, not loaded)."""

from __future__ import annotations

import cv2
import numpy as np


def synthetic_hand(fingers: int = 5, ring: bool = False, size: int = 200, angle_deg: float = 0.0) -> np.ndarray:
    """A palm disc, a wrist to the bottom edge and ``fingers`` rounded fingers fanned upwards (uint8 0/255).

    With ``ring`` the fingers fan to the right and a thumb-index ring closes on the left (the OK sign).
    """
    img = np.zeros((size, size), np.uint8)
    c = np.array([size * 0.5, size * 0.62])
    r = size * 0.16
    cv2.circle(img, tuple(int(v) for v in c), int(r), 255, -1)
    cv2.rectangle(img, (int(c[0] - 0.8 * r), int(c[1])), (int(c[0] + 0.8 * r), size - 1), 255, -1)
    angles = np.linspace(-60, 60, 5)[:fingers] if fingers < 5 else np.linspace(-75, 60, 5)
    if fingers == 1:
        angles = [0.0]
    if ring:
        angles = np.linspace(0, 60, fingers)
    for a in angles:
        t = np.deg2rad(a)
        d = np.array([np.sin(t), -np.cos(t)])
        tip = c + d * r * 2.6
        cv2.line(img, tuple(int(v) for v in c), tuple(int(v) for v in tip), 255, int(0.42 * r))
        cv2.circle(img, tuple(int(v) for v in tip), int(0.21 * r), 255, -1)
    if ring:
        ctr = (int(c[0] - 1.1 * r), int(c[1] - 1.0 * r))
        cv2.circle(img, ctr, int(0.6 * r), 255, int(0.35 * r))
    if angle_deg:
        m = cv2.getRotationMatrix2D((size / 2, size / 2), angle_deg, 1.0)
        img = cv2.warpAffine(img, m, (size, size), flags=cv2.INTER_NEAREST)
    return img
