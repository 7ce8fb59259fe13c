"""The particles sorted into cells (a counting sort), and their positions gathered in that order for a pair search.

A counting sort, stable: the particles of a cell keep their order in memory, so a colony already
sorted by cell (:class:`~.order.CellOrder`) comes out as it went in. The positions are written in
the sorted order as each particle is placed, not gathered after (one pass over them fewer). It is
serial on several threads too: waking the thread pool for it costs more than the second core saves
(docs/speed.md).

Examples
--------
>>> import numpy as np
>>> x = np.array([0.5, 2.5, 0.6, 1.5]); y = np.array([0.5, 0.5, 0.5, 1.5])
>>> start, order, xs, ys = bin_gather(x, y, np.ones(4, bool), 0.0, 0.0, 1.0, 1.0, 3, 2)
>>> start.tolist(), order.tolist(), xs.tolist()   # cells (0, 0): 0, 2; (2, 0): 1; (1, 1): 3
([0, 2, 2, 3, 3, 4, 4], [0, 2, 1, 3], [0.5, 0.6, 2.5, 1.5])
"""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True, nogil=True, inline="always")
def _cells(x, y, active, xmin, ymin, cx, cy, nx, ny):
    """Each particle's cell (-1 where inactive; clamped into the grid: a particle past an open edge counts
    in the edge cell) and where each cell's particles begin, ``start`` (``ncell + 1``)."""
    n = x.size
    ncell = nx * ny
    cell = np.empty(n, np.int64)
    start = np.zeros(ncell + 1, np.int64)
    for i in range(n):
        if active[i]:
            ix = min(max(int((x[i] - xmin) / cx), 0), nx - 1)
            iy = min(max(int((y[i] - ymin) / cy), 0), ny - 1)
            c = iy * nx + ix
            cell[i] = c
            start[c + 1] += 1
        else:
            cell[i] = -1
    for c in range(ncell):
        start[c + 1] += start[c]
    return cell, start


@numba.njit(cache=True, nogil=True)
def bin_particles(x, y, active, xmin, ymin, cx, cy, nx, ny):
    """Counting sort of the active particles into ``nx * ny`` cells of ``cx`` by ``cy`` from ``(xmin, ymin)``.

    Returns ``(start, order, cell)``: cell ``c`` holds the particles ``order[start[c]:start[c + 1]]``;
    ``cell[i]`` is particle ``i``'s (-1 where inactive).
    """
    cell, start = _cells(x, y, active, xmin, ymin, cx, cy, nx, ny)
    fill = start[:-1].copy()
    order = np.empty(start[-1], np.int64)
    for i in range(x.size):
        c = cell[i]
        if c >= 0:
            order[fill[c]] = i
            fill[c] += 1
    return start, order, cell


@numba.njit(cache=True, nogil=True)
def bin_gather(x, y, active, xmin, ymin, cx, cy, nx, ny):
    """:func:`bin_particles`' sort, returning ``(start, order, xs, ys)``: ``xs, ys`` the positions in that order."""
    cell, start = _cells(x, y, active, xmin, ymin, cx, cy, nx, ny)
    fill = start[:-1].copy()
    total = start[-1]
    order = np.empty(total, np.int64)
    xs = np.empty(total)
    ys = np.empty(total)
    for i in range(x.size):
        c = cell[i]
        if c >= 0:
            s = fill[c]
            order[s] = i
            xs[s] = x[i]
            ys[s] = y[i]
            fill[c] = s + 1
    return start, order, xs, ys
