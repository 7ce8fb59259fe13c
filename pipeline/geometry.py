"""Mask geometry shared by the mapper and the scoring stage (neither owns it).

Examples
--------
>>> import numpy as np
>>> mask = np.zeros((100, 100), np.uint8); mask[20:80, 30:70] = 1
>>> pts, dx = ideal_lattice(mask, 500)
>>> abs(len(pts) - 500) <= 5, round(dx, 1)
(True, 2.2)
>>> float(signed_distance(mask)[50, 50])  # negative inside: 20 px to the nearest edge
-20.0
"""

from __future__ import annotations

import math

import numpy as np
from scipy import ndimage

from .errors import BudgetError


def signed_distance(mask: np.ndarray) -> np.ndarray:
    """Signed Euclidean distance to the mask boundary in pixels: negative inside, positive outside."""
    inside = np.asarray(mask) > 0
    return ndimage.distance_transform_edt(~inside) - ndimage.distance_transform_edt(inside)


def fast_signed_distance(mask: np.ndarray) -> np.ndarray:
    """:func:`signed_distance` by OpenCV's exact Euclidean transform (float32 precision, within 1e-5 px of
    SciPy's; a re-target per video frame needs it several times faster)."""
    import cv2

    inside = (np.asarray(mask) > 0).astype(np.uint8)
    if not inside.any() or inside.all():
        return signed_distance(mask)
    out = cv2.distanceTransform(1 - inside, cv2.DIST_L2, cv2.DIST_MASK_PRECISE).astype(float)
    return out - cv2.distanceTransform(inside, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)


#: The lattice's phases (fractions of a spacing) tried where the plain lattice misses the budget.
PHASES = (0.5, 1 / 6, 5 / 6)


def ideal_lattice(mask: np.ndarray, n: int, inset: float = 0.0,
                  sdf: np.ndarray | None = None) -> tuple[np.ndarray, float]:
    """About ``n`` lattice points (pixels) inside ``mask``: the best any ``n`` particles can place.

    The spacing is tuned so that the clipped lattice holds ``n`` points
    (within a few); ``inset`` keeps points that many spacings inside the edge.
    ``sdf`` is the mask's signed distance in pixels, if already known.
    Returns ``(points, spacing)``. Raises :class:`~pipeline.errors.BudgetError`
    for an empty mask or ``n < 1``.
    """
    if not isinstance(n, (int, np.integer)) or n < 1:
        raise BudgetError(f"the ideal lattice needs at least 1 point, got {n!r}")
    area = float(np.count_nonzero(mask))
    if area == 0:
        raise BudgetError("the hand mask is empty")
    if sdf is None:
        sdf = signed_distance(mask)
    h, w = mask.shape
    tol = max(2, n // 200)

    def placed(dx: float, phase: tuple[float, float] = (0.5, 0.5)) -> np.ndarray:
        xs = np.arange(phase[0] * dx - 0.5, w - 0.5, dx)
        ys = np.arange(phase[1] * dx - 0.5, h - 0.5, dx)
        gx, gy = np.meshgrid(xs, ys)
        cand = np.column_stack([gx.ravel(), gy.ravel()])
        d = ndimage.map_coordinates(sdf, [cand[:, 1], cand[:, 0]], order=1, mode="nearest")
        return cand[d < -inset * dx]

    # The area's square root is the spacing of a filled shape; the count it gives corrects it (a few
    # steps of dx <- dx sqrt(count / n)). On thin shapes that step overshoots (the inset grows with the
    # spacing and empties the arms), so where it has not settled, the count, which falls as the spacing
    # grows, is bracketed and halved; at each spacing the lattice is also shifted by thirds of a spacing
    # (an arm about a spacing wide holds a row or none, by the lattice's phase), and the closest count
    # seen stands.
    dx = math.sqrt(area / n)
    best = (math.inf, dx, np.zeros((0, 2)))
    for _ in range(12):
        pts = placed(dx)
        best = min(best, (abs(len(pts) - n), dx, pts), key=lambda b: b[0])
        if best[0] <= tol:
            return best[2], best[1]
        dx *= math.sqrt(len(pts) / n) if len(pts) else 0.8
    lo, hi = 0.25, float(max(h, w))  # many points at the one end, none at the other
    for _ in range(40):
        mid = math.sqrt(lo * hi)
        tries = [placed(mid, (px, py)) for px in PHASES for py in PHASES]
        pts = min(tries, key=lambda q: abs(len(q) - n))
        best = min(best, (abs(len(pts) - n), mid, pts), key=lambda b: b[0])
        if best[0] <= tol or hi / lo < 1.0005:
            break
        lo, hi = (mid, hi) if len(pts) > n else (lo, mid)
    return best[2], best[1]
