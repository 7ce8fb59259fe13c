"""Neighbour search by cell linked list, O(N) per step.

Particles are binned into square-ish cells of side >= 2h (a counting sort),
then each particle scans the 3x3 block of cells around its own. The result is
a padded :class:`NeighbourList`: for particle ``i`` the first ``count[i]``
entries of row ``i`` hold the neighbour index ``j`` (self excluded), the kernel
value ``W_ij`` and ``F_ij = W'(r_ij)/r_ij``. Every equation reuses it, so the
kernel is evaluated once per pair and step.

The search knows nothing of the equations; it only needs positions, ``h``,
the kernel and the domain (for periodic wrapping).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numba
import numpy as np

from ..errors import NeighbourOverflow
from .kernels import SUPPORT, kernel_wf_r2

#: Refuse neighbour lists above this many entries (about 2 GB of memory).
MAX_ENTRIES = 100_000_000


@dataclass
class NeighbourList:
    """Padded neighbour arrays: rows are particles, ``count`` gives each row's fill."""

    index: np.ndarray  # (n, k) int32
    w: np.ndarray  # (n, k) float64
    f: np.ndarray  # (n, k) float64
    count: np.ndarray  # (n,) int32

    @property
    def mean(self) -> float:
        """Mean number of neighbours (self excluded)."""
        return float(self.count.mean()) if self.count.size else 0.0


@dataclass(frozen=True)
class Grid:
    """Cell grid over the domain box."""

    xmin: float
    ymin: float
    cx: float
    cy: float
    nx: int
    ny: int

    @staticmethod
    def for_box(box: tuple[float, float, float, float], h: float, periodic: tuple[bool, bool]) -> "Grid":
        xmin, xmax, ymin, ymax = box
        size = SUPPORT * h
        dims = []
        for lo, hi, per in ((xmin, xmax, periodic[0]), (ymin, ymax, periodic[1])):
            length = hi - lo
            n = max(1, int(math.floor(length / size)) if per else int(math.ceil(length / size)))
            dims.append((n, length / n if per else size))
        (nx, cx), (ny, cy) = dims
        return Grid(xmin, ymin, cx, cy, nx, ny)


@numba.njit(cache=True)
def bin_particles(x, y, active, xmin, ymin, cx, cy, nx, ny):
    """Counting sort of active particles into cells; returns ``(start, order, cell)``."""
    n = x.size
    ncell = nx * ny
    cell = np.empty(n, np.int64)
    counts = np.zeros(ncell + 1, np.int64)
    for i in range(n):
        if not active[i]:
            cell[i] = -1
            continue
        ix = int((x[i] - xmin) / cx)
        iy = int((y[i] - ymin) / cy)
        ix = min(max(ix, 0), nx - 1)
        iy = min(max(iy, 0), ny - 1)
        c = iy * nx + ix
        cell[i] = c
        counts[c + 1] += 1
    for c in range(ncell):
        counts[c + 1] += counts[c]
    start = counts.copy()
    order = np.empty(counts[ncell], np.int64)
    fill = counts[:ncell].copy()
    for i in range(n):
        c = cell[i]
        if c >= 0:
            order[fill[c]] = i
            fill[c] += 1
    return start, order, cell


@numba.njit(cache=True, inline="always", fastmath=True)
def _scan(i, xi, yi, sx, sy, s0, s1, xs, ys, order, r2max, index, wv, c, k):
    """Append the neighbours of particle ``i`` among sorted slots ``s0:s1`` with their ``r^2``; returns the new count.

    Branch-free: every candidate is written to the next free slot, and the count moves on only
    for a neighbour, so the next candidate overwrites a miss. In a disordered colony about a third
    of the candidates are neighbours, which a branch mispredicts often (1.5x slower). ``wv`` holds
    ``r^2`` until :func:`_kernel_row` turns it into ``W``.

    Module level, not a closure: a compiled function in a closure cell changes the cache key in every
    process, so the search would be compiled anew each time (2-3 s of every cold start).
    """
    for s in range(s0, s1):
        dx = xi - xs[s] + sx
        dy = yi - ys[s] + sy
        r2 = dx * dx + dy * dy
        j = order[s]
        if c < k:
            index[i, c] = j
            wv[i, c] = r2
        c += (r2 < r2max) & (j != i)
    return c


@numba.njit(cache=True, inline="always", fastmath=True)
def _kernel_row(kid, i, n, inv_h, alpha, h, gscale, wv, fv):
    """Replace the ``r^2`` of row ``i``'s first ``n`` neighbours by ``W`` and fill ``F``."""
    for kk in range(n):
        w, f = kernel_wf_r2(kid, wv[i, kk], inv_h, alpha, h, gscale)
        wv[i, kk] = w
        fv[i, kk] = f


@lru_cache(maxsize=None)
def _search_pass(kid: int, px: bool, py: bool):
    """Compile the neighbour search for one kernel and periodicity (constants)."""
    KID, PX, PY = kid, px, py

    @numba.njit(cache=True, parallel=True, fastmath=True)
    def search(x, y, xs, ys, h, alpha, gscale, start, order, cell, nx, ny, lx, ly, index, wv, fv, count):
        k = index.shape[1]
        r2max = (SUPPORT * h) ** 2
        inv_h = 1.0 / h
        for i in range(x.size):
            if cell[i] < 0:
                count[i] = 0
        # visit particles in cell order: consecutive ones scan the same cells (cache reuse)
        for p in numba.prange(order.size):
            i = order[p]
            ci = cell[i]
            ix = ci % nx
            iy = ci // nx
            c = 0
            xi = xs[p]
            yi = ys[p]
            for dy_ in range(-1, 2):
                jy = iy + dy_
                sy = 0.0  # periodic shift of the whole cell row: no per-pair wrapping
                if PY:
                    if jy < 0:
                        jy += ny
                        sy = ly
                    elif jy >= ny:
                        jy -= ny
                        sy = -ly
                elif jy < 0 or jy >= ny:
                    continue
                row = jy * nx
                if PX and (ix == 0 or ix == nx - 1):
                    # the row wraps: scan its three cells one by one, each with its shift
                    for dx_ in range(-1, 2):
                        jx = ix + dx_
                        sx = 0.0
                        if jx < 0:
                            jx += nx
                            sx = lx
                        elif jx >= nx:
                            jx -= nx
                            sx = -lx
                        c = _scan(i, xi, yi, sx, sy, start[row + jx], start[row + jx + 1], xs, ys, order, r2max,
                                  index, wv, c, k)
                else:
                    # the (up to) three cells of a row are contiguous in cell order: one scan
                    lo = max(ix - 1, 0)
                    hi = min(ix + 1, nx - 1)
                    c = _scan(i, xi, yi, 0.0, sy, start[row + lo], start[row + hi + 1], xs, ys, order, r2max,
                              index, wv, c, k)
            count[i] = c
            _kernel_row(KID, i, min(c, k), inv_h, alpha, h, gscale, wv, fv)

    return search


class NeighbourSearch:
    """Reusable cell-linked-list search for one scene geometry.

    Parameters
    ----------
    kid : int
        Kernel code (:func:`pipeline.sph.kernels.kernel_id`).
    h, alpha : float
        Smoothing length and kernel constant.
    gscale : float
        Gradient factor (:func:`pipeline.sph.kernels.gradient_scale`).
    box : tuple
        Domain ``(xmin, xmax, ymin, ymax)``.
    periodic : (bool, bool)
        Periodic axes.
    """

    def __init__(self, kid: int, h: float, alpha: float, box, periodic=(False, False), gscale: float = 1.0):
        self.h, self.alpha, self.gscale = float(h), float(alpha), float(gscale)
        self.grid = Grid.for_box(box, h, periodic)
        self.lx, self.ly = box[1] - box[0], box[3] - box[2]
        self._search = _search_pass(kid, bool(periodic[0]), bool(periodic[1]))
        self._width = 32
        self._lists: NeighbourList | None = None

    def build(self, x: np.ndarray, y: np.ndarray, active: np.ndarray) -> NeighbourList:
        """Neighbour list of the active particles at positions ``x, y``."""
        g = self.grid
        start, order, cell = bin_particles(x, y, active, g.xmin, g.ymin, g.cx, g.cy, g.nx, g.ny)
        xs, ys = x[order], y[order]
        n = x.size
        while True:
            nl = self._lists
            if nl is None or nl.index.shape != (n, self._width):
                nl = NeighbourList(
                    np.empty((n, self._width), np.int32),
                    np.empty((n, self._width)),
                    np.empty((n, self._width)),
                    np.zeros(n, np.int32),
                )
                self._lists = nl
            self._search(
                x, y, xs, ys, self.h, self.alpha, self.gscale, start, order, cell, g.nx, g.ny, self.lx, self.ly,
                nl.index, nl.w, nl.f, nl.count,
            )
            need = int(nl.count.max()) if n else 0
            if need <= self._width:
                return nl
            width = max(need + need // 4, 2 * self._width)
            if width * n > MAX_ENTRIES:
                raise NeighbourOverflow(
                    f"particles collapsed: one has {need} neighbours within 2h, so the lists "
                    f"would need {width * n:,} entries (limit {MAX_ENTRIES:,}); "
                    "raise pressure stiffness, lower forces or reduce h"
                )
            self._width = width
