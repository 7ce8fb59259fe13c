"""Neighbour search by cell linked list, O(N) per step.

Particles are binned into square-ish cells of side >= 2h (a counting sort),
then each particle scans the 3x3 block of cells around its own. The result is
a padded :class:`NeighbourList`: for particle ``i`` the first ``count[i]``
entries of row ``i`` hold the neighbour index ``j`` (self excluded), the kernel
value ``W_ij`` and ``F_ij = W'(r_ij)/r_ij``. Every equation reuses it, so the
kernel is evaluated once per pair and step.

A step on one thread uses :mod:`.pairs` instead: the same cells, half the stencil, each pair once.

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
from .binning import bin_particles  # noqa: F401  (the counting sort, here since the padded rows first used it)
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


@numba.njit(cache=True, nogil=True, inline="always", fastmath=True)
def _scan(i, xi, yi, sx, sy, s0, s1, xs, ys, order, r2max, index, wv, c, k):
    """Append the neighbours of particle ``i`` among sorted slots ``s0:s1`` with their ``r^2``; returns the new count.

    The caller leaves particle ``i``'s own slot out of the range (a test per candidate for it cost
    0.9 ns of the 3 ns a candidate took).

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
        if c < k:
            index[i, c] = order[s]
            wv[i, c] = r2
        c += r2 < r2max
    return c


@numba.njit(cache=True, nogil=True, inline="always", fastmath=True)
def _kernel_row(kid, i, n, inv_h, alpha, h, gscale, wv, fv):
    """Replace the ``r^2`` of row ``i``'s first ``n`` neighbours by ``W`` and fill ``F``."""
    for kk in range(n):
        w, f = kernel_wf_r2(kid, wv[i, kk], inv_h, alpha, h, gscale)
        wv[i, kk] = w
        fv[i, kk] = f


@numba.njit(cache=True, nogil=True, inline="always")
def wrap_cell(j, n, length):
    """A periodic axis's cell index ``j`` (one beyond either end at most) brought into ``0..n-1``.

    Returns ``(j, shift)``: ``shift`` is added to a particle's distance to those in cell ``j``
    (a cell wrapped from the far end lies a box ``length`` away).

    Examples
    --------
    >>> wrap_cell(-1, 10, 25.0), wrap_cell(10, 10, 25.0), wrap_cell(4, 10, 25.0)
    ((9, 25.0), (0, -25.0), (4, 0.0))
    """
    if j < 0:
        return j + n, length
    if j >= n:
        return j - n, -length
    return j, 0.0


@lru_cache(maxsize=None)
def _search_pass(kid: int, px: bool, py: bool, kernel: bool = True):
    """Compile the neighbour search for one kernel and periodicity (constants).

    With ``kernel`` the rows end as ``W`` and ``F`` of the pairs within ``radius``; without, as
    candidates (``wv`` is then scratch) for :func:`_refresh_pass`.
    """
    KID, PX, PY, KERNEL = kid, px, py, kernel

    @numba.njit(cache=True, nogil=True, parallel=True, fastmath=True)
    def search(x, y, xs, ys, h, alpha, gscale, radius, start, order, cell, nx, ny, lx, ly, index, wv, fv, count):
        k = index.shape[1]
        r2max = radius * radius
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
                    jy, sy = wrap_cell(jy, ny, ly)
                elif jy < 0 or jy >= ny:
                    continue
                row = jy * nx
                if PX and (ix == 0 or ix == nx - 1):
                    # the row wraps: scan its three cells one by one, each with its shift
                    for dx_ in range(-1, 2):
                        jx, sx = wrap_cell(ix + dx_, nx, lx)
                        s0, s1 = start[row + jx], start[row + jx + 1]
                        if dy_ == 0 and dx_ == 0:  # its own cell: all but its own slot
                            c = _scan(i, xi, yi, sx, sy, s0, p, xs, ys, order, r2max, index, wv, c, k)
                            s0 = p + 1
                        c = _scan(i, xi, yi, sx, sy, s0, s1, xs, ys, order, r2max, index, wv, c, k)
                else:
                    # the (up to) three cells of a row are contiguous in cell order: one scan
                    s0, s1 = start[row + max(ix - 1, 0)], start[row + min(ix + 1, nx - 1) + 1]
                    if dy_ == 0:  # its own row: all but its own slot
                        c = _scan(i, xi, yi, 0.0, sy, s0, p, xs, ys, order, r2max, index, wv, c, k)
                        s0 = p + 1
                    c = _scan(i, xi, yi, 0.0, sy, s0, s1, xs, ys, order, r2max, index, wv, c, k)
            count[i] = c
            if KERNEL:
                _kernel_row(KID, i, min(c, k), inv_h, alpha, h, gscale, wv, fv)

    return search


@numba.njit(cache=True, nogil=True, inline="always")
def _wrapped(d, length):
    """The minimum image of separation ``d`` on a periodic axis of ``length``, branch-free (``|d| < 1.5 length``)."""
    return d - length * ((d > 0.5 * length) - (d < -0.5 * length))


@lru_cache(maxsize=None)
def _refresh_pass(kid: int, px: bool, py: bool):
    """Compile the step's pass over kept candidate lists: the pairs now within ``2h``, with ``W`` and ``F``."""
    KID, PX, PY = kid, px, py

    @numba.njit(cache=True, nogil=True, parallel=True, fastmath=True)
    def refresh(x, y, h, alpha, gscale, lx, ly, cand, ccount, active, index, wv, fv, count):
        k = index.shape[1]
        r2max = (SUPPORT * h) ** 2
        inv_h = 1.0 / h
        for i in numba.prange(x.size):
            if not active[i]:
                count[i] = 0
                continue
            xi = x[i]
            yi = y[i]
            c = 0
            for kk in range(ccount[i]):
                j = cand[i, kk]
                dx = xi - x[j]
                dy = yi - y[j]
                if PX:  # one image within reach: the skin is at most h, the box at least 6h
                    dx = _wrapped(dx, lx)
                if PY:
                    dy = _wrapped(dy, ly)
                r2 = dx * dx + dy * dy
                if c < k:
                    index[i, c] = j
                    wv[i, c] = r2
                c += r2 < r2max
            count[i] = c
            _kernel_row(KID, i, min(c, k), inv_h, alpha, h, gscale, wv, fv)

    return refresh


@numba.njit(cache=True, nogil=True)
def moved_beyond(x, y, x0, y0, active, active0, lx, ly, px, py, limit):
    """Whether a particle has moved more than ``limit`` since ``x0, y0`` (minimum image), or the active set changed."""
    limit2 = limit * limit
    for i in range(x.size):
        if active[i] != active0[i]:
            return True
        if not active[i]:
            continue
        dx = x[i] - x0[i]
        dy = y[i] - y0[i]
        if px:
            dx = _wrapped(dx, lx)
        if py:
            dy = _wrapped(dy, ly)
        if dx * dx + dy * dy > limit2:
            return True
    return False


class NeighbourSearch:
    """Reusable cell-linked-list search for one scene geometry, with an optional Verlet skin.

    With ``skin > 0`` the search keeps, per particle, the candidates within ``(2 + skin) h``
    (a cell search on cells that large) and each step only re-measures them: the pairs within
    ``2h`` get ``W`` and ``F``. The candidates are searched again when a particle has moved
    more than ``skin h / 2`` since (two particles closing in from outside the skin could
    otherwise meet unseen) or the active set has changed, so every step's list holds exactly
    the pairs a full search would find. :attr:`rebuilds` counts the candidate searches.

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
    skin : float
        Verlet skin in units of ``h``, in ``[0, 1]``; 0 searches the cells every step. A
        periodic axis too short for three cells of ``(2 + skin) h`` searches every step too.

    Examples
    --------
    >>> import numpy as np
    >>> x, y = np.meshgrid(np.arange(10.0), np.arange(10.0))
    >>> x, y = x.ravel(), y.ravel()
    >>> search = NeighbourSearch(0, 1.0, 1 / np.pi, (0, 10, 0, 10), skin=0.3)
    >>> int(search.build(x, y, np.ones(100, bool)).count[55])   # the 8 lattice points closer than 2h to (5, 5)
    8
    >>> x[0] += 0.1; _ = search.build(x, y, np.ones(100, bool)); search.rebuilds   # moved less than 0.15 h
    1
    """

    def __init__(self, kid: int, h: float, alpha: float, box, periodic=(False, False), gscale: float = 1.0,
                 skin: float = 0.0):
        if not (math.isfinite(skin) and 0.0 <= skin <= 1.0):
            raise ValueError(f"skin must lie in [0, 1] (units of h), got {skin!r}")
        self.h, self.alpha, self.gscale = float(h), float(alpha), float(gscale)
        self.periodic = (bool(periodic[0]), bool(periodic[1]))
        self.grid = Grid.for_box(box, h, periodic)
        self.lx, self.ly = box[1] - box[0], box[3] - box[2]
        self._search = _search_pass(kid, *self.periodic)
        self._width = 32
        self._lists: NeighbourList | None = None
        self.skin = float(skin)
        self.rebuilds = 0
        if self.skin > 0:
            self._cgrid = Grid.for_box(box, h * (1.0 + self.skin / SUPPORT), periodic)
            if any(p and n < 3 for p, n in zip(self.periodic, (self._cgrid.nx, self._cgrid.ny))):
                self.skin = 0.0  # the stencil would meet one cell twice: search every step
        if self.skin > 0:
            self._candidates = _search_pass(kid, *self.periodic, False)
            self._refresh = _refresh_pass(kid, *self.periodic)
            self._cwidth = 48
            self._cand: NeighbourList | None = None
            self._ref: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None

    def forget(self) -> None:
        """Drop the kept candidate lists (the particles were moved to other slots): the next build searches."""
        if self.skin > 0:
            self._ref = None

    def _rows(self, nl: NeighbourList | None, n: int, width: int) -> NeighbourList:
        if nl is None or nl.index.shape != (n, width):
            nl = NeighbourList(np.empty((n, width), np.int32), np.empty((n, width)), np.empty((n, width)),
                               np.zeros(n, np.int32))
        return nl

    def _grow(self, need: int, width: int, n: int, what: str) -> int:
        new = max(need + need // 4, 2 * width)
        if new * n > MAX_ENTRIES:
            raise NeighbourOverflow(
                f"particles collapsed: one has {need} {what}, so the lists "
                f"would need {new * n:,} entries (limit {MAX_ENTRIES:,}); "
                "raise pressure stiffness, lower forces or reduce h"
            )
        return new

    def _cells(self, search, g: Grid, radius: float, x, y, active, width_of: str, lists_of: str):
        """One cell search into the rows ``self.<lists_of>``, grown (``self.<width_of>``) until they fit."""
        start, order, cell = bin_particles(x, y, active, g.xmin, g.ymin, g.cx, g.cy, g.nx, g.ny)
        xs, ys = x[order], y[order]
        n = x.size
        while True:
            nl = self._rows(getattr(self, lists_of), n, getattr(self, width_of))
            setattr(self, lists_of, nl)
            search(x, y, xs, ys, self.h, self.alpha, self.gscale, radius, start, order, cell, g.nx, g.ny,
                   self.lx, self.ly, nl.index, nl.w, nl.f, nl.count)
            need = int(nl.count.max()) if n else 0
            if need <= getattr(self, width_of):
                return nl
            setattr(self, width_of, self._grow(need, getattr(self, width_of), n, f"particles within {radius:.3g}"))

    def build(self, x: np.ndarray, y: np.ndarray, active: np.ndarray) -> NeighbourList:
        """Neighbour list of the active particles at positions ``x, y``."""
        if self.skin == 0:
            return self._cells(self._search, self.grid, SUPPORT * self.h, x, y, active, "_width", "_lists")
        ref = self._ref
        if ref is None or ref[0].shape != x.shape or moved_beyond(
                x, y, ref[0], ref[1], active, ref[2], self.lx, self.ly, *self.periodic, 0.5 * self.skin * self.h):
            radius = (SUPPORT + self.skin) * self.h
            self._cells(self._candidates, self._cgrid, radius, x, y, active, "_cwidth", "_cand")
            self._ref = (x.copy(), y.copy(), np.asarray(active, bool).copy())
            self.rebuilds += 1
        cand, n = self._cand, x.size
        while True:
            nl = self._lists = self._rows(self._lists, n, self._width)
            self._refresh(x, y, self.h, self.alpha, self.gscale, self.lx, self.ly, cand.index, cand.count, active,
                          nl.index, nl.w, nl.f, nl.count)
            need = int(nl.count.max()) if n else 0
            if need <= self._width:
                return nl
            self._width = self._grow(need, self._width, n, f"neighbours within {SUPPORT * self.h:.3g}")
