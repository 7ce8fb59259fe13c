"""``perceive``: image -> :class:`HandShape` (segment, cut the wrist, find fingers, classify).

Where the hand is cut out is decided at one point, :func:`.segmenters.choose`:
the learned path (the ONNX detector finds the hand, the colour/shape stage
cuts it out of a crop around it) for photos, the classical path (the
colour/shape stage over the whole photo at a bounded working size, with a
closer look at a small hand) for binary silhouettes and as the fallback.
Every result is mapped back to input pixel coordinates.
"""

from __future__ import annotations

import time
from pathlib import Path

import cv2
import numpy as np

from . import classify, features
from .io import load_image
from .segment import is_binary
from .segmenters import Segmenter, choose
from .shape import Finger, HandShape
from .skeleton import finger_polylines

#: Longest side of the working image; results are mapped back to input pixels.
WORK_SIDE = 256


def perceive(source: str | Path | np.ndarray, work_side: int = WORK_SIDE,
             segmenter: str | Segmenter = "auto") -> HandShape:
    """Perceive the hand in an image file or array.

    Parameters
    ----------
    source : path or array
        Any image Pillow/OpenCV reads, or an array (grey, RGB, RGBA, any depth);
        a binary silhouette is used as the mask directly.
    work_side : int
        Longest side of the working resolution (speed/accuracy knob). A hand
        under ``segmenters.DETAIL_SIDE`` pixels there is looked at again, closer.
    segmenter : str or Segmenter
        ``'auto'`` (learned for photos when the model is there, classical for silhouettes),
        ``'learned'``, ``'classical'``, or any object with the :class:`.segmenters.Segmenter` interface.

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
    binary = is_binary(rgb)
    chosen = choose(binary, segmenter) if isinstance(segmenter, str) else segmenter
    found = chosen.find(rgb, binary, work_side)
    seg, box, scale = found.seg, found.box, found.scale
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
    if (x0, y0, x1, y1) == (0, 0, W, H):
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
        path=found.path,
        detection=None if found.detection is None else found.detection.score,
        detection_box=None if found.detection is None else tuple(round(v, 1) for v in found.detection.box),
        timings={"load": t_load - t0, "segment": t_seg - t_load, "features": t_feat - t_seg,
                 "total": time.perf_counter() - t0},
    )
