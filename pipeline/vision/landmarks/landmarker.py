"""The 21-point hand model: palm detector, rotated crop, landmark network, all through :mod:`cv2.dnn`.

:class:`Landmarker` runs MediaPipe's two networks the way MediaPipe's hand graph
does (its version 0.10.21, one hand): the palm detector on the letterboxed photo
(:mod:`.palm`), the strongest find's rotated region cut out at 224 x 224
(bilinear, replicated borders, RGB in [0, 1]) so that a turned hand is seen
upright, and the landmark network on that crop. Its 21 points (x, y in crop
pixels, z relative) are turned back into photo pixels (:func:`to_photo`). The
network also gives a hand-presence probability (a hand is kept from
:data:`PRESENT`) and the probability that the hand is a right hand.

Landmark order (MediaPipe's): 0 wrist; thumb 1-4 (CMC, MCP, IP, tip); index
5-8, middle 9-12, ring 13-16, little 17-20 (MCP, PIP, DIP, tip).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from . import models
from .fingers import model_problem
from .palm import INPUT_SIDE, Palm, Region, decode, hand_region, letterbox, region_warp, unletterbox, weighted_nms

#: Landmark network input side.
CROP_SIDE = 224
#: MediaPipe keeps a hand whose presence probability reaches this.
PRESENT = 0.5
#: The networks the default landmarker runs: ``'full'`` or ``'lite'`` (docs/vision.md compares them).
VARIANT = "full"
#: The landmarks' own region (:func:`landmark_region`, MediaPipe's tracking step): the points that do not
#: move with the fingers' bending, the box round them in the hand's frame scaled and moved as MediaPipe does.
STEADY_POINTS = (0, 1, 2, 3, 5, 6, 9, 10, 13, 14, 17, 18)
TRACK_SCALE, TRACK_SHIFT_Y = 2.0, -0.1
#: A hand box from elsewhere (:meth:`Landmarker.from_box`) is first looked at as an upright square this many
#: times its longer side.
BOX_SCALE = 1.5
#: ... upright and at each quarter turn (radians, clockwise).
TURNS = (0.0, np.pi / 2, -np.pi / 2, np.pi)


@dataclass(frozen=True)
class Hand21:
    """One hand's 21 landmarks in photo pixels and what the networks said of it.

    Attributes
    ----------
    points : (21, 3) float
        x, y in photo pixels; z relative depth (crop pixels, wrist-relative, smaller is nearer).
    presence : float
        The landmark network's probability that its crop holds a hand.
    right : float
        Its probability that the hand is a right hand (as seen in a mirror-image selfie).
    palm_score : float
        The palm detector's score of the find the crop was cut around.
    region : Region
        The rotated square the landmark network saw.
    """

    points: np.ndarray
    presence: float
    right: float
    palm_score: float
    region: Region

    @property
    def xy(self) -> np.ndarray:
        """``(21, 2)`` photo pixels."""
        return self.points[:, :2]


def to_photo(crop_points: np.ndarray, r: Region, side: int = CROP_SIDE) -> np.ndarray:
    """Landmarks in crop pixels -> photo pixels (z scaled with the region, unrotated).

    Examples
    --------
    >>> r = Region(100.0, 50.0, 20.0, 20.0, np.pi / 2)   # a hand pointing right
    >>> to_photo(np.array([[112.0, 0.0, 0.0]]), r, 224).round(3).tolist()   # the crop's top: right of the centre
    [[110.0, 50.0, 0.0]]
    """
    p = np.asarray(crop_points, np.float64).reshape(-1, 3)
    x, y = p[:, 0] / side - 0.5, p[:, 1] / side - 0.5
    c, s = np.cos(r.rotation), np.sin(r.rotation)
    return np.column_stack([(c * x - s * y) * r.width + r.cx, (s * x + c * y) * r.height + r.cy,
                            p[:, 2] / side * r.width])


def landmark_region(points: np.ndarray, scale: float = TRACK_SCALE, shift_y: float = TRACK_SHIFT_Y) -> Region:
    """The rotated square a hand's landmarks imply for the next look at it (MediaPipe's landmarks-to-ROI step).

    Rotation makes the wrist -> (middle base + the mean of index and ring bases) / 2 point up; the
    box is that of :data:`STEADY_POINTS` in the hand's own frame, moved ``shift_y`` of its height
    along the hand, squared on its long side and scaled by ``scale``.

    Examples
    --------
    >>> p = np.zeros((21, 3)); p[:, 1] = -np.arange(21.0) * 5; p[:, 0] = 100
    >>> r = landmark_region(p)
    >>> round(r.rotation, 6), round(r.cx, 2), round(r.cy, 2), round(r.width, 2)
    (0.0, 100.0, -54.0, 180.0)
    """
    p = np.asarray(points, np.float64)[:, :2]
    x0, y0 = p[0]
    x1, y1 = ((p[5] + p[13]) / 2 + p[9]) / 2
    rot = np.pi / 2 - np.arctan2(-(y1 - y0), x1 - x0)
    rot = float(rot - 2 * np.pi * np.floor((rot + np.pi) / (2 * np.pi)))
    c, s = np.cos(rot), np.sin(rot)
    frame = np.array([[c, s], [-s, c]])  # photo -> the hand's own axes
    q = p[list(STEADY_POINTS)] @ frame.T
    lo, hi = q.min(axis=0), q.max(axis=0)
    cx, cy = ((lo + hi) / 2) @ frame
    w, h = hi - lo
    cx, cy = cx - h * shift_y * s, cy + h * shift_y * c
    side = max(w, h) * scale
    return Region(float(cx), float(cy), float(side), float(side), rot)


class Landmarker:
    """MediaPipe's palm detector and landmark network through :func:`cv2.dnn.readNetFromTFLite`.

    Parameters
    ----------
    variant : {'full', 'lite'}
        Which pair of networks to run.
    folder : Path, optional
        Where the files are (default :func:`.models.model_dir`).

    Attributes
    ----------
    available : bool
        Whether both files are installed and intact and the finger model is there (the route needs all
        three); ``why`` says what is wrong when not.
    """

    def __init__(self, variant: str = VARIANT, folder: Path | None = None):
        if variant not in ("full", "lite"):
            raise ValueError(f"unknown landmark model variant {variant!r}: expected 'full' or 'lite'")
        self.variant = variant
        self.files = (f"palm_detection_{variant}.tflite", f"hand_landmark_{variant}.tflite")
        self.folder = folder
        self.why = models.available(self.files, folder) or model_problem()
        self.available = self.why is None
        self._nets: tuple[cv2.dnn.Net, cv2.dnn.Net] | None = None

    def nets(self) -> tuple[cv2.dnn.Net, cv2.dnn.Net]:
        """The two networks, read on first use."""
        if self._nets is None:
            self._nets = (models.load(self.files[0], self.folder), models.load(self.files[1], self.folder))
        return self._nets

    def palms(self, rgb: np.ndarray, min_score: float = 0.5) -> list[Palm]:
        """The palm detector's finds in photo fractions, strongest first (weighted NMS in the square)."""
        square, pad = letterbox(rgb, INPUT_SIDE)
        net = self.nets()[0]
        net.setInput(cv2.dnn.blobFromImage(square))  # NCHW, as the TFLite importer wants
        raw_boxes, raw_scores = net.forward(net.getUnconnectedOutLayersNames())
        found = weighted_nms(decode(raw_boxes.reshape(-1, 18), raw_scores.reshape(-1), min_score))
        return [unletterbox(p, pad) for p in found]

    def crop(self, rgb: np.ndarray, r: Region) -> np.ndarray:
        """Region ``r`` of the photo upright at ``CROP_SIDE`` square, float32 RGB in [0, 1]."""
        m = region_warp(r, CROP_SIDE)
        out = cv2.warpAffine(rgb, m, (CROP_SIDE, CROP_SIDE), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        return out.astype(np.float32) / 255.0

    def landmarks(self, rgb: np.ndarray, r: Region, palm_score: float = 1.0) -> Hand21:
        """The landmark network on region ``r``: a :class:`Hand21` (whatever its presence)."""
        net = self.nets()[1]
        net.setInput(cv2.dnn.blobFromImage(self.crop(rgb, r)))
        names = net.getUnconnectedOutLayersNames()
        outs = dict(zip(names, net.forward(names)))
        pts = outs["Identity"].reshape(21, 3)
        return Hand21(to_photo(pts, r), float(outs["Identity_1"].reshape(-1)[0]),
                      float(outs["Identity_2"].reshape(-1)[0]), palm_score, r)

    def read_box(self, rgb: np.ndarray, box: tuple[float, float, float, float]) -> Hand21:
        """The landmark network's best reading of a box found by another detector (whatever its presence).

        The box is looked at as a square :data:`BOX_SCALE` times its longer side, upright and at
        each quarter turn (the other detector does not say which way the hand points); the turn
        whose reading is surest of a hand gives landmarks, whose own region
        (:func:`landmark_region`) is read once more, so the hand is read upright.
        """
        x0, y0, x1, y1 = box
        side = BOX_SCALE * max(x1 - x0, y1 - y0, 1.0)
        cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
        first = max((self.landmarks(rgb, Region(cx, cy, side, side, turn), 0.0) for turn in TURNS),
                    key=lambda h: h.presence)
        return self.landmarks(rgb, landmark_region(first.points), 0.0)

    def from_box(self, rgb: np.ndarray, box: tuple[float, float, float, float], present: float = PRESENT
                 ) -> Hand21 | None:
        """:meth:`read_box`'s hand where its presence reaches ``present``, else None."""
        h = self.read_box(rgb, box)
        return h if h.presence >= present else None

    def hands(self, rgb: np.ndarray, max_hands: int = 1, present: float = PRESENT) -> list[Hand21]:
        """Up to ``max_hands`` hands in an RGB uint8 photo, each with presence at least ``present``.

        Examples
        --------
        >>> lm = Landmarker()
        >>> if lm.available:   # the models are installed by `make models`
        ...     lm.hands(np.zeros((120, 160, 3), np.uint8))
        ... else:
        ...     []
        []
        """
        if not self.available:
            raise FileNotFoundError(self.why)
        rgb = np.ascontiguousarray(rgb)
        H, W = rgb.shape[:2]
        out = []
        for p in self.palms(rgb)[:max_hands]:
            hand = self.landmarks(rgb, hand_region(p, (W, H)), p.score)
            if hand.presence >= present:
                out.append(hand)
        return out


_DEFAULT: dict[str, Landmarker] = {}


def default_landmarker(variant: str = VARIANT) -> Landmarker:
    """The landmarker over the installed files, made once per variant."""
    if variant not in _DEFAULT:
        _DEFAULT[variant] = Landmarker(variant)
    return _DEFAULT[variant]
