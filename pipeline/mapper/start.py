"""Where the colony starts: a seeded random disc, or a hexagonal lattice where robots must keep apart.

Both hold ``n`` particles in a disc of ``START_SPREAD**2`` unit areas each, at a given centre (the palm,
a shape's deepest point, or a point the caller names), moved inwards so that it lies inside the image.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import SettingsError
from .obstacle import CLEAR as OBSTACLE_CLEAR
from .plan import signed_distance
from .settings import MapperSettings

#: Start disc radius, in units of the radius of a disc holding ``n`` unit-area particles.
START_SPREAD = 1.3


def start_for(settings: MapperSettings, n: int, center: np.ndarray, image_shape: tuple[int, int], dx: float,
              seed: int, obstacle: np.ndarray | None = None, lattice: bool = False) -> np.ndarray:
    """The start (world) a plan with ``settings`` gets: :func:`start_lattice` where ``min_separation`` is set
    (no pair may start closer than the lattice's spacing) or ``lattice`` is asked for, else :func:`start_disc`;
    clear of ``obstacle``."""
    if settings.min_separation is not None or lattice:
        clear = None if obstacle is None else signed_distance(obstacle) < OBSTACLE_CLEAR * dx
        return start_lattice(n, center, image_shape, dx, seed, clear)
    start = start_disc(n, center, image_shape, dx, seed)
    return start if obstacle is None else start_clear_of(obstacle, start, center, dx, seed)


def start_disc(n: int, center: np.ndarray, image_shape: tuple[int, int], dx: float, seed: int) -> np.ndarray:
    """``n`` seeded random points (world) in a disc at ``center``, moved to lie inside the image."""
    rng = np.random.default_rng(seed)
    radius = START_SPREAD * math.sqrt(n / math.pi)
    h, w = image_shape
    lo, hi = radius, np.array([w, h]) / dx - radius
    c = np.where(lo < hi, np.clip(center, lo, hi), np.array([w, h]) / (2 * dx))
    rr = radius * np.sqrt(rng.uniform(0, 1, n))
    th = rng.uniform(0, 2 * np.pi, n)
    return c + np.column_stack([rr * np.cos(th), rr * np.sin(th)])


def start_lattice(n: int, center: np.ndarray, image_shape: tuple[int, int], dx: float, seed: int,
                  clear: np.ndarray | None = None) -> np.ndarray:
    """``n`` points (world) of a hexagonal lattice round ``center``, as dense as :func:`start_disc`'s.

    The disc's ``n`` points have ``START_SPREAD**2`` unit areas each, so the lattice's spacing is
    ``START_SPREAD sqrt(2 / sqrt(3))`` (1.40 spacings): the ``n`` lattice points nearest the centre,
    no two closer than that, which a random disc cannot promise (its closest pair is a few
    hundredths of a spacing apart). The lattice is turned by a seeded angle, so seeds still differ,
    and moved inwards like the disc. ``clear`` (a boolean mask of the image, True where a point
    may not lie, e.g. an obstacle and its margin) drops the points there and takes the next ones out.

    Examples
    --------
    >>> from scipy.spatial import cKDTree
    >>> p = start_lattice(200, np.array([40.0, 40.0]), (800, 800), 10.0, 0)
    >>> len(p), round(float(cKDTree(p).query(p, 2)[0][:, 1].min()), 3)
    (200, 1.397)
    """
    a = START_SPREAD * math.sqrt(2.0 / math.sqrt(3.0))
    radius = START_SPREAD * math.sqrt(n / math.pi)
    h, w = image_shape
    lo, hi = radius, np.array([w, h]) / dx - radius
    c = np.where(lo < hi, np.clip(center, lo, hi), np.array([w, h]) / (2 * dx))
    k = int(math.ceil(3.0 * radius / a)) + 2
    while True:
        i, j = np.meshgrid(np.arange(-k, k + 1), np.arange(-k, k + 1))
        pts = a * np.column_stack([(i + 0.5 * (j % 2)).ravel(), (j * math.sqrt(3.0) / 2).ravel()])
        th = np.random.default_rng(seed).uniform(0.0, math.pi / 3)
        rot = np.array([[math.cos(th), -math.sin(th)], [math.sin(th), math.cos(th)]])
        pts = c + pts @ rot.T
        if clear is not None:
            px = np.rint(pts * dx).astype(int)
            inside = (px[:, 0] >= 0) & (px[:, 0] < w) & (px[:, 1] >= 0) & (px[:, 1] < h)
            ok = ~inside.copy()
            ok[inside] = ~clear[px[inside, 1], px[inside, 0]]
            pts = pts[ok]
        if len(pts) >= n or k > 4 * math.sqrt(n) + 50:
            break
        k *= 2
    if len(pts) < n:
        raise SettingsError(f"the colony's start (a lattice at x, y = {c[0] * dx:.0f}, {c[1] * dx:.0f} px) is "
                            "covered by the obstacle; start it elsewhere")
    d = np.hypot(*(pts - c).T)
    return pts[np.argsort(d, kind="stable")[:n]]


def start_clear_of(obstacle: np.ndarray, start: np.ndarray, center: np.ndarray, dx: float, seed: int,
                   tries: int = 50) -> np.ndarray:
    """``start`` (world) with its points on or near the obstacle (within its margin) drawn again from the same disc.

    Raises :class:`SettingsError` where the disc at ``center`` (world) is too nearly covered by the
    obstacle to hold the colony.
    """
    near = signed_distance(obstacle) < OBSTACLE_CLEAR * dx  # pixels on the obstacle or in its margin
    h, w = obstacle.shape
    start = start.copy()

    def bad(pts):
        px = np.clip(np.rint(pts * dx).astype(int), 0, [w - 1, h - 1])
        return near[px[:, 1], px[:, 0]]

    out = bad(start)
    for k in range(tries):
        if not out.any():
            return start
        more = start_disc(len(start), center, obstacle.shape, dx, seed + 1 + k)  # the same disc: the same n
        more = more[~bad(more)][: int(out.sum())]
        idx = np.flatnonzero(out)[: len(more)]
        start[idx] = more
        out = bad(start)
    if out.any():
        x, y = center * dx
        raise SettingsError(f"the colony's start (a disc at x, y = {x:.0f}, {y:.0f} px) is covered by the obstacle; "
                            "start it elsewhere")
    return start
