"""How far the fluid must travel, and a schedule long enough for it.

The schedule's phases are times, but what a phase must be long enough for is a
distance: the fluid, starting where the colony starts, has to flow to the farthest
part of the shape, and it moves a roughly fixed number of particle spacings per
time unit (set by the fill drive, the damping and the sound speed, all per
spacing; at most the robots' ``speed_cap``). :func:`travel` measures that
distance, in spacings: the geodesic distance inside the mask from the start to the
farthest pixel of the shape, plus, for a start outside the shape, the way in (the
shortest path from the start to the mask, round any obstacle). :func:`stretch`
then gives the factor by which the schedule's times must grow so that its branch
and extend phases, ``t_extend - t_gather`` time units, cover that travel at
``min(travel_speed, speed_cap)`` spacings per time unit.

A colony of ``n`` unit-area particles has about ``sqrt(n)`` times its shape's
reach ratio (geodesic reach beyond the start disc over the square root of the
area) to travel, so for one shape this is the ``sqrt(n)`` law of
:func:`~pipeline.mapper.settings.grow_schedule`; across shapes it tells a hand
started at its palm (0.1 to 0.9 ``sqrt(n)`` spacings on the bundled photos) from
a thin spiral (3.6 to 6.6 ``sqrt(n)``).

Examples
--------
>>> import numpy as np
>>> m = np.zeros((20, 200), np.uint8); m[5:15, :] = 1  # a corridor 200 px long
>>> start = np.array([[0.5, 1.0]])  # world units of dx = 10 px: the corridor's left end
>>> round(travel(m, 10.0, start), 1)  # 196 px to the far corners, in spacings
19.6
"""

from __future__ import annotations

import math

import numpy as np

from .fields import geodesic_distance


def travel(mask: np.ndarray, dx: float, start: np.ndarray, obstacle: np.ndarray | None = None,
           outside: bool = False) -> float:
    """The distance (spacings) the fluid must travel from ``start`` (world points) to the farthest part of ``mask``.

    Inside the mask it is the geodesic distance (8-neighbour chamfer on the pixels) from the
    start region (:func:`start_region`: the disc the start particles fill) to the farthest
    reachable mask pixel. With ``outside`` (a start the caller named, maybe off the shape) the
    way in is added: the shortest path from the start to the mask through any pixel not in
    ``obstacle``, and inside the mask the distance is measured from where that path first meets it
    (a start disc that already overlaps the mask is measured from the overlap). Parts of the mask
    the start cannot reach do not count; 0 where it reaches none.
    """
    inside = np.asarray(mask) > 0
    h, w = inside.shape
    seeds = start_region(np.asarray(start, float), dx, (h, w))
    cell = 1.0 / dx  # one pixel, in spacings
    way_in = 0.0
    if outside and not (seeds & inside).any():
        free = np.ones((h, w), bool) if obstacle is None else ~(np.asarray(obstacle) > 0)
        d_out = geodesic_distance(seeds, free | seeds, cell)
        reach = d_out[inside]
        if not np.isfinite(reach).any():
            return 0.0
        way_in = float(reach[np.isfinite(reach)].min())
        seeds = inside & (d_out <= way_in + cell)  # where the way in meets the mask
    d = geodesic_distance(seeds & inside, inside, cell)[inside]
    d = d[np.isfinite(d)]
    return way_in + (float(d.max()) if d.size else 0.0)


def start_region(start: np.ndarray, dx: float, image_shape: tuple[int, int]) -> np.ndarray:
    """The pixels of the disc the start particles (world) fill: round their mean, out to the farthest of them.

    The fluid fills that disc as a whole (its particles outside the mask are pushed in along
    the wall), so the travel is measured from the disc, not from the few pixels that ``n``
    particles happen to sit on; the disc is then the same for every ``n`` (its radius is
    ``START_SPREAD sqrt(n / pi)`` spacings), and the travel grows exactly as ``sqrt(n)``.
    """
    h, w = image_shape
    c = start.mean(axis=0) * dx
    r = float(np.hypot(*(start * dx - c).T).max()) if len(start) > 1 else 0.0
    yy, xx = np.ogrid[:h, :w]
    region = (xx - c[0]) ** 2 + (yy - c[1]) ** 2 <= r * r
    if not region.any():  # a disc between pixel centres: its nearest pixel
        region[min(h - 1, max(0, int(round(c[1])))), min(w - 1, max(0, int(round(c[0]))))] = True
    return region


def stretch(travel_spacings: float, t_gather: float, t_extend: float, travel_speed: float | None,
            speed_cap: float | None = None) -> float:
    """The factor (>= 1) the schedule's times need so that branch and extend cover ``travel_spacings``.

    The branch and extend phases last ``t_extend - t_gather`` time units; at ``travel_speed``
    spacings per time unit (lowered to ``speed_cap`` where that is slower) they carry the fluid
    ``min(travel_speed, speed_cap) (t_extend - t_gather)`` spacings. The factor is the travel over
    that, and 1 where it is less (or ``travel_speed`` is None: the schedule is kept as set).

    Examples
    --------
    >>> stretch(120.0, 1.5, 9.0, 8.0)  # 120 spacings, 7.5 time units at 8 a unit cover 60
    2.0
    >>> stretch(40.0, 1.5, 9.0, 8.0), stretch(40.0, 1.5, 9.0, 8.0, speed_cap=2.0)
    (1.0, 2.6666666666666665)
    """
    if travel_speed is None:
        return 1.0
    speed = travel_speed if speed_cap is None else min(travel_speed, speed_cap)
    span = t_extend - t_gather
    if span <= 0 or not math.isfinite(travel_spacings):
        return 1.0
    return max(1.0, travel_spacings / (speed * span))
