"""The contract between mapper and SPH: :class:`ControlPlan`, and how to build one.

World units: image pixels divided by the particle spacing ``dx`` (so each
particle owns unit area and the scene's ``h`` is in spacings). ``to_world``
and ``to_pixels`` convert. Pixel ``(row i, column j)`` has its centre at
pixel coordinates ``(x, y) = (j, i)``, as in OpenCV and scikit-image.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy import ndimage

from ..errors import FluidhandError
from ..sph import Scene
from ..sph.setup import lattice_density
from ..vision import HandShape


class BudgetError(FluidhandError, ValueError):
    """The particle budget cannot resolve the hand (fingers narrower than the particles)."""


@dataclass(frozen=True)
class Phase:
    name: str  # gather, branch, extend, converge, hold
    start: float
    end: float


@dataclass
class ControlPlan:
    """Everything the SPH core needs to imitate one hand, in world units.

    Attributes
    ----------
    scene : Scene
    n : int
        Particle count.
    dx : float
        Particle spacing in image pixels (world unit).
    start : (n, 2)
        Initial positions (seeded random in the gather region).
    targets : (n, 2)
        Each particle's final place (its share of a finger or of the palm).
    region : (n,) int
        ``-1`` palm, ``k`` finger ``k``.
    paths : list of (m, 2)
        Per finger, the skeleton polyline palm -> tip that its particles follow.
    sdf : (H, W)
        Signed distance to the hand mask in world units (positive outside), on the
        image grid (pixel centres).
    schedule : list of Phase
    notes : list of str
        Warnings a user should read (too few particles for the fingers, ...).
    """

    scene: Scene
    n: int
    dx: float
    start: np.ndarray
    targets: np.ndarray
    region: np.ndarray
    paths: list[np.ndarray]
    sdf: np.ndarray
    schedule: list[Phase]
    t_end: float
    gains: dict = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    contact: np.ndarray | None = None  # OK/O: where thumb and index tips meet (world)
    palm_radius: float = 0.0  # world units; finger leaders start where their path leaves the palm

    def to_world(self, px: np.ndarray) -> np.ndarray:
        return np.asarray(px, float) / self.dx

    def to_pixels(self, w: np.ndarray) -> np.ndarray:
        return np.asarray(w, float) * self.dx

    def phase_at(self, t: float) -> str:
        for ph in self.schedule:
            if ph.start <= t < ph.end:
                return ph.name
        return self.schedule[-1].name


def signed_distance(mask: np.ndarray) -> np.ndarray:
    """Signed Euclidean distance to the mask boundary in pixels: negative inside, positive outside."""
    inside = mask > 0
    return ndimage.distance_transform_edt(~inside) - ndimage.distance_transform_edt(inside)


def ideal_lattice(mask: np.ndarray, n: int, inset: float = 0.0) -> tuple[np.ndarray, float]:
    """About ``n`` lattice points (pixels) inside ``mask``: the best any ``n`` particles can place.

    The spacing is tuned so that the clipped lattice holds ``n`` points
    (within a few); ``inset`` keeps points that many spacings inside the edge.
    Returns ``(points, spacing)``.
    """
    area = float(np.count_nonzero(mask))
    if area == 0:
        raise BudgetError("the hand mask is empty")
    sdf = signed_distance(mask)
    h, w = mask.shape
    dx = math.sqrt(area / n)
    pts = np.zeros((0, 2))
    for _ in range(12):
        xs = np.arange(0.5 * dx - 0.5, w - 0.5, dx)
        ys = np.arange(0.5 * dx - 0.5, h - 0.5, dx)
        gx, gy = np.meshgrid(xs, ys)
        cand = np.column_stack([gx.ravel(), gy.ravel()])
        d = ndimage.map_coordinates(sdf, [cand[:, 1], cand[:, 0]], order=1, mode="nearest")
        pts = cand[d < -inset * dx]
        if abs(len(pts) - n) <= max(2, n // 200):
            break
        dx *= math.sqrt(len(pts) / n) if len(pts) else 0.8
    return pts, dx


def finger_width(hand: HandShape) -> float:
    """Narrowest extended finger's width in pixels (twice the distance transform on its skeleton)."""
    if not hand.fingers:
        return float("inf")
    dt = ndimage.distance_transform_edt(hand.mask > 0)
    widths = []
    for f in hand.fingers:
        line = f.polyline
        seg = np.linspace(0.55, 0.85, 8)  # the middle of the finger, away from palm and tip
        total = np.r_[0, np.cumsum(np.hypot(*np.diff(line, axis=0).T))]
        if total[-1] <= 0:
            continue
        xs = np.interp(seg * total[-1], total, line[:, 0])
        ys = np.interp(seg * total[-1], total, line[:, 1])
        v = ndimage.map_coordinates(dt, [ys, xs], order=1, mode="nearest")
        widths.append(2.0 * float(np.median(v)))
    return min(widths) if widths else float("inf")


def rest_density(kernel: str, hfac: float) -> float:
    """Rest density of a unit-spacing, unit-mass lattice (zero Tait pressure there)."""
    return lattice_density(kernel, hfac, 1.0, 1.0)
