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


# The per-particle passes are serial: a few operations a particle cost less than waking the thread pool
# (docs/speed.md measures them in blocks on two threads).


@numba.njit(cache=True, nogil=True)
def advance(a, b, da, db, active, dt):
    """``a += dt da`` and ``b += dt db`` for the active particles: the kick (``a, b = u, v``, their
    rates the accelerations) and the drift (``a, b = x, y``, their rates the velocities)."""
    for i in range(a.size):
        if active[i]:
            a[i] += dt * da[i]
            b[i] += dt * db[i]


#: ``kick(u, v, ax, ay, active, half_dt)`` and ``drift(x, y, u, v, active, dt)``
kick = drift = advance


@numba.njit(cache=True, nogil=True)
def extremes(x, y, u, v, ax, ay, rho, active):
    """Return ``(finite, vmax, amax, rho_max, rho_min)`` over active particles (no fastmath: NaN-safe).

    ``finite`` is False where any active particle's position, velocity, acceleration or density is not.
    """
    vmax = 0.0
    amax = 0.0
    rmax = 0.0
    rmin = np.inf
    finite = True
    for i in range(u.size):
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
    return finite, math.sqrt(vmax), math.sqrt(amax), rmax, rmin


@numba.njit(cache=True, nogil=True)
def apply_boundaries(x, y, u, v, active, xmin, xmax, ymin, ymax, bx, by):
    """Boundary kinds per axis: 0 open (leaving freezes the particle), 1 wall (reflect), 2 periodic.

    Returns the number of particles that escaped through open edges in this call.
    """
    escaped = 0
    lx = xmax - xmin
    ly = ymax - ymin
    for i in range(x.size):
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
