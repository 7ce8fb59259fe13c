"""The contract between vision and mapper: :class:`HandShape`, and its preshape labels :class:`Preshape`.

A new preshape label touches two files: a member of :class:`Preshape` here,
and the rule that gives it in :func:`.classify.preshape`. (The mapper treats
only the ring labels, ``ok`` and ``O_ring``, specially, in
``pipeline/mapper/build.py``; a new ring label would be named there too.)
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field

import numpy as np


class Preshape(enum.StrEnum):
    """The preshape labels the vision stage gives a hand.

    A ``str`` enum: a member equals, hashes, formats and JSON-encodes as its
    plain string, so ``hand.preshape == "ok"`` and written results read as before.

    Examples
    --------
    >>> Preshape("ok") is Preshape.OK, Preshape.OK == "ok", f"{Preshape.O_RING}"
    (True, True, 'O_ring')
    """

    FIST = "fist"
    POINT = "point"
    V = "V"
    THREE = "three"
    FOUR = "four"
    OPEN_PALM = "open_palm"
    OK = "ok"  # thumb and index close a ring, other fingers extended
    O_RING = "O_ring"  # a ring, no finger extended


#: The preshape labels as plain strings (kept for callers that want the names).
PRESHAPES = tuple(p.value for p in Preshape)


@dataclass(frozen=True)
class Finger:
    """One extended finger: its tip, skeleton polyline (palm -> tip) and whether it is the thumb."""

    tip: np.ndarray  # (x, y) input pixels
    polyline: np.ndarray  # (k, 2) input pixels, palm first
    reach: float  # tip distance from the palm centre, in palm radii
    is_thumb: bool = False


@dataclass(frozen=True)
class HandShape:
    """A perceived hand, in input-image pixel coordinates (x right, y down).

    Attributes
    ----------
    mask : (H, W) uint8
        The hand silhouette (0/1), forearm cut at the wrist, at input size.
    contour : (n, 2) int
        Outer contour of ``mask``.
    hull : (m, 2) int
        Its convex hull.
    defects : (k, 4) int
        ``cv2.convexityDefects`` rows (start, end, far index, depth * 256).
    fingers : tuple of Finger
        Extended fingers ordered by angle around the palm.
    holes : tuple of (n, 2) int arrays
        Real holes (the ring of an OK / O sign).
    finger_count, preshape, confidence
        0-5 extended fingers, a :class:`Preshape` (any of :data:`PRESHAPES` is accepted and
        turned into one; anything else raises ``ValueError``), and a 0..1 confidence.
    path, detection, detection_box
        Which segmenter ran (``'learned'`` or ``'classical'``), the detector's confidence
        (0..1) and box, ``None`` when the detector did not run.
    """

    mask: np.ndarray
    contour: np.ndarray
    hull: np.ndarray
    defects: np.ndarray
    palm_center: np.ndarray
    palm_radius: float
    orientation: float  # degrees: direction from wrist to fingers, 0 = up, clockwise positive
    fingers: tuple[Finger, ...]
    holes: tuple[np.ndarray, ...]
    finger_count: int
    preshape: Preshape
    confidence: float
    image_size: tuple[int, int]  # (width, height)
    segmentation: str = "colour"
    path: str = "classical"  # which segmenter ran: 'learned' (detector + crop) or 'classical'
    detection: float | None = None  # the detector's confidence (heat-map peak, 0..1); None: it did not run
    detection_box: tuple[float, float, float, float] | None = None  # its box (x0, y0, x1, y1), input pixels
    timings: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        """Refuse an unknown preshape label; store a known one as its :class:`Preshape`."""
        try:
            label = Preshape(self.preshape)
        except ValueError:
            raise ValueError(f"unknown preshape {self.preshape!r}: expected one of "
                             f"{', '.join(PRESHAPES)}") from None
        object.__setattr__(self, "preshape", label)

    @property
    def fingertips(self) -> np.ndarray:
        """``(finger_count, 2)`` tip positions."""
        return np.array([f.tip for f in self.fingers], float).reshape(-1, 2)

    @property
    def skeleton(self) -> list[np.ndarray]:
        """One polyline per finger, palm -> tip."""
        return [f.polyline for f in self.fingers]

    @property
    def thumb(self) -> int | None:
        """Index of the thumb among ``fingers``, or None when it cannot be told."""
        for i, f in enumerate(self.fingers):
            if f.is_thumb:
                return i
        return None

    @property
    def area(self) -> int:
        """Pixels of the hand mask."""
        return int(np.count_nonzero(self.mask))

    def to_json(self) -> dict:
        """JSON-ready summary (what ``fluidhand perceive`` writes to ``hand.json``)."""
        return {
            "finger_count": self.finger_count,
            "preshape": self.preshape.value,  # the plain string
            "confidence": round(self.confidence, 3),
            "fingertips": [[round(float(v), 1) for v in t] for t in self.fingertips],
            "thumb": self.thumb,
            "palm_center": [round(float(v), 1) for v in self.palm_center],
            "palm_radius": round(float(self.palm_radius), 2),
            "orientation_deg": round(float(self.orientation), 1),
            "skeleton": [[[round(float(v), 1) for v in p] for p in line] for line in self.skeleton],
            "holes": len(self.holes),
            "area_px": self.area,
            "image_size": list(self.image_size),
            "segmentation": self.segmentation,
            "path": self.path,
            "detection": None if self.detection is None else round(self.detection, 3),
            "detection_box": None if self.detection_box is None else list(self.detection_box),
            "timings_ms": {k: round(v * 1e3, 2) for k, v in self.timings.items()},
        }
