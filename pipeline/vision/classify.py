"""Finger count and preshape label from the geometric features."""

from __future__ import annotations

import numpy as np

from .features import EXTENDED, PROMINENCE, Tip


def preshape(count: int, ring: bool) -> str:
    """Preshape label from the number of extended fingers and whether a ring (hole) is formed.

    Examples
    --------
    >>> preshape(3, ring=True), preshape(0, ring=True), preshape(2, ring=False)
    ('ok', 'O_ring', 'V')
    """
    if ring and count >= 2:
        return "ok"  # thumb and index tips touch, the others extended ("perfect")
    if ring:
        return "O_ring"
    return {0: "fist", 1: "point", 2: "V", 3: "three", 4: "four"}.get(count, "open_palm")


def confidence(tips: list[Tip], segmentation_score: float) -> float:
    """How far the decisive measurements sit from their thresholds (0..1)."""
    if tips:
        margin = min(min((t.reach - EXTENDED) / 0.5, (t.prominence - PROMINENCE) / 0.5) for t in tips)
    else:
        margin = 0.5
    return float(np.clip(0.5 + 0.5 * np.tanh(2 * margin), 0, 1) * np.clip(segmentation_score / 0.5, 0.2, 1))
