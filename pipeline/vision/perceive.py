"""``perceive``: image -> :class:`HandShape` (segment, cut the wrist, find fingers, classify)."""

from __future__ import annotations

import time
from pathlib import Path

import cv2
import numpy as np

from . import classify, features
from .io import load_image
from .segment import is_binary, segment
from .shape import Finger, HandShape
from .skeleton import finger_polylines

#: Longest side of the working image; results are mapped back to input pixels.
WORK_SIDE = 256
#: Smaller photos are upsampled (bicubic) to this longest side before segmentation, so that a
#: one-pixel gap between two fingers survives thresholding and morphology as a notch. Binary
#: silhouettes are not: they carry no sub-pixel information.
MIN_PHOTO_SIDE = 150


def perceive(source: str | Path | np.ndarray, work_side: int = WORK_SIDE) -> HandShape:
    """Perceive the hand in an image file or array.

    Parameters
    ----------
    source : path or array
        Any image Pillow/OpenCV reads, or an array (grey, RGB, RGBA, any depth);
        a binary silhouette is used as the mask directly.
    work_side : int
        Longest side of the working resolution (speed/accuracy knob).

    Returns
    -------
    HandShape

    Raises
    ------
    InvalidImage, NoHandFound

    Examples
    --------
    >>> import numpy as np, cv2
    >>> img = np.zeros((120, 100), np.uint8)
    >>> _ = cv2.circle(img, (50, 80), 22, 255, -1)               # palm
    >>> _ = cv2.rectangle(img, (44, 10), (56, 70), 255, -1)      # one finger up
    >>> _ = cv2.rectangle(img, (38, 95), (62, 119), 255, -1)     # wrist
    >>> hand = perceive(img)
    >>> hand.finger_count, hand.preshape
    (1, 'point')
    """
    t0 = time.perf_counter()
    rgb = load_image(source)
    t_load = time.perf_counter()
    H, W = rgb.shape[:2]
    scale = min(1.0, work_side / max(H, W))
    binary = is_binary(rgb)
    if max(H, W) < MIN_PHOTO_SIDE and not binary:
        scale = MIN_PHOTO_SIDE / max(H, W)
    if scale != 1.0:
        work = cv2.resize(rgb, (max(1, round(W * scale)), max(1, round(H * scale))),
                          interpolation=cv2.INTER_AREA if scale < 1 else cv2.INTER_CUBIC)
    else:
        work = rgb
    seg = segment(work, binary)
    t_seg = time.perf_counter()
    hand, p = seg.hand, seg.palm
    contour = features.outer_contour(hand)
    hole_list = features.holes(hand)
    tips = features.fingertips(contour, p, mask=hand)
    tips = [t for t in tips if not features.closed_by_hole(t, p, hole_list)][:5]
    tips = features.drop_short(tips)
    thumb = features.thumb_index(tips)
    lines = finger_polylines(hand, p.center, [t.point for t in tips])
    t_feat = time.perf_counter()

    inv = 1.0 / scale
    if scale < 1.0:
        mask = cv2.resize(hand, (W, H), interpolation=cv2.INTER_NEAREST)
    elif scale > 1.0:  # majority vote of the working pixels under each input pixel
        mask = (cv2.resize(hand.astype(np.float32), (W, H), interpolation=cv2.INTER_AREA) >= 0.5).astype(np.uint8)
    else:
        mask = hand
    contour_in = features.outer_contour(mask)
    hull_idx = cv2.convexHull(contour_in.reshape(-1, 1, 2), returnPoints=False)
    try:
        defects = cv2.convexityDefects(contour_in.reshape(-1, 1, 2), hull_idx)
    except cv2.error:  # self-intersecting contour (rare, tiny masks)
        defects = None
    defects = np.zeros((0, 4), int) if defects is None else np.asarray(defects).reshape(-1, 4)
    fingers = tuple(Finger(t.point * inv, line * inv, t.reach, i == thumb) for i, (t, line) in
                    enumerate(zip(tips, lines)))
    count = len(fingers)
    up = -p.arm
    orientation = float(np.degrees(np.arctan2(up[0], -up[1])))
    return HandShape(
        mask=mask,
        contour=contour_in,
        hull=contour_in[hull_idx.reshape(-1)],
        defects=defects,
        palm_center=p.center * inv,
        palm_radius=p.radius * inv,
        orientation=orientation,
        fingers=fingers,
        holes=tuple(h * inv for h in hole_list),
        finger_count=count,
        preshape=classify.preshape(count, ring=bool(hole_list)),
        confidence=classify.confidence(tips, seg.score),
        image_size=(W, H),
        segmentation=seg.method,
        timings={"load": t_load - t0, "segment": t_seg - t_load, "features": t_feat - t_seg,
                 "total": time.perf_counter() - t0},
    )
