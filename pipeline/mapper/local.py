"""The decentralised controller: each particle senses only its neighbours and the target image around itself.

``control = "local"``. The field controller's *fill* drive descends a geodesic
distance to the parts of the mask that the colony does not cover yet, and
"not covered" is read from the SPH colour function of the *whole* colony on a
global grid. A robot has no such picture. Here each particle ``i`` estimates
coverage from what a robot could sense, in the manner of mean-shift shape
assembly (Sun et al., "Mean-shift exploration in shape assembly of robot
swarms", *Nature Communications* 14, 3476, 2023):

1. **Sense.** Its neighbours ``N_i = {j : |x_j - x_i| < r}``, ``r`` the sensing
   radius ``settings.sense`` (spacings), and the target image sampled at the
   points ``p = x_i + o`` of a stencil ``o`` (a square lattice
   :data:`STENCIL` spacings fine, ``|o| <= r``) in its own frame. A sample
   is a *target cell* where the mask wants fluid (inside the wall, as the
   field controller's grid says; in *gather* only near the palm).
2. **Occupancy.** A target cell is *occupied* where ``i`` itself or any
   ``j`` in ``N_i`` lies within :data:`OCCUPIED` spacings of it (a particle
   owns unit area, so a disc a little over ``1/sqrt(2)`` across covers the
   gaps of a settled lattice); nothing beyond ``r`` is seen.
3. **Mean shift.** The particle accelerates toward the mean ``m_i`` of the
   unoccupied target cells it sees, ``d = m_i - x_i``:
   ``a_fill = FRONT * fill * d / max(|d|, RAMP * r)``, and feels no fill where
   it sees none. Only the colony's front sees empty cells, where the field
   controller drives every particle, so the front gets :data:`FRONT` times
   the field's ``fill`` (measured on held-out photos: at 1x the fluid reaches
   the fingertips late, see ``docs/colony.md``); the ramp keeps a particle
   that sees a few stray empty cells all round from being thrown about.

The fluid does the rest, as under the field controller: the particles at the
colony's edge move into the empty parts of the shape they see, the pressure
(with the preset's background pressure, a gas that always expands into free
room) lets the interior follow, and the inward wall, the wall the kernel sees
(``wall_boundary``, which keeps a stiff fluid's front inside the shape), the
damping schedule, the hold's wait for a packed colony (``hold_dense``) and the
OK/O contact attractor are the field controller's own
(:class:`~pipeline.mapper.field.FieldController`, whose ``update_fill`` this
controller never calls). No particle is told a place; its target cells
change as its neighbours move. The global grid of the target image is the
map every robot carries, not a reading of the colony.

Examples
--------
>>> import numpy as np
>>> from pipeline.mapper import MapperSettings
>>> from pipeline.mapper.build import plan_for_mask
>>> m = np.zeros((80, 80), np.uint8); m[10:70, 10:70] = 1
>>> plan = plan_for_mask(m, MapperSettings(control="local", particles=100, sense=3.0))
>>> ctrl = LocalController(plan)
>>> from pipeline.sph import ParticleState
>>> st = ParticleState.from_positions(np.array([[3.5, 6.9], [9.0, 9.0]]), 1.0)
>>> np.round(ctrl.local_fill(st, 5.0), 2)  # each moves away from the wall, into the empty square it sees
array([[ 2.  ,  0.  ],
       [-1.41, -1.41]])
"""

from __future__ import annotations

import math

import numba
import numpy as np

from ..sph import ParticleState
from .field import _FX, _FY, CELL, FieldController
from .plan import ControlPlan

#: Stencil step of the target samples round each particle, in spacings (the field grid's cell).
STENCIL = CELL
#: A target cell within this many spacings of a particle counts as occupied.
OCCUPIED = 0.8
#: The fill acceleration is ``FRONT * fill`` toward the mean of the empty cells seen ...
FRONT = 2.0
#: ... falling linearly to 0 where that mean is nearer than ``RAMP * r`` (a few stray empty cells around).
RAMP = 0.1


def stencil(r: float, step: float = STENCIL) -> np.ndarray:
    """The offsets ``(k, 2)`` of a square lattice ``step`` fine within the disc of radius ``r``, in spacings."""
    m = int(math.floor(r / step))
    a = np.arange(-m, m + 1) * step
    ox, oy = np.meshgrid(a, a)
    keep = ox ** 2 + oy ** 2 <= r * r
    return np.column_stack([ox[keep], oy[keep]])


@numba.njit(cache=True, nogil=True)
def _cell_list(x, y, active, r):
    """Buckets of side ``r`` over the active particles: ``(head, nxt, xmin, ymin, nx, ny)`` (linked lists)."""
    n = x.size
    xmin, ymin = np.inf, np.inf
    xmax, ymax = -np.inf, -np.inf
    for i in range(n):
        if active[i]:
            xmin, xmax = min(xmin, x[i]), max(xmax, x[i])
            ymin, ymax = min(ymin, y[i]), max(ymax, y[i])
    if xmin > xmax:
        xmin, xmax, ymin, ymax = 0.0, 0.0, 0.0, 0.0
    nx = int((xmax - xmin) / r) + 1
    ny = int((ymax - ymin) / r) + 1
    head = np.full(nx * ny, -1, np.int64)
    nxt = np.full(n, -1, np.int64)
    for i in range(n):
        if active[i]:
            c = int((y[i] - ymin) / r) * nx + int((x[i] - xmin) / r)
            nxt[i] = head[c]
            head[c] = i
    return head, nxt, xmin, ymin, nx, ny


@numba.njit(cache=True, nogil=True, parallel=True, fastmath=True)
def _mean_shift(x, y, active, want, cell, r, step, occ, gain, ramp, out):
    """Per particle, ``gain * d / max(|d|, ramp r)``, ``d = m_i - x_i`` toward the mean of the unoccupied target
    cells it senses (0: none).

    Neighbours are found with a cell list of side ``r``; each particle marks, on
    its own stencil grid (``step`` fine, centred on itself), the cells within
    ``occ`` of itself and of each neighbour within ``r``, then averages the
    unmarked stencil cells where ``want`` (the target image on the field grid,
    cells ``cell`` wide) is set. Particles are independent: one thread each.
    """
    n = x.size
    h, w = want.shape
    head, nxt, xmin, ymin, nx, ny = _cell_list(x, y, active, r)
    m = int(r / step)
    side = 2 * m + 1
    r2, occ2 = r * r, occ * occ
    for i in numba.prange(n):
        out[i, 0] = 0.0
        out[i, 1] = 0.0
        if not active[i]:
            continue
        mark = np.zeros((side, side), np.bool_)
        ci, cj = int((y[i] - ymin) / r), int((x[i] - xmin) / r)
        for a in range(max(0, ci - 1), min(ny, ci + 2)):
            for b in range(max(0, cj - 1), min(nx, cj + 2)):
                j = head[a * nx + b]
                while j >= 0:
                    rx, ry = x[j] - x[i], y[j] - y[i]
                    if rx * rx + ry * ry < r2:  # sensed: i itself (j == i) and its neighbours
                        # the stencil rows within occ of the sensed particle, and on each row its column run
                        u0 = max(0, int(math.ceil((ry - occ) / step)) + m)
                        u1 = min(side - 1, int(math.floor((ry + occ) / step)) + m)
                        for u in range(u0, u1 + 1):
                            ey = (u - m) * step - ry
                            half = occ2 - ey * ey
                            if half <= 0.0:
                                continue
                            half = math.sqrt(half)
                            v0 = max(0, int(math.floor((rx - half) / step)) + m + 1)
                            v1 = min(side - 1, int(math.ceil((rx + half) / step)) + m - 1)
                            for v in range(v0, v1 + 1):
                                mark[u, v] = True
                    j = nxt[j]
        sx, sy, k = 0.0, 0.0, 0
        for u in range(side):
            oy = (u - m) * step
            pi = int(math.floor((y[i] + oy) / cell))
            if pi < 0 or pi >= h:
                continue
            for v in range(side):
                ox = (v - m) * step
                if mark[u, v] or ox * ox + oy * oy > r2:
                    continue
                pj = int(math.floor((x[i] + ox) / cell))
                if pj < 0 or pj >= w or not want[pi, pj]:
                    continue
                sx += ox
                sy += oy
                k += 1
        if k > 0:
            dx, dy = sx / k, sy / k
            scale = gain / max(math.sqrt(dx * dx + dy * dy), ramp * r)
            out[i, 0] = dx * scale
            out[i, 1] = dy * scale


class LocalController(FieldController):
    """Callables ``body_force(state, t)`` and ``attractors(state, t)`` for one plan (``control = "local"``).

    The field controller's wall, schedule, damping and contact attractor, with its
    global fill field replaced by each particle's own mean shift toward the
    unoccupied target cells within ``settings.sense`` spacings (module docstring).
    """

    def __init__(self, plan: ControlPlan):
        super().__init__(plan)
        self.sense = float(plan.settings.sense)
        self._want_gather = np.ascontiguousarray(self._want & self._palm_cells)
        self._want_all = np.ascontiguousarray(self._want)
        self._shift = np.zeros((0, 2))

    def update_fill(self, state: ParticleState, t: float) -> int:  # noqa: D102 (the global reading is refused)
        raise RuntimeError("the local controller reads no global coverage")

    def local_fill(self, state: ParticleState, t: float) -> np.ndarray:
        """``(n, 2)``: each particle's fill direction from its own mean shift (module docstring; 0 where it sees
        no empty target cell, and for inactive particles), in units of ``settings.fill``."""
        if self._shift.shape[0] != state.n:
            self._shift = np.zeros((state.n, 2))
        want = self._want_gather if self.plan.phase_at(t) == "gather" else self._want_all
        _mean_shift(np.ascontiguousarray(state.x, float), np.ascontiguousarray(state.y, float),
                    np.ascontiguousarray(state.active, np.bool_), want, CELL, self.sense, STENCIL, OCCUPIED,
                    FRONT, RAMP, self._shift)
        return self._shift

    def body_force(self, state: ParticleState, t: float) -> np.ndarray:
        self._advance(state, t)
        f = self._sample_step(state)
        shift = self.local_fill(state, t)
        f[:, _FX], f[:, _FY] = shift[:, 0], shift[:, 1]  # the fill term of the field controller, sensed locally
        return self._accelerations(state, t, f)
