"""Explicit time marching: kick-drift-kick leapfrog, the time-step bound, boundaries.

Leapfrog as in Liu & Liu (2003), written in its kick-drift-kick form::

    v(n+1/2) = v(n) + dt/2 a(n)
    x(n+1)   = x(n) + dt v(n+1/2)
    a(n+1)   = accel(x(n+1), v(n+1/2))
    v(n+1)   = v(n+1/2) + dt/2 a(n+1)

It is second order, time reversible and conserves momentum exactly when the
accelerations are pairwise antisymmetric.
"""

from __future__ import annotations

import math

import numba
import numpy as np


# Each per-particle pass is a loop over a range of particles: serial over all of them, or on several threads
# over contiguous blocks (``*_threads``, for a colony large enough to pay for waking the thread pool; the
# simulation picks by its thread count). The results are the same to the last bit: each particle is
# updated alone, and the reductions (largest, smallest, all finite, a count) do not depend on order.


def in_blocks(serial, threads, blocks: int, *args):
    """``serial(*args)`` where ``blocks`` is 1, else ``threads(*args, blocks)``: a pass and its version in blocks."""
    return threads(*args, blocks) if blocks > 1 else serial(*args)


@numba.njit(cache=True, nogil=True, inline="always")
def _advance(i0, i1, a, b, da, db, active, dt):
    for i in range(i0, i1):
        if active[i]:
            a[i] += dt * da[i]
            b[i] += dt * db[i]


@numba.njit(cache=True, nogil=True, inline="always")
def _block(b, blocks, n):
    """Block ``b`` of ``blocks`` contiguous blocks of ``n`` particles: ``(start, stop)``."""
    size = (n + blocks - 1) // blocks
    return min(n, b * size), min(n, (b + 1) * size)


@numba.njit(cache=True, nogil=True)
def advance(a, b, da, db, active, dt):
    """``a += dt da`` and ``b += dt db`` for the active particles: the kick (``a, b = u, v``, their
    rates the accelerations) and the drift (``a, b = x, y``, their rates the velocities)."""
    _advance(0, a.size, a, b, da, db, active, dt)


@numba.njit(cache=True, nogil=True, parallel=True)
def advance_threads(a, b, da, db, active, dt, blocks):
    """:func:`advance` in ``blocks`` blocks on several threads."""
    for k in numba.prange(blocks):
        i0, i1 = _block(k, blocks, a.size)
        _advance(i0, i1, a, b, da, db, active, dt)


#: ``kick(u, v, ax, ay, active, half_dt)`` and ``drift(x, y, u, v, active, dt)``
kick = drift = advance
kick_threads = drift_threads = advance_threads


@numba.njit(cache=True, nogil=True, inline="always")
def _extremes(i0, i1, x, y, u, v, ax, ay, rho, active):
    vmax = 0.0
    amax = 0.0
    rmax = 0.0
    rmin = np.inf
    finite = True
    for i in range(i0, i1):
        if not active[i]:
            continue
        s = u[i] * u[i] + v[i] * v[i]
        a = ax[i] * ax[i] + ay[i] * ay[i]
        if not (np.isfinite(s) and np.isfinite(a) and np.isfinite(rho[i]) and np.isfinite(x[i])
                and np.isfinite(y[i])):
            finite = False
            continue
        vmax = max(vmax, s)
        amax = max(amax, a)
        rmax = max(rmax, rho[i])
        rmin = min(rmin, rho[i])
    return finite, vmax, amax, rmax, rmin


@numba.njit(cache=True, nogil=True)
def extremes(x, y, u, v, ax, ay, rho, active):
    """Return ``(finite, vmax, amax, rho_max, rho_min)`` over active particles (no fastmath: NaN-safe).

    ``finite`` is False where any active particle's position, velocity, acceleration or density is not.
    """
    finite, vmax, amax, rmax, rmin = _extremes(0, u.size, x, y, u, v, ax, ay, rho, active)
    return finite, math.sqrt(vmax), math.sqrt(amax), rmax, rmin


@numba.njit(cache=True, nogil=True, parallel=True)
def extremes_threads(x, y, u, v, ax, ay, rho, active, blocks):
    """:func:`extremes` in ``blocks`` blocks on several threads."""
    part = np.empty((blocks, 5))
    for b in numba.prange(blocks):
        i0, i1 = _block(b, blocks, u.size)
        f, vm, am, rm, rn = _extremes(i0, i1, x, y, u, v, ax, ay, rho, active)
        part[b, 0], part[b, 1], part[b, 2], part[b, 3], part[b, 4] = f, vm, am, rm, rn
    finite = True
    vmax = 0.0
    amax = 0.0
    rmax = 0.0
    rmin = np.inf
    for b in range(blocks):
        finite = finite and part[b, 0] > 0.0
        vmax = max(vmax, part[b, 1])
        amax = max(amax, part[b, 2])
        rmax = max(rmax, part[b, 3])
        rmin = min(rmin, part[b, 4])
    return finite, math.sqrt(vmax), math.sqrt(amax), rmax, rmin


@numba.njit(cache=True, nogil=True)
def _boundaries(i0, i1, x, y, u, v, active, xmin, xmax, ymin, ymax, bx, by):
    escaped = 0
    lx = xmax - xmin
    ly = ymax - ymin
    for i in range(i0, i1):
        if not active[i]:
            continue
        for axis in range(2):
            kind = bx if axis == 0 else by
            lo = xmin if axis == 0 else ymin
            hi = xmax if axis == 0 else ymax
            length = lx if axis == 0 else ly
            q = x[i] if axis == 0 else y[i]
            w = u[i] if axis == 0 else v[i]
            if lo <= q <= hi:
                continue
            if kind == 0:
                active[i] = False
                u[i] = 0.0
                v[i] = 0.0
                escaped += 1
                break
            elif kind == 1:
                if q < lo:
                    q = 2.0 * lo - q
                else:
                    q = 2.0 * hi - q
                q = min(max(q, lo), hi)  # a jump past both walls lands on one
                w = -w
            else:
                q = lo + (q - lo) % length
            if axis == 0:
                x[i] = q
                u[i] = w
            else:
                y[i] = q
                v[i] = w
    return escaped


@numba.njit(cache=True, nogil=True)
def apply_boundaries(x, y, u, v, active, xmin, xmax, ymin, ymax, bx, by):
    """Boundary kinds per axis: 0 open (leaving freezes the particle), 1 wall (reflect), 2 periodic.

    Returns the number of particles that escaped through open edges in this call.
    """
    return _boundaries(0, x.size, x, y, u, v, active, xmin, xmax, ymin, ymax, bx, by)


@numba.njit(cache=True, nogil=True, parallel=True)
def apply_boundaries_threads(x, y, u, v, active, xmin, xmax, ymin, ymax, bx, by, blocks):
    """:func:`apply_boundaries` in ``blocks`` blocks on several threads."""
    escaped = np.zeros(blocks, np.int64)
    for b in numba.prange(blocks):
        i0, i1 = _block(b, blocks, x.size)
        escaped[b] = _boundaries(i0, i1, x, y, u, v, active, xmin, xmax, ymin, ymax, bx, by)
    return escaped.sum()


def stable_dt(h: float, c_max: float, v_max: float, a_max: float, nu: float, cfl: float) -> float:
    """Largest stable step: ``cfl * min(h/(c+v), sqrt(h/a))`` and ``0.125 h**2 / nu`` (inf if unbounded)."""
    bounds = [math.inf]
    if c_max + v_max > 0:
        bounds.append(cfl * h / (c_max + v_max))
    if a_max > 0:
        bounds.append(cfl * math.sqrt(h / a_max))
    if nu > 0:
        bounds.append(0.125 * h * h / nu)
    return min(bounds)
