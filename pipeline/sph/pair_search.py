"""The half-stencil neighbour search into a :class:`PairList` (each pair once) on one thread or several.

The search, its cells and the list's layout are described in :mod:`.pairs`, whose passes walk it.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numba
import numpy as np

from ..errors import NeighbourOverflow
from . import neighbours
from .kernels import SUPPORT, kernel_wf_r2
from .binning import bin_gather
from .neighbours import Grid, moved_beyond, wrap_cell
from .pair_list import PairList, row_colours
from .pair_refresh import refresh_pass


@numba.njit(cache=True, nogil=True, inline="always", fastmath=True)
def _emit(xi, yi, sx, sy, s0, s1, xs, ys, order, r2max, pj, pdx, pdy, pr2, c, cap):
    """Append particle ``i``'s pairs with sorted slots ``s0:s1`` (``r^2`` into ``pr2``); returns the new count.

    Branch-free, as the padded search's scan: every candidate is written to the next free entry
    and the count moves on only for a neighbour, so the next candidate overwrites a miss. From
    entry ``cap`` on nothing is written but the count goes on, so the caller learns the size needed
    (and a row filled on one thread never writes into the next row's entries).
    """
    for s in range(s0, s1):
        dx = xi - xs[s] + sx
        dy = yi - ys[s] + sy
        r2 = dx * dx + dy * dy
        if c < cap:
            pj[c] = order[s]
            pdx[c] = dx
            pdy[c] = dy
            pr2[c] = r2
        c += r2 < r2max
    return c


#: The most cells apart a pair may be along each axis: cells of side ``2h / reach``, ``reach`` 1 or 2.
MAX_REACH = 2
#: The runs of slots a cell's particles scan at most: on a periodic x edge, the cells to the right
#: one by one and those of each row above.
MAX_RUNS = MAX_REACH + MAX_REACH * (2 * MAX_REACH + 1)
#: Cells of side ``h`` (``reach`` 2: a 5 x 5 stencil) where a colony fills its box to at least this many
#: particles a cell, else of side ``2h`` (3 x 3): the finer cells scan a third fewer candidates, but a
#: colony in a box mostly empty (a hand in its image) pays for four times the cells (docs/speed.md).
FINE_FILL = 0.5


@numba.njit(cache=True, nogil=True, inline="always", fastmath=True)
def _cell_row(PX, PY, R, iy, c, cap, xs, ys, r2max, start, order, nx, ny, lx, ly, off, pj, pdx, pdy, pr2):
    """Cell row ``iy``'s pairs from entry ``c`` on (none written from ``cap``); returns the count after it.

    ``PX, PY`` (periodic along x, y) and ``R`` (the reach in cells) are the caller's constants:
    inlined, the edge code of an open axis is gone. The half stencil of a cell ``(ix, iy)``: the rest
    of its own cell and the ``R`` to its right (contiguous in cell order), and the cells ``ix - R ..
    ix + R`` of each of the ``R`` rows above (contiguous each), but where a periodic x edge is within
    reach: then cell by cell, each with the shift of its periodic image."""
    s0 = np.empty(MAX_RUNS, np.int64)
    s1 = np.empty(MAX_RUNS, np.int64)
    shx = np.zeros(MAX_RUNS)
    shy = np.zeros(MAX_RUNS)
    # the rows above (a periodic shift of the whole row: no per-pair wrapping); an open y stops at the top
    above = np.empty(MAX_REACH, np.int64)
    sy = np.zeros(MAX_REACH)
    rows_up = 0
    for d in range(1, R + 1):
        jy = iy + d
        shift = 0.0
        if PY:
            jy, shift = wrap_cell(jy, ny, ly)
        elif jy >= ny:
            break
        above[rows_up] = jy * nx
        sy[rows_up] = shift
        rows_up += 1
    base = iy * nx
    for ix in range(nx):
        cell = base + ix
        if start[cell] == start[cell + 1]:  # empty (most cells of a box round a hand)
            continue
        runs = 0
        if PX and ix + R >= nx:  # the cells to the right wrap: its own cell alone, then each of them
            own_end = start[cell + 1]
            for d in range(1, R + 1):
                jx, sx = wrap_cell(ix + d, nx, lx)
                s0[runs], s1[runs], shx[runs], shy[runs] = start[base + jx], start[base + jx + 1], sx, 0.0
                runs += 1
        else:  # its own cell and the ones to the right are contiguous (fewer at an open edge)
            own_end = start[base + min(ix + R, nx - 1) + 1]
        for q in range(rows_up):
            row = above[q]
            if PX and (ix < R or ix + R >= nx):  # the row above wraps: its cells one by one
                for d in range(-R, R + 1):
                    jx, sx = wrap_cell(ix + d, nx, lx)
                    s0[runs], s1[runs], shx[runs], shy[runs] = start[row + jx], start[row + jx + 1], sx, sy[q]
                    runs += 1
            else:
                s0[runs], s1[runs] = start[row + max(ix - R, 0)], start[row + min(ix + R, nx - 1) + 1]
                shx[runs], shy[runs] = 0.0, sy[q]
                runs += 1
        for p in range(start[cell], start[cell + 1]):
            off[p] = c
            xi = xs[p]
            yi = ys[p]
            # the particles after p in its own cell (and the cells to the right), then the other runs
            c = _emit(xi, yi, 0.0, 0.0, p + 1, own_end, xs, ys, order, r2max, pj, pdx, pdy, pr2, c, cap)
            for r in range(runs):
                c = _emit(xi, yi, shx[r], shy[r], s0[r], s1[r], xs, ys, order, r2max, pj, pdx, pdy, pr2, c, cap)
    return c


@numba.njit(cache=True, nogil=True, fastmath=True)
def _fill_row(PX, PY, R, iy, b0, b1, xs, ys, h, start, order, nx, ny, lx, ly, off, pj, pdx, pdy, pw):
    """Cell row ``iy`` into entries ``b0:b1``, spare entries too; returns its count of pairs.

    A compiled function of its own, called from the prange (inlined into it, the scan
    compiles to slower code; docs/speed.md). The kernels are taken after every row, in a loop of
    their own over the whole list (docs/speed.md: the faster of the two)."""
    r2max = (SUPPORT * h) ** 2
    c = _cell_row(PX, PY, R, iy, b0, b1, xs, ys, r2max, start, order, nx, ny, lx, ly, off, pj, pdx, pdy, pw)
    if c > b1:
        return c - b0
    # the entries left: pairs of the row's last particle with itself, beyond the support (W = F = 0)
    last = order[max(start[(iy + 1) * nx] - 1, 0)]
    for k in range(c, b1):
        pj[k] = last
        pw[k] = 4.0 * r2max
        pdx[k] = 0.0
        pdy[k] = 0.0
    return c - b0


@lru_cache(maxsize=None)
def _pair_search_pass(kid: int, px: bool, py: bool, threads: bool = False, kernel: bool = True, reach: int = 2):
    """Compile the half-stencil pair search for one kernel and periodicity (constants).

    With ``threads`` the cell rows are searched in parallel, each into its own entries
    ``base[iy]:base[iy + 1]`` (its count in ``need[iy]``; it returns False where a row did not fit).
    Without ``kernel`` the pass keeps candidates: the pairs within ``2h`` for the ``h`` it is given
    (a Verlet list's ``(2 + skin) h`` passed as that ``h``), with no kernel values (``w`` is scratch).
    """
    KID, PX, PY, KERNEL, R = kid, px, py, kernel, reach

    # the passes capture only constants (numba's cache keys a closure by what it captures; a captured
    # compiled function would make that key new in every process)
    if not threads:
        @numba.njit(cache=True, nogil=True, fastmath=True)
        def search(xs, ys, h, alpha, gscale, start, order, nx, ny, lx, ly, off, pj, pdx, pdy, pw, pf):
            r2max = (SUPPORT * h) ** 2
            c = 0
            for iy in range(ny):
                c = _cell_row(PX, PY, R, iy, c, pj.size, xs, ys, r2max, start, order, nx, ny, lx, ly, off, pj, pdx,
                              pdy, pw)
            off[order.size] = c
            if KERNEL:  # the kernel of each pair once, over the list (a loop without branches: vectorised)
                inv_h = 1.0 / h
                for k in range(min(c, pj.size)):
                    w, f = kernel_wf_r2(KID, pw[k], inv_h, alpha, h, gscale)
                    pw[k] = w
                    pf[k] = f
            return c

        return search

    @numba.njit(cache=True, nogil=True, fastmath=True, parallel=True)
    def search_threads(xs, ys, h, alpha, gscale, start, order, nx, ny, lx, ly, off, pj, pdx, pdy, pw, pf, base, need):
        for iy in numba.prange(ny):  # each cell row into its own entries base[iy]:base[iy + 1]
            need[iy] = _fill_row(PX, PY, R, iy, base[iy], base[iy + 1], xs, ys, h, start, order, nx, ny, lx, ly, off,
                                 pj, pdx, pdy, pw)
        off[order.size] = base[ny]
        for iy in range(ny):
            if need[iy] > base[iy + 1] - base[iy]:
                return False
        if KERNEL:
            inv_h = 1.0 / h
            for k in numba.prange(base[ny]):  # the kernel of each entry once
                w, f = kernel_wf_r2(KID, pw[k], inv_h, alpha, h, gscale)
                pw[k] = w
                pf[k] = f
        return True

    return search_threads


class PairSearch:
    """Reusable half-stencil search for one scene geometry: :meth:`build` returns a :class:`PairList`.

    Parameters are those of :class:`~pipeline.sph.neighbours.NeighbourSearch`, and ``reach``: cells of
    side ``2h`` (1: half a 3 x 3 stencil) or ``h`` (2: half a 5 x 5 one), by default 2 where
    ``particles`` (the colony's size, if given) fill the box to :data:`FINE_FILL` a cell of side ``h``.
    The list grows (and is kept) when a step has more pairs than it holds. On several numba threads the cell rows are
    searched in parallel (the same list). With ``skin > 0`` the pairs within ``(2 + skin) h`` are
    kept as candidates and searched again only when a particle has moved ``skin h / 2`` (or the
    active set changed); each build in between refreshes the list from them (:mod:`.pair_refresh`).

    Examples
    --------
    >>> import numpy as np
    >>> x, y = np.meshgrid(np.arange(10.0), np.arange(10.0))
    >>> pairs = PairSearch(0, 1.0, 1 / np.pi, (0, 10, 0, 10)).build(x.ravel(), y.ravel(), np.ones(100, bool))
    >>> pairs.n   # closer than 2h: 90 pairs across, 90 up and 2 x 81 diagonal, each once
    342
    >>> pairs.mean   # neighbours a particle, as NeighbourList.mean counts them
    6.84
    >>> kept = PairSearch(0, 1.0, 1 / np.pi, (0, 10, 0, 10), skin=0.5)
    >>> kept.build(x.ravel(), y.ravel(), np.ones(100, bool)).n, kept.rebuilds
    (342, 1)
    >>> kept.build(x.ravel() + 0.125, y.ravel(), np.ones(100, bool)).n, kept.rebuilds  # moved under 0.25 h
    (342, 1)
    """

    def __init__(self, kid: int, h: float, alpha: float, box, periodic=(False, False), gscale: float = 1.0,
                 skin: float = 0.0, particles: int | None = None, reach: int | None = None):
        if not (math.isfinite(skin) and 0.0 <= skin <= 1.0):
            raise ValueError(f"skin must lie in [0, 1] (units of h), got {skin!r}")
        self.h, self.alpha, self.gscale = float(h), float(alpha), float(gscale)
        self.periodic = (bool(periodic[0]), bool(periodic[1]))
        self.lx, self.ly = box[1] - box[0], box[3] - box[2]
        self.skin = float(skin)
        self.rebuilds = 0
        if reach is None:  # by how full the box is of particles, in cells of side h
            fine = Grid.for_box(box, h / 2, periodic)
            reach = 2 if particles is None or particles >= FINE_FILL * fine.nx * fine.ny else 1
        if reach not in (1, 2):
            raise ValueError(f"reach must be 1 or 2 (cells of side 2h or h), got {reach!r}")
        #: a pair is at most this many cells apart: cells of side 2h / reach, or (2 + skin) h / reach
        self.reach = reach
        wide = 2 * reach + 1  # the stencil's width: a periodic axis needs as many cells, or meets one twice
        if self.skin > 0:
            cgrid = Grid.for_box(box, h * (1.0 + self.skin / SUPPORT) / reach, periodic)
            if any(p and n < wide for p, n in zip(self.periodic, (cgrid.nx, cgrid.ny))):
                self.skin = 0.0  # search every step
        #: the cells searched
        self.grid = cgrid if self.skin > 0 else Grid.for_box(box, h / reach, periodic)
        short = [n for p, n in zip(self.periodic, (self.grid.nx, self.grid.ny)) if p and n < wide]
        if short:
            raise ValueError(f"a periodic axis of {min(short)} cells of side {2 / reach:g}h is too short for the pair "
                             f"search (it needs {wide})")
        self._reach = self.h * (1.0 + self.skin / SUPPORT)  # the h whose support is the search radius
        kernel = self.skin == 0
        self._searches = (_pair_search_pass(kid, *self.periodic, False, kernel, reach),
                          _pair_search_pass(kid, *self.periodic, True, kernel, reach))
        self.crow, self.coff = row_colours(self.grid.ny, self.periodic[1], reach)
        self._bands = np.arange(self.grid.ny + 1) * self.grid.nx
        self._need: np.ndarray | None = None  # each cell row's pairs at the last search on several threads
        self._capacity = 0
        self._arrays: tuple[np.ndarray, ...] | None = None
        if self.skin > 0:
            self._refresh = (refresh_pass(kid, *self.periodic), refresh_pass(kid, *self.periodic, True))
            self._cand: PairList | None = None  # the kept candidates
            self._ref: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None  # where the particles were then
            self._out: tuple[np.ndarray, ...] | None = None

    def forget(self) -> None:
        """Drop the kept candidates: the next build searches."""
        if self.skin > 0:
            self._ref = None

    def renumber(self, perm: np.ndarray) -> None:
        """The particles were moved in memory, slot ``k`` now holding the one of old slot ``perm[k]``: the
        kept candidates and the positions they were found at follow them (no new search)."""
        if self.skin == 0 or self._ref is None:
            return
        new = np.empty_like(perm)
        new[perm] = np.arange(perm.size)
        c = self._cand
        used = int(c.off[-1])
        c.j[:used] = new[c.j[:used]]  # spare entries too: a cell row's last particle with itself
        self._cand = PairList(new[c.rows], c.off, c.end, c.j, c.w, c.f, c.dx, c.dy, c.n, c.particles, c.band,
                              c.crow, c.coff)
        self._ref = tuple(a[perm] for a in self._ref)

    def _lists(self, cap: int, spare: int = 0) -> tuple[np.ndarray, ...]:
        """Entry arrays for ``cap`` entries (``spare`` more where they must grow)."""
        if self._arrays is None or self._arrays[0].size < cap:
            if 2 * cap > neighbours.MAX_ENTRIES:  # the padded rows' limit, counted as both particles' entries
                raise NeighbourOverflow(
                    f"particles collapsed: {cap:,} pairs within {SUPPORT * self._reach:.3g} would need "
                    f"{2 * cap:,} entries (limit {neighbours.MAX_ENTRIES:,}); raise pressure stiffness, lower forces "
                    "or reduce h")
            cap += spare
            self._arrays = (np.empty(cap, np.int32), np.empty(cap), np.empty(cap), np.empty(cap), np.empty(cap))
        return self._arrays

    def build(self, x: np.ndarray, y: np.ndarray, active: np.ndarray) -> PairList:
        """The pairs of active particles at positions ``x, y`` closer than ``2h``."""
        if self.skin == 0:
            return self._search(x, y, active)
        ref = self._ref
        if ref is None or ref[0].shape != x.shape or moved_beyond(
                x, y, ref[0], ref[1], active, ref[2], self.lx, self.ly, *self.periodic, 0.5 * self.skin * self.h):
            self._cand = self._search(x, y, active)
            self._ref = (x.copy(), y.copy(), np.asarray(active, bool).copy())
            self.rebuilds += 1
        return self._refreshed(x, y)

    def _search(self, x: np.ndarray, y: np.ndarray, active: np.ndarray) -> PairList:
        """The pairs within the search radius: ``2h`` with their kernels, or the candidates (no kernels)."""
        g = self.grid
        start, order, xs, ys = bin_gather(x, y, active, g.xmin, g.ymin, g.cx, g.cy, g.nx, g.ny)
        n = x.size
        off = np.empty(order.size + 1, np.int64)
        band = start[self._bands]
        grid_args = (xs, ys, self._reach, self.alpha, self.gscale, start, order, g.nx, g.ny, self.lx, self.ly, off)
        end = off[1:]
        if numba.get_num_threads() > 1:
            found, base = self._build_rows(grid_args, band)
            if self.skin > 0:  # the candidates of a cell row end before its spare entries
                end = off[1:].copy()
                last = band[1:] - 1
                full = np.diff(band) > 0
                end[last[full]] = base[:-1][full] + self._need[full]
        else:
            cap = self._capacity or max(16 * n, 64)
            while True:
                pj, pw, pf, pdx, pdy = self._lists(cap)
                found = self._searches[0](*grid_args, pj, pdx, pdy, pw, pf)
                if found <= pj.size:
                    break
                cap = found + found // 4
            self._capacity = cap
        pj, pw, pf, pdx, pdy = self._arrays
        return PairList(order, off, end, pj, pw, pf, pdx, pdy, found, n, band, self.crow, self.coff)

    def _refreshed(self, x: np.ndarray, y: np.ndarray) -> PairList:
        """The pairs within ``2h`` now, from the kept candidates, in entries as many as theirs."""
        cand = self._cand
        size = cand.j.size
        if self._out is None or self._out[0].size != size:
            self._out = (np.empty(size, np.int32), np.empty(size), np.empty(size), np.empty(size), np.empty(size))
        pj, pw, pf, pdx, pdy = self._out
        off = np.empty(cand.rows.size + 1, np.int64)
        end = np.empty(cand.rows.size, np.int64)
        threads = numba.get_num_threads() > 1
        found = self._refresh[threads](x, y, self.h, self.alpha, self.gscale, self.lx, self.ly, cand.rows,
                                       cand.off, cand.end, cand.j, cand.band, off, end, pj, pdx, pdy, pw, pf)
        return PairList(cand.rows, off, end, pj, pw, pf, pdx, pdy, int(found), x.size, cand.band, self.crow,
                        self.coff)

    def _build_rows(self, grid_args, band: np.ndarray) -> tuple[int, np.ndarray]:
        """The search on several threads, each cell row into entries sized by its last count.

        Returns the pairs found and where each cell row's entries begin."""
        ny = self.grid.ny
        inrow = np.diff(band)
        need = np.empty(ny, np.int64)
        want = 16 * inrow if self._need is None else self._need
        for _ in range(2):  # the second time with every row's count known
            size = np.where(inrow > 0, want + want // 32 + 16, 0)
            base = np.zeros(ny + 1, np.int64)
            np.cumsum(size, out=base[1:])
            pj, pw, pf, pdx, pdy = self._lists(int(base[-1]), int(base[-1]) // 4)
            if self._searches[1](*grid_args, pj, pdx, pdy, pw, pf, base, need):
                break
            want = need.copy()
        self._need = need
        return int(need.sum()), base
