"""Neighbour search into a pair list, each pair once (``i, j`` or ``j, i``, never both), and the passes over it.

The padded :class:`~pipeline.sph.neighbours.NeighbourList` lists every pair twice, once in each
particle's row, so every pass evaluates each pair twice. Every pair term of the scheme is symmetric
(a kernel sum) or antisymmetric (a force, by Newton's third law): the share of a pair computed once
can be added to both particles. This search emits each pair once, with the kernel value ``W_ij``,
``F_ij = W'(r_ij)/r_ij`` and the separation ``x_ij = x_i - x_j`` (minimum image), and the passes at the
end of this module walk it (the same equations as :mod:`.equations`' passes over padded rows, built
from the same inline shares).

The cells are those of the padded search (side >= 2h, a counting sort). A particle scans half the
3 x 3 stencil: the rest of its own cell and the cell to its right (one contiguous run of slots in cell
order), and the three cells of the row above (another run). Each of the other four neighbouring cells
sees this cell in its own half, so each pair of cells, and each pair of particles, is met once. A
periodic axis has at least three cells (a :class:`~pipeline.sph.scene.Scene` asks for 6h), as for
the full stencil: with two, one cell would be met twice.

Pairs are emitted cell by cell, in the cells' memory order, so a pass walking the list touches the
particles of a few neighbouring cells at a time. Adding into particle ``j`` as well as ``i`` means
the passes write to two particles a pair: that serialises them (two pairs may share a particle), so
these passes run on one thread; the padded list stays the layout of a step on several threads.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numba
import numpy as np

from ..errors import NeighbourOverflow
from . import equations as eq
from . import neighbours
from .kernels import SUPPORT, kernel_wf_r2
from .neighbours import Grid, bin_particles, wrap_cell


@dataclass
class PairList:
    """Each neighbouring pair once, in rows: a half neighbour list in compressed-row form.

    Row ``r`` is particle ``rows[r]`` (the active particles in cell order); its pairs are the entries
    ``off[r]:off[r + 1]``, each with the other particle ``j``, ``w = W_ij``, ``f = F_ij = W'(r_ij)/r_ij``
    and ``dx, dy = x_i - x_j`` (the minimum image on a periodic axis), so ``grad_i W_ij = F_ij (dx, dy)``.
    A pair sits in the row of the particle met first in cell order (but across a periodic edge,
    where the cell to the right or above is the first of its row or column). ``n`` is the number
    of pairs, ``particles`` the number of particles (active or not) the list is of.
    """

    rows: np.ndarray  # (active,) int64
    off: np.ndarray  # (active + 1,) int64
    j: np.ndarray  # (capacity,) int32
    w: np.ndarray  # (capacity,) float64
    f: np.ndarray  # (capacity,) float64
    dx: np.ndarray  # (capacity,) float64
    dy: np.ndarray  # (capacity,) float64
    n: int
    particles: int

    @property
    def mean(self) -> float:
        """Mean number of neighbours per particle (self excluded), as :attr:`NeighbourList.mean`."""
        return 2.0 * self.n / self.particles if self.particles else 0.0

    def pairs(self) -> tuple[np.ndarray, np.ndarray]:
        """The pairs as two index arrays ``(i, j)`` (for tests and inspection)."""
        counts = np.diff(self.off)
        return np.repeat(self.rows, counts).astype(np.int64), self.j[:self.n].astype(np.int64)


@numba.njit(cache=True, nogil=True, inline="always", fastmath=True)
def _emit(xi, yi, sx, sy, s0, s1, xs, ys, order, r2max, pj, pdx, pdy, pr2, c):
    """Append particle ``i``'s pairs with sorted slots ``s0:s1`` (``r^2`` into ``pr2``); returns the new count.

    Branch-free, as the padded search's scan: every candidate is written to the next free entry
    and the count moves on only for a neighbour, so the next candidate overwrites a miss. Past the
    capacity nothing is written but the count goes on, so the caller learns the size needed.
    """
    cap = pj.size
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


@lru_cache(maxsize=None)
def _pair_search_pass(kid: int, px: bool, py: bool):
    """Compile the half-stencil pair search for one kernel and periodicity (constants)."""
    KID, PX, PY = kid, px, py

    @numba.njit(cache=True, nogil=True, fastmath=True)
    def search(xs, ys, h, alpha, gscale, start, order, nx, ny, lx, ly, off, pj, pdx, pdy, pw, pf):
        r2max = (SUPPORT * h) ** 2
        c = 0
        # a cell's other cells as runs of slots, each with the shift of a periodic image
        s0 = np.empty(4, np.int64)
        s1 = np.empty(4, np.int64)
        shx = np.zeros(4)
        shy = np.zeros(4)
        for iy in range(ny):
            jy = iy + 1  # the row above (periodic shift of the whole row: no per-pair wrapping)
            sy = 0.0
            up = True
            if PY:
                jy, sy = wrap_cell(jy, ny, ly)
            elif jy >= ny:
                up = False
            row = jy * nx
            for ix in range(nx):
                cell = iy * nx + ix
                if start[cell] == start[cell + 1]:  # empty (most cells of a box round a hand)
                    continue
                runs = 0
                if PX and ix == nx - 1:  # the cell to the right is the first of the row, a box away
                    jx, sx = wrap_cell(ix + 1, nx, lx)
                    s0[0], s1[0], shx[0], shy[0] = start[iy * nx + jx], start[iy * nx + jx + 1], sx, 0.0
                    runs = 1
                    own_end = start[cell + 1]
                else:  # its own cell and the one to the right are contiguous (none at an open edge)
                    own_end = start[iy * nx + min(ix + 1, nx - 1) + 1]
                if up:
                    if PX and (ix == 0 or ix == nx - 1):  # the row above wraps: its three cells one by one
                        for d in range(-1, 2):
                            jx, sx = wrap_cell(ix + d, nx, lx)
                            s0[runs], s1[runs], shx[runs], shy[runs] = start[row + jx], start[row + jx + 1], sx, sy
                            runs += 1
                    else:
                        s0[runs], s1[runs] = start[row + max(ix - 1, 0)], start[row + min(ix + 1, nx - 1) + 1]
                        shx[runs], shy[runs] = 0.0, sy
                        runs += 1
                for p in range(start[cell], start[cell + 1]):
                    off[p] = c
                    xi = xs[p]
                    yi = ys[p]
                    # the particles after p in its own cell (and the cell to the right), then the other runs
                    c = _emit(xi, yi, 0.0, 0.0, p + 1, own_end, xs, ys, order, r2max, pj, pdx, pdy, pw, c)
                    for q in range(runs):
                        c = _emit(xi, yi, shx[q], shy[q], s0[q], s1[q], xs, ys, order, r2max, pj, pdx, pdy, pw, c)
        off[order.size] = c
        # the kernel of each pair once, over the list (a loop without branches: vectorised)
        inv_h = 1.0 / h
        for k in range(min(c, pj.size)):
            w, f = kernel_wf_r2(KID, pw[k], inv_h, alpha, h, gscale)
            pw[k] = w
            pf[k] = f
        return c

    return search


class PairSearch:
    """Reusable half-stencil search for one scene geometry: :meth:`build` returns a :class:`PairList`.

    Parameters are those of :class:`~pipeline.sph.neighbours.NeighbourSearch` without a skin. The
    list grows (and is kept) when a step has more pairs than it holds.

    Examples
    --------
    >>> import numpy as np
    >>> x, y = np.meshgrid(np.arange(10.0), np.arange(10.0))
    >>> pairs = PairSearch(0, 1.0, 1 / np.pi, (0, 10, 0, 10)).build(x.ravel(), y.ravel(), np.ones(100, bool))
    >>> pairs.n   # closer than 2h: 90 pairs across, 90 up and 2 x 81 diagonal, each once
    342
    >>> pairs.mean   # neighbours a particle, as NeighbourList.mean counts them
    6.84
    """

    def __init__(self, kid: int, h: float, alpha: float, box, periodic=(False, False), gscale: float = 1.0):
        self.h, self.alpha, self.gscale = float(h), float(alpha), float(gscale)
        self.periodic = (bool(periodic[0]), bool(periodic[1]))
        self.grid = Grid.for_box(box, h, periodic)
        self.lx, self.ly = box[1] - box[0], box[3] - box[2]
        self._search = _pair_search_pass(kid, *self.periodic)
        self._capacity = 0
        self._arrays: tuple[np.ndarray, ...] | None = None

    def build(self, x: np.ndarray, y: np.ndarray, active: np.ndarray) -> PairList:
        """The pairs of active particles at positions ``x, y`` closer than ``2h``."""
        g = self.grid
        start, order, _ = bin_particles(x, y, active, g.xmin, g.ymin, g.cx, g.cy, g.nx, g.ny)
        xs, ys = x[order], y[order]
        n = x.size
        cap = self._capacity or max(16 * n, 64)
        off = np.empty(order.size + 1, np.int64)
        while True:
            if self._arrays is None or self._arrays[0].size != cap:
                self._arrays = (np.empty(cap, np.int32), np.empty(cap), np.empty(cap), np.empty(cap), np.empty(cap))
            pj, pw, pf, pdx, pdy = self._arrays
            found = self._search(xs, ys, self.h, self.alpha, self.gscale, start, order, g.nx, g.ny, self.lx, self.ly,
                                 off, pj, pdx, pdy, pw, pf)
            if found <= cap:
                self._capacity = cap
                return PairList(order, off, pj, pw, pf, pdx, pdy, int(found), n)
            cap = found + found // 4
            if 2 * cap > neighbours.MAX_ENTRIES:  # the padded rows' limit, counted as both particles' entries
                raise NeighbourOverflow(
                    f"particles collapsed: {found:,} pairs within {SUPPORT * self.h:.3g} would need "
                    f"{2 * cap:,} entries (limit {neighbours.MAX_ENTRIES:,}); raise pressure stiffness, lower forces "
                    "or reduce h")


# --------------------------------------------------------------------------- the passes over a pair list
# Serial: two pairs may share a particle, and each pair adds into both of its particles.


@numba.njit(cache=True, nogil=True, fastmath=True)
def pair_density(m, w0, rows, off, pj, w, rho):
    """Eq. 4 over a pair list: each pair's ``W_ij`` once, ``m_j W_ij`` added to ``rho_i``, ``m_i W_ij`` to ``rho_j``."""
    for i in range(m.size):
        rho[i] = m[i] * w0
    for r in range(rows.size):
        i = rows[r]
        mi = m[i]
        s = 0.0
        for k in range(off[r], off[r + 1]):
            j = pj[k]
            s += m[j] * w[k]
            rho[j] += mi * w[k]
        rho[i] += s


def density(m: np.ndarray, w0: float, pl: PairList, rho: np.ndarray) -> None:
    """Eq. 4 (in place) over ``pl``: :func:`pair_density`."""
    pair_density(m, w0, pl.rows, pl.off, pl.j, pl.w, rho)


@numba.njit(cache=True, nogil=True, fastmath=True)
def _pair_strain_kernel(u, v, vol, rows, off, pj, f, pdx, pdy, exx, exy, eyy):
    """Eq. 8 over a pair list: a pair's share ``s`` enters ``eps_i`` as ``V_j s`` and ``eps_j`` as ``V_i s``.

    Swapping ``i`` and ``j`` flips both ``v_ji`` and ``x_ij``, so the product ``v_ji grad W`` in each
    component is the same for the two particles but for the neighbour's volume.
    """
    exx[:] = 0.0
    exy[:] = 0.0
    eyy[:] = 0.0
    for r in range(rows.size):
        i = rows[r]
        ui = u[i]
        vi = v[i]
        voli = vol[i]
        axx = 0.0
        axy = 0.0
        ayy = 0.0
        for k in range(off[r], off[r + 1]):
            j = pj[k]
            gx = f[k] * pdx[k]
            gy = f[k] * pdy[k]
            uji = u[j] - ui
            vji = v[j] - vi
            sxx = 2.0 * uji * gx - vji * gy
            sxy = vji * gx + uji * gy
            syy = 2.0 * vji * gy - uji * gx
            axx += vol[j] * sxx
            axy += vol[j] * sxy
            ayy += vol[j] * syy
            exx[j] += voli * sxx
            exy[j] += voli * sxy
            eyy[j] += voli * syy
        exx[i] += axx
        exy[i] += axy
        eyy[i] += ayy
    for i in range(u.size):  # after every pair: across a periodic edge a row's j may come before it
        exx[i] *= 2.0 / 3.0
        eyy[i] *= 2.0 / 3.0


def strain_rate(u, v, m, rho, pl: PairList, exx, exy, eyy) -> None:
    """Eq. 8 (in place) over ``pl``, as :func:`~pipeline.sph.equations.strain_rate` (volumes divided once)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        vol = m / rho
    _pair_strain_kernel(u, v, vol, pl.rows, pl.off, pl.j, pl.f, pl.dx, pl.dy, exx, exy, eyy)


@numba.njit(cache=True, nogil=True)
def pair_wall_velocity(u, v, mobile, rows, off, pj, w, ug, vg):
    """:func:`~pipeline.sph.equations.wall_velocity` over a pair list.

    A pair of a mobile and a kinematic particle adds the mobile one's velocity to the kinematic
    one's Shepard average; the other pairs add nothing.
    """
    sw = np.zeros(u.size)
    su = np.zeros(u.size)
    sv = np.zeros(u.size)
    for r in range(rows.size):
        for k in range(off[r], off[r + 1]):
            i = rows[r]
            j = pj[k]
            if mobile[i] == mobile[j]:
                continue
            if mobile[i]:  # i is the kinematic one
                i, j = j, i
            sw[i] += w[k]
            su[i] += w[k] * u[j]
            sv[i] += w[k] * v[j]
    for i in range(u.size):
        if mobile[i] or not sw[i] > 0.0:
            ug[i] = u[i]
            vg[i] = v[i]
        else:
            ug[i] = 2.0 * u[i] - su[i] / sw[i]
            vg[i] = 2.0 * v[i] - sv[i] / sw[i]


def no_slip_velocity(u, v, mobile, pl: PairList, ug, vg) -> None:
    """:func:`~pipeline.sph.equations.wall_velocity` (in place) over ``pl``."""
    pair_wall_velocity(u, v, mobile, pl.rows, pl.off, pl.j, pl.w, ug, vg)


@lru_cache(maxsize=None)
def pair_force_pass(terms: tuple[str, ...]):
    """Compile Eq. 6 with only the pair shares of ``terms``, over a :class:`PairList`.

    Each pair's :func:`~pipeline.sph.equations.pair_accel` ``b_ij`` once: ``m_j b_ij`` added to
    ``i``, ``-m_i b_ij`` to ``j``. Returns ``forces(kin, fields, params, pairs, ax, ay)`` with
    ``kin = (u, v, m, rho)``, ``fields`` as :func:`~pipeline.sph.equations.force_pass`'s,
    ``params = (mu, h, alpha_pi, beta_pi, r0, core)`` and ``pairs = (rows, off, j, f, dx, dy)`` of a
    :class:`PairList` (the separations are the list's); it overwrites ``ax, ay``. The repulsive
    core's push (:func:`~pipeline.sph.equations.repulsive_core`, weighed by the pair's reduced mass)
    is added to ``i`` and, times ``m_i / m_j``, taken from ``j``.
    """
    P, AV, VS, RC = eq.pair_flags(terms)

    @numba.njit(cache=True, nogil=True, fastmath=True)
    def forces(kin, fields, params, pairs, ax, ay):
        u, v, m, rho = kin
        p, c, exx, exy, eyy = fields
        mu, h, alpha, beta, r0, core = params
        rows, off, pj, f, pdx, pdy = pairs
        inv_rho = 1.0 / rho
        ax[:] = 0.0
        ay[:] = 0.0
        for r in range(rows.size):
            i = rows[r]
            mi = m[i]
            axi = 0.0
            ayi = 0.0
            for k in range(off[r], off[r + 1]):
                j = pj[k]
                bx, by = eq.pair_accel(P, AV, VS, i, j, pdx[k], pdy[k], f[k], u, v, rho, inv_rho, p, c,
                                       exx, exy, eyy, mu, h, alpha, beta)
                axi += m[j] * bx
                ayi += m[j] * by
                ax[j] -= mi * bx
                ay[j] -= mi * by
                if RC:  # weighed by the pair's reduced mass, as in the padded pass
                    s = eq.repulsive_core(pdx[k] * pdx[k] + pdy[k] * pdy[k], r0, core) * 2.0 / (mi + m[j])
                    axi += m[j] * s * pdx[k]
                    ayi += m[j] * s * pdy[k]
                    ax[j] -= mi * s * pdx[k]
                    ay[j] -= mi * s * pdy[k]
            ax[i] += axi
            ay[i] += ayi

    return forces
