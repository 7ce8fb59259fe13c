"""Obstacles: a second mask the colony flows around on its way into the shape.

An obstacle (nonzero pixels of ``ControlPlan.obstacle``) is taken out of the
target (:func:`subtract`), and the field and local controllers add three
fields, all from the obstacle's and the target's static maps, never from where
the colony is:

* **repulsion** — ``a = AVOID * clip(CLEAR - psi, 0, CLEAR + 4) * n``, where
  ``psi`` is the signed distance to the obstacle in spacings (positive
  outside) and ``n = grad psi / |grad psi|`` points away from it: a wall
  ``CLEAR`` spacings outside the obstacle, the mirror of the inward wall that
  holds the fluid in the mask, and a brake on the speed of approach that lets the
  distance shrink no faster than ``GAMMA (psi - FLOOR)`` (a control barrier
  function), as a robot slows before a wall (:func:`repulsion`);
* **approach** — outside the target, the inward wall pushes down the geodesic
  distance to the target through free space (:func:`approach_direction`) instead of straight along
  the target's normal, so a colony that starts behind the obstacle goes round
  it rather than piling up against it (the way keeps ``APPROACH_CLEAR * CLEAR``
  spacings off the obstacle; nearer than that, the way round it through all the
  free space beyond ``FLOOR``).

SPH pressure spreads the colony round the obstacle's corners, the paper's
reason for fluids in swarms: the particles need no path each, the fluid flows.
"""

from __future__ import annotations

import numpy as np

from ..errors import InvalidImage
from .fields import FieldGrid, descent, geodesic_distance, unit_gradient

#: The repulsive wall stands this many spacings outside the obstacle ...
CLEAR = 1.0
#: ... with this gain per spacing inside it (the inward wall's is ``MapperSettings.inward``, 8), up to
#: ``CLEAR + 4`` spacings deep: it holds a crowd that the fluid's pressure presses against it.
AVOID = 600.0
#: A particle may close on the obstacle at most ``GAMMA * (psi - FLOOR)`` spacings per time unit ...
GAMMA = 3.0
FLOOR = 0.5
#: ... faster approaches are braked at this rate (per time unit), from ``BAND`` spacings out.
BRAKE = 20.0
BAND = 10.0
#: The approach keeps this many margins clear of the obstacle (its way round does not graze the wall).
APPROACH_CLEAR = 2.0
#: With an obstacle the step is at most this Courant number: the repulsion and the brake act only on what
#: each step sees, so a longer step lets a particle the stiff fluid flings out during hold cross the band
#: between two steps (docs/colony.md, obstacles).
OBSTACLE_CFL = 1.0


def check(target: np.ndarray, obstacle: np.ndarray | None) -> np.ndarray | None:
    """``obstacle`` as a uint8 mask of ``target``'s shape (None stays None); a clear error otherwise."""
    if obstacle is None:
        return None
    ob = np.asarray(obstacle)
    if ob.shape != np.asarray(target).shape:
        raise InvalidImage(f"the obstacle mask is {ob.shape[1] if ob.ndim > 1 else ob.shape}x{ob.shape[0]} "
                           f"pixels, the shape's {target.shape[1]}x{target.shape[0]}: they must be the same size")
    return (ob > 0).astype(np.uint8)


def subtract(target: np.ndarray, obstacle: np.ndarray) -> np.ndarray:
    """The target less the obstacle (uint8); a clear error where nothing is left.

    Examples
    --------
    >>> t = np.zeros((4, 6), np.uint8); t[:, :4] = 1
    >>> o = np.zeros_like(t); o[:, 2:] = 1
    >>> int(subtract(t, o).sum())
    8
    """
    out = ((np.asarray(target) > 0) & ~(np.asarray(obstacle) > 0)).astype(np.uint8)
    if not out.any():
        raise InvalidImage("the obstacle covers the whole shape: nothing is left for the colony to form")
    return out


def approach_direction(goal: np.ndarray, free: np.ndarray, cell: float) -> tuple[np.ndarray, np.ndarray]:
    """Unit directions ``(x, y)`` down the geodesic distance to ``goal`` through ``free`` cells (0 where cut off)."""
    d = geodesic_distance(goal, free | goal, cell)
    ax, ay = np.zeros(goal.shape), np.zeros(goal.shape)
    descent(d, ax, ay)
    return ax, ay


def obstacle_fields(grid: FieldGrid, obstacle_sdf_px: np.ndarray, dx: float,
                    target_phi: np.ndarray) -> tuple[np.ndarray, ...]:
    """On ``grid``: ``psi`` (spacings from the obstacle, positive outside), its unit normal, and the approach.

    ``obstacle_sdf_px`` is the obstacle's signed distance in pixels on the image
    grid, ``target_phi`` the target's signed distance in spacings on ``grid``.
    Returns ``(psi, nx, ny, ax, ay)``; ``(ax, ay)`` leads to the target round
    the obstacle (kept ``CLEAR`` spacings clear of it).
    """
    psi = grid.resample(obstacle_sdf_px, dx) / dx
    nx, ny = unit_gradient(psi)
    goal = target_phi < 0
    ax, ay = approach_direction(goal, psi > APPROACH_CLEAR * CLEAR, grid.cell)
    # nearer the obstacle: round it as close as the floor allows (the wall keeps the particles off it)
    band = ~goal & (psi <= APPROACH_CLEAR * CLEAR)
    bx, by = approach_direction(goal, psi > FLOOR, grid.cell)
    ax[band], ay[band] = bx[band], by[band]
    return psi, nx, ny, ax, ay


def repulsion(psi: np.ndarray, nx: np.ndarray, ny: np.ndarray, u: np.ndarray, v: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray]:
    """The obstacle's wall and brake at particles with obstacle distance ``psi`` (spacings) and velocity ``(u, v)``.

    The wall is ``AVOID * clip(CLEAR - psi, 0, CLEAR + 4)`` along ``n``; the brake a
    barrier on the approach speed ``-v . n`` (a control barrier function: the distance
    may shrink no faster than ``GAMMA (psi - FLOOR)``, so it only tends to ``FLOOR``):
    ``BRAKE * max(-GAMMA (psi - FLOOR) - v . n, 0)`` along ``n``, within ``BAND`` spacings.

    Examples
    --------
    >>> ax, ay = repulsion(np.array([0.5, 2.0, 20.0]), np.ones(3), np.zeros(3), np.full(3, -10.0), np.zeros(3))
    >>> ax.round(1).tolist(), ay.tolist()  # in the margin; outside it but closing fast; far away: nothing
    ([500.0, 110.0, 0.0], [0.0, 0.0, 0.0])
    """
    push = AVOID * np.clip(CLEAR - psi, 0.0, CLEAR + 4.0)
    vn = u * nx + v * ny
    limit = -GAMMA * np.maximum(psi - FLOOR, 0.0)  # the fastest allowed approach (a negative v . n)
    brake = np.where(psi < BAND, BRAKE * np.maximum(limit - vn, 0.0), 0.0)
    a = push + brake
    return a * nx, a * ny
