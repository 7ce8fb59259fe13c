"""``perceive``: image -> :class:`HandShape` (segment, cut the wrist, find fingers, classify).

A photo is segmented at a bounded working size (once more at twice that size
when no hand is found there and the photo was shrunk); a hand found small (far
from the camera, or a small part of a large photo) is segmented once more from
the input pixels around it, resampled so that the hand is about
:data:`DETAIL_TARGET` pixels (:func:`_closer_look`). Every result is mapped
back to input pixel coordinates.
"""

from __future__ import annotations

import time
from pathlib import Path

import cv2
import numpy as np

from . import classify, features
from .io import load_image
from ..errors import NoHandFound
from .segment import Segmentation, is_binary, segment
from .shape import Finger, HandShape
from .skeleton import finger_polylines

#: Longest side of the working image; results are mapped back to input pixels.
WORK_SIDE = 256
#: Smaller photos are upsampled (bicubic) to this longest side before segmentation, so that a
#: one-pixel gap between two fingers survives thresholding and morphology as a notch. Binary
#: silhouettes are not: they carry no sub-pixel information.
MIN_PHOTO_SIDE = 150
#: A photo's hand whose box is under this many working pixels (a hand far from the camera, a
#: small hand in a large photo) is looked at again: cropped from the input around the first
#: find and resampled so that its box is :data:`DETAIL_TARGET` pixels.
DETAIL_SIDE = 110
DETAIL_TARGET = 150
#: The closer look's crop extends this many hand sides beyond the hand's box on every side.
DETAIL_MARGIN = 0.5
#: ... and enlarges the input at most this many times.
MAX_UPSAMPLE = 4.0


def _resample(img: np.ndarray, scale: float) -> np.ndarray:
    if scale == 1.0:
        return img
    h, w = img.shape[:2]
    return cv2.resize(img, (max(1, round(w * scale)), max(1, round(h * scale))),
                      interpolation=cv2.INTER_AREA if scale < 1 else cv2.INTER_CUBIC)


def _closer_look(rgb: np.ndarray, seg: Segmentation, scale: float
                 ) -> tuple[Segmentation, tuple[int, int, int, int], float] | None:
    """Segment again around a small hand at a finer scale.

    Returns ``(segmentation, (x0, y0, x1, y1), scale)`` of the crop (its box
    in input pixels and its scale), or ``None`` when the hand is large enough,
    there is no finer scale to gain, or the crop shows no hand where the first
    look found one.
    """
    ys, xs = np.nonzero(seg.hand)
    side = (max(np.ptp(xs), np.ptp(ys)) + 1) / scale  # input pixels
    fine = min(DETAIL_TARGET / side, MAX_UPSAMPLE)
    if side * scale >= DETAIL_SIDE or fine < 1.25 * scale:
        return None
    H, W = rgb.shape[:2]
    m = DETAIL_MARGIN * side
    x0, x1 = max(0, int(xs.min() / scale - m)), min(W, int(np.ceil((xs.max() + 1) / scale + m)))
    y0, y1 = max(0, int(ys.min() / scale - m)), min(H, int(np.ceil((ys.max() + 1) / scale + m)))
    try:
        seg2 = segment(_resample(rgb[y0:y1, x0:x1], fine), False)
    except NoHandFound:
        return None
    cx, cy = seg2.palm.center / fine + (x0, y0)  # the palm found must lie on the first find (arm included)
    if not seg.mask[min(int(cy * scale), seg.mask.shape[0] - 1), min(int(cx * scale), seg.mask.shape[1] - 1)]:
        return None
    return seg2, (x0, y0, x1, y1), fine


def perceive(source: str | Path | np.ndarray, work_side: int = WORK_SIDE) -> HandShape:
    """Perceive the hand in an image file or array.

    Parameters
    ----------
    source : path or array
        Any image Pillow/OpenCV reads, or an array (grey, RGB, RGBA, any depth);
        a binary silhouette is used as the mask directly.
    work_side : int
        Longest side of the working resolution (speed/accuracy knob). A hand
        under :data:`DETAIL_SIDE` pixels there is looked at again, closer.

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
    try:
        seg = segment(_resample(rgb, scale), binary)
    except NoHandFound:  # a hand too small to find at the working size: once more at twice the size
        if binary or scale >= 1.0:
            raise
        scale = min(1.0, 2.0 * scale)
        seg = segment(_resample(rgb, scale), binary)
    box = (0, 0, W, H)  # what the working image shows, in input pixels
    closer = None if binary else _closer_look(rgb, seg, scale)
    if closer is not None:
        seg, box, scale = closer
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
    x0, y0, x1, y1 = box

    def to_input(pts: np.ndarray) -> np.ndarray:
        return pts * inv + (x0, y0)

    # the hand mask at input pixels (a closer look's crop pasted back where it was cut)
    cw, ch = x1 - x0, y1 - y0
    if scale < 1.0:
        crop = cv2.resize(hand, (cw, ch), interpolation=cv2.INTER_NEAREST)
    elif scale > 1.0:  # majority vote of the working pixels under each input pixel
        crop = (cv2.resize(hand.astype(np.float32), (cw, ch), interpolation=cv2.INTER_AREA) >= 0.5).astype(np.uint8)
    else:
        crop = hand
    if closer is None:
        mask = crop
    else:
        mask = np.zeros((H, W), np.uint8)
        mask[y0:y1, x0:x1] = crop
    contour_in = features.outer_contour(mask)
    hull_idx = cv2.convexHull(contour_in.reshape(-1, 1, 2), returnPoints=False)
    try:
        defects = cv2.convexityDefects(contour_in.reshape(-1, 1, 2), hull_idx)
    except cv2.error:  # self-intersecting contour (rare, tiny masks)
        defects = None
    defects = np.zeros((0, 4), int) if defects is None else np.asarray(defects).reshape(-1, 4)
    fingers = tuple(Finger(to_input(t.point), to_input(line), t.reach, i == thumb) for i, (t, line) in
                    enumerate(zip(tips, lines)))
    count = len(fingers)
    up = -p.arm
    orientation = float(np.degrees(np.arctan2(up[0], -up[1])))
    return HandShape(
        mask=mask,
        contour=contour_in,
        hull=contour_in[hull_idx.reshape(-1)],
        defects=defects,
        palm_center=to_input(p.center),
        palm_radius=p.radius * inv,
        orientation=orientation,
        fingers=fingers,
        holes=tuple(to_input(h) for h in hole_list),
        finger_count=count,
        preshape=classify.preshape(count, ring=bool(hole_list)),
        confidence=classify.confidence(tips, seg.score),
        image_size=(W, H),
        segmentation=seg.method,
        timings={"load": t_load - t0, "segment": t_seg - t_load, "features": t_feat - t_seg,
                 "total": time.perf_counter() - t0},
    )
