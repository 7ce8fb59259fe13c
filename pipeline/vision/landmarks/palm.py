"""MediaPipe's palm detector as plain functions: SSD anchors, box decoding, weighted NMS, the hand's region.

The network (``palm_detection_{lite,full}.tflite``) sees the photo letterboxed
into 192 x 192 RGB in [0, 1] (:func:`letterbox`) and gives, for each of 2016
anchors (:func:`ssd_anchors`), 18 regressors (box centre offset, size and seven
keypoints, in input pixels relative to the anchor) and one logit.
:func:`decode` turns them into boxes and keypoints in the letterboxed square's
[0, 1] coordinates, :func:`weighted_nms` merges the overlapping ones,
:func:`unletterbox` maps them back to the photo and :func:`hand_region` makes
the rotated square the landmark network looks at (:mod:`.landmarker`).

These are the steps MediaPipe's own graph (``palm_detection_cpu`` and
``hand_landmark_tracking_cpu``, version 0.10.21) runs with these options; the
numbers are its options, not ours.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

#: Network input side and the SSD anchor options of MediaPipe's palm graph.
INPUT_SIDE = 192
STRIDES = (8, 16, 16, 16)
MIN_SCALE, MAX_SCALE = 0.1484375, 0.75
#: A box's score must reach this (after the sigmoid of its logit, clipped at +-100) ...
MIN_SCORE = 0.5
#: ... and boxes overlapping a stronger one by more than this IoU are merged into it.
NMS_IOU = 0.3
#: The hand's region: rotated so that keypoint 0 (wrist) -> 2 (middle finger's base) points up,
#: moved by this many box heights along that direction, squared on its long side, scaled.
SHIFT_Y, REGION_SCALE = -0.5, 2.6


@dataclass(frozen=True)
class Palm:
    """One palm find: its box (centre x, y, width, height), 7 keypoints and score.

    Coordinates are fractions of the frame they are given in (the letterboxed square, or
    the photo after :func:`unletterbox`).
    """

    box: np.ndarray  # (4,) cx, cy, w, h
    keypoints: np.ndarray  # (7, 2)
    score: float


@dataclass(frozen=True)
class Region:
    """A rotated rectangle in photo pixels: centre, width, height and rotation (radians, clockwise)."""

    cx: float
    cy: float
    width: float
    height: float
    rotation: float


def ssd_anchors(side: int = INPUT_SIDE, strides: tuple[int, ...] = STRIDES) -> np.ndarray:
    """The detector's anchor centres, ``(n, 2)`` in [0, 1] (fixed anchor size: width = height = 1).

    Consecutive layers with one stride share a grid; each layer puts two anchors on
    every cell (aspect ratio 1 at its scale, and one between its scale and the next),
    ordered by row, column, then anchor, as MediaPipe's ``SsdAnchorsCalculator``.

    Examples
    --------
    >>> a = ssd_anchors()
    >>> a.shape, a[0].tolist(), a[2].tolist()
    ((2016, 2), [0.020833333333333332, 0.020833333333333332], [0.0625, 0.020833333333333332])
    """
    out = []
    i = 0
    while i < len(strides):
        j = i
        while j < len(strides) and strides[j] == strides[i]:
            j += 1
        per_cell = 2 * (j - i)  # each layer of this stride: aspect ratio 1 and the interpolated scale
        n = int(np.ceil(side / strides[i]))
        ys, xs = np.mgrid[0:n, 0:n]
        centres = np.stack([(xs + 0.5) / n, (ys + 0.5) / n], axis=-1).reshape(-1, 1, 2)
        out.append(np.repeat(centres, per_cell, axis=1).reshape(-1, 2))
        i = j
    return np.concatenate(out)


ANCHORS = ssd_anchors()


def letterbox(rgb: np.ndarray, side: int = INPUT_SIDE) -> tuple[np.ndarray, tuple[float, float]]:
    """The photo fitted into a ``side`` square with zero borders, float32 in [0, 1]; and the padding.

    The padding ``(px, py)`` is the fraction of the square's side left empty on each of
    the left/right and top/bottom. The warp maps the photo's padded square's corners onto
    the output's corners, as MediaPipe's ``ImageToTensorCalculator`` does.
    """
    h, w = rgb.shape[:2]
    s = float(max(h, w))
    m = region_warp(Region(w / 2.0, h / 2.0, s, s, 0.0), side)
    out = cv2.warpAffine(rgb, m, (side, side), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT,
                         borderValue=0)
    return out.astype(np.float32) / 255.0, ((1.0 - w / s) / 2.0, (1.0 - h / s) / 2.0)


def region_warp(r: Region, side: int) -> np.ndarray:
    """The 2x3 affine map from photo pixels to a ``side`` square showing region ``r`` upright.

    The region's corners (as :func:`cv2.boxPoints` gives them) go to the square's corners.
    """
    corners = cv2.boxPoints(((r.cx, r.cy), (r.width, r.height), float(np.degrees(r.rotation))))
    dst = np.array([[0, side], [0, 0], [side, 0]], np.float32)
    return cv2.getAffineTransform(corners[:3].astype(np.float32), dst)


def decode(raw_boxes: np.ndarray, raw_scores: np.ndarray, min_score: float = MIN_SCORE,
           side: int = INPUT_SIDE) -> list[Palm]:
    """Boxes and keypoints of the anchors scoring at least ``min_score``, in the square's [0, 1].

    ``raw_boxes`` is ``(2016, 18)``: centre offset x, y, size w, h, then seven keypoints'
    x, y, all in input pixels (divided by ``side``, added to the anchor's centre).

    Examples
    --------
    >>> raw = np.zeros((2016, 18), np.float32); raw[0, 2:4] = 19.2
    >>> logits = np.full(2016, -10.0); logits[0] = 3.0
    >>> p = decode(raw, logits)
    >>> len(p), p[0].box.round(4).tolist(), round(p[0].score, 3)
    (1, [0.0208, 0.0208, 0.1, 0.1], 0.953)
    """
    scores = 1.0 / (1.0 + np.exp(-np.clip(np.asarray(raw_scores, np.float64).reshape(-1), -100.0, 100.0)))
    keep = np.nonzero(scores >= min_score)[0]
    raw = np.asarray(raw_boxes, np.float64).reshape(-1, 18)[keep] / side
    a = ANCHORS[keep]
    boxes = np.column_stack([raw[:, 0] + a[:, 0], raw[:, 1] + a[:, 1], raw[:, 2], raw[:, 3]])
    kps = raw[:, 4:].reshape(-1, 7, 2) + a[:, None, :]
    return [Palm(boxes[i], kps[i], float(scores[k])) for i, k in enumerate(keep)]


def iou(a: np.ndarray, b: np.ndarray) -> float:
    """IoU of two (cx, cy, w, h) boxes (0 when either is empty)."""
    ax0, ay0, ax1, ay1 = a[0] - a[2] / 2, a[1] - a[3] / 2, a[0] + a[2] / 2, a[1] + a[3] / 2
    bx0, by0, bx1, by1 = b[0] - b[2] / 2, b[1] - b[3] / 2, b[0] + b[2] / 2, b[1] + b[3] / 2
    inter = max(0.0, min(ax1, bx1) - max(ax0, bx0)) * max(0.0, min(ay1, by1) - max(ay0, by0))
    union = a[2] * a[3] + b[2] * b[3] - inter
    return float(inter / union) if union > 0 else 0.0


def weighted_nms(palms: list[Palm], threshold: float = NMS_IOU) -> list[Palm]:
    """Merge overlapping finds: each strongest left takes every find overlapping it by more than ``threshold``.

    The merged box and keypoints are the score-weighted means of the group's (its
    corners averaged, as MediaPipe's ``WEIGHTED`` algorithm does); the score stays the
    strongest's. Returned strongest first.

    Examples
    --------
    >>> k = np.zeros((7, 2))
    >>> a = Palm(np.array([0.5, 0.5, 0.2, 0.2]), k, 0.9)
    >>> b = Palm(np.array([0.52, 0.5, 0.2, 0.2]), k, 0.6)
    >>> c = Palm(np.array([0.1, 0.1, 0.1, 0.1]), k, 0.7)
    >>> [(round(float(p.box[0]), 3), p.score) for p in weighted_nms([a, b, c])]
    [(0.508, 0.9), (0.1, 0.7)]
    """
    left = sorted(palms, key=lambda p: -p.score)
    out = []
    while left:
        top = left[0]
        group = [p for p in left if iou(p.box, top.box) > threshold]
        left = [p for p in left if iou(p.box, top.box) <= threshold]
        w = np.array([p.score for p in group])
        corners = np.array([[p.box[0] - p.box[2] / 2, p.box[1] - p.box[3] / 2, p.box[0] + p.box[2] / 2,
                             p.box[1] + p.box[3] / 2] for p in group])
        x0, y0, x1, y1 = (w[:, None] * corners).sum(0) / w.sum()
        kps = (w[:, None, None] * np.array([p.keypoints for p in group])).sum(0) / w.sum()
        out.append(Palm(np.array([(x0 + x1) / 2, (y0 + y1) / 2, x1 - x0, y1 - y0]), kps, top.score))
    return out


def unletterbox(p: Palm, pad: tuple[float, float]) -> Palm:
    """A find in the letterboxed square mapped to fractions of the photo (padding ``pad`` removed)."""
    px, py = pad
    sx, sy = 1.0 - 2 * px, 1.0 - 2 * py
    box = np.array([(p.box[0] - px) / sx, (p.box[1] - py) / sy, p.box[2] / sx, p.box[3] / sy])
    kps = (p.keypoints - (px, py)) / (sx, sy)
    return Palm(box, kps, p.score)


def hand_region(p: Palm, size: tuple[int, int], shift_y: float = SHIFT_Y, scale: float = REGION_SCALE) -> Region:
    """The rotated square around the hand that a palm find (in photo fractions) implies, in photo pixels.

    Rotation makes the wrist (keypoint 0) -> middle finger's base (keypoint 2) point up;
    the box is moved ``shift_y`` of its height along the hand, squared on its long side and
    scaled by ``scale``. ``size`` is the photo's (width, height).

    Examples
    --------
    >>> k = np.zeros((7, 2)); k[0] = (0.5, 0.6); k[2] = (0.5, 0.4)   # fingers up
    >>> r = hand_region(Palm(np.array([0.5, 0.5, 0.2, 0.2]), k, 0.9), (100, 100))
    >>> round(r.cx, 3), round(r.cy, 3), round(r.width, 3), round(r.rotation, 3)
    (50.0, 40.0, 52.0, 0.0)
    """
    W, H = size
    (x0, y0), (x1, y1) = p.keypoints[0] * (W, H), p.keypoints[2] * (W, H)
    rot = np.pi / 2 - np.arctan2(-(y1 - y0), x1 - x0)
    rot = float(rot - 2 * np.pi * np.floor((rot + np.pi) / (2 * np.pi)))  # into [-pi, pi)
    w, h = p.box[2] * W, p.box[3] * H
    cx = p.box[0] * W - h * shift_y * np.sin(rot)
    cy = p.box[1] * H + h * shift_y * np.cos(rot)
    side = max(w, h) * scale
    return Region(float(cx), float(cy), float(side), float(side), rot)
