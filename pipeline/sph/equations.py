"""The paper's equations (Eqs. 4-10) as small compiled passes over a neighbour list.

Each physical term is one small inline function; :func:`force_pass` composes
only the terms a scene switches on into one numba loop. The switches are
closure constants, so numba removes the code of a term that is off: no
per-pair branch is left for it (``tests/test_sph_physics.py`` checks that an
off term changes nothing, ``benchmarks/bench_sph.py`` that it costs nothing).
Which pass each term runs, and what it asks of the time step, is declared
once in :mod:`.terms`.

The passes here walk the padded rows of a :class:`~pipeline.sph.neighbours.NeighbourList`
(each pair seen from both sides, parallel over particles); :mod:`.pairs` has the same
passes over a pair list (each pair once, its share added to both particles, on one
thread), built from the same inline shares (:func:`pair_accel`).

Notation: ``x_ij = x_i - x_j``, ``v_ij = v_i - v_j``, ``grad_i W_ij = F_ij x_ij``
with ``F = W'(r)/r`` from the neighbour list.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numba
import numpy as np

# --------------------------------------------------------------------------- density and state


@numba.njit(cache=True, nogil=True, parallel=True, fastmath=True)
def summation_density(m, w0, index, w, count, rho):
    """Eq. 4: ``rho_i = m_i W(0) + sum_j m_j W_ij`` (self term included)."""
    for i in numba.prange(m.size):
        s = m[i] * w0
        for k in range(count[i]):
            s += m[index[i, k]] * w[i, k]
        rho[i] = s


# The per-particle passes below are serial: each is a few operations a particle, so waking the
# thread pool (50-100 us with a passive wait, on every call) costs more than it saves below ~10^5
# particles. Only the passes over neighbour lists run in parallel.


@numba.njit(cache=True, nogil=True, inline="always")
def power(r, gamma):
    """``r ** gamma``, by repeated squaring when ``gamma`` is a whole number up to 16 (Tait's 7), else ``pow``."""
    if gamma == math.floor(gamma) and 0.0 <= gamma <= 16.0:
        n = int(gamma)
        out = 1.0
        base = r
        while n > 0:
            if n & 1:
                out *= base
            base *= base
            n >>= 1
        return out
    return r ** gamma


@numba.njit(cache=True, nogil=True)
def tait_pressure(rho, rho0, B, gamma, floor, use_floor, p, background=0.0):
    """Eq. 10: ``p = B((rho/rho0)**gamma - 1) + p_b``, optionally clamped below at ``floor``.

    ``p_b`` (``background``) is the background pressure of the ``background_pressure`` term (0: the
    paper's Eq. 10); it is added before the clamp, so the fluid keeps its stiffness down to
    ``rho/rho0 = (1 - p_b/B)**(1/gamma)``.
    """
    for i in range(rho.size):
        v = B * (power(rho[i] / rho0, gamma) - 1.0) + background
        if use_floor and v < floor:
            v = floor
        p[i] = v


@numba.njit(cache=True, nogil=True)
def ideal_gas_pressure(rho, RT, floor, use_floor, p, background=0.0):
    """Eq. 9: ``p = rho R T`` (plus the background pressure ``p_b``, see :func:`tait_pressure`)."""
    for i in range(rho.size):
        v = rho[i] * RT + background
        if use_floor and v < floor:
            v = floor
        p[i] = v


# --------------------------------------------------------------------------- pair terms


@numba.njit(cache=True, nogil=True, inline="always")
def min_image(d, length, periodic):
    """Minimum-image separation along one axis (identity when not periodic).

    Neighbours lie within 2h <= length/3, so one conditional shift suffices.
    """
    if periodic:
        if d > 0.5 * length:
            return d - length
        if d < -0.5 * length:
            return d + length
    return d


@numba.njit(cache=True, nogil=True, inline="always")
def pressure_coef(pi, pj, inv_rhoi, inv_rhoj):
    """Eq. 6 pressure part: ``(p_i + p_j) / (rho_i rho_j)``, from the inverse densities (no division a pair)."""
    return (pi + pj) * (inv_rhoi * inv_rhoj)


@numba.njit(cache=True, nogil=True, inline="always")
def artificial_viscosity(vdotx, r2, h, rhoi, rhoj, ci, cj, alpha, beta):
    """Eq. 7: ``Pi_ij = (-alpha c phi + beta phi**2) / rho_bar`` for approaching pairs, 0 for receding ones.

    Here ``phi = h v_ij . x_ij / (r^2 + 0.01 h^2)`` and ``c, rho_bar`` are the pair's means. Without a
    branch: ``phi`` is 0 for a receding pair (``v_ij . x_ij >= 0``), so ``Pi`` is (about half the pairs
    of a moving colony recede, an even chance that a branch would mispredict). One division: with
    ``phi = a / d``, ``Pi = a (beta a - alpha c d) / (d^2 rho_bar)``.
    """
    a = h * min(vdotx, 0.0)
    d = r2 + 0.01 * h * h
    return a * (beta * a - alpha * 0.5 * (ci + cj) * d) / (d * d * 0.5 * (rhoi + rhoj))


#: The repulsive core's push is held at its value at this share of ``r0`` below it (finite, not ``inf``).
CORE_FLOOR = 1e-3


@numba.njit(cache=True, nogil=True, inline="always")
def repulsive_core(r2, r0, strength):
    """The ``repulsive_core`` pair share: ``s`` with ``a_i += s x_ij``, a Lennard-Jones-style core.

    ``s = D ((r0/r)**12 - (r0/r)**4) / r**2`` for ``r < r0``, else 0 (``D = strength``): the
    repulsive force of Monaghan (1994, J. Comput. Phys. 110, 399), which his boundary particles
    exert, here between every pair. It is zero at ``r0``, grows as ``r**-13`` below it and
    without bound as the pair closes; its potential (per unit mass)
    ``D ((r0/r)**12 / 12 - (r0/r)**4 / 4 + 1/6)`` is what a pair's kinetic energy must exceed
    to come within ``r``. Written in ``r**2`` (no square root) and pairwise antisymmetric; the passes
    weigh it by ``2 m_j / (m_i + m_j)`` (1 for equal masses), so that momentum is kept.
    Coincident particles (``r = 0``) have no direction to be pushed along and get 0; below
    ``CORE_FLOOR r0`` the push is the push at that distance, so it stays finite.

    >>> round(repulsive_core(0.25, 1.0, 1.0), 6)   # r = 0.5: (2**12 - 2**4) / 0.25
    16320.0
    >>> repulsive_core(1.0, 1.0, 5.0), repulsive_core(1.5, 1.0, 5.0), repulsive_core(0.0, 1.0, 5.0)
    (0.0, 0.0, 0.0)
    """
    if r2 >= r0 * r0 or r2 <= 0.0:
        return 0.0
    r2 = max(r2, (CORE_FLOOR * r0) ** 2)
    q2 = r0 * r0 / r2  # (r0/r)**2
    q4 = q2 * q2
    return strength * (q4 * q4 * q4 - q4) / r2


@numba.njit(cache=True, nogil=True, parallel=True, fastmath=True)
def _strain_kernel(x, y, u, v, vol, index, f, count, lx, ly, px, py, exx, exy, eyy):
    for i in numba.prange(x.size):
        sxx = 0.0
        sxy = 0.0
        syy = 0.0
        xi = x[i]
        yi = y[i]
        ui = u[i]
        vi = v[i]
        for k in range(count[i]):
            j = index[i, k]
            dx = min_image(xi - x[j], lx, px)
            dy = min_image(yi - y[j], ly, py)
            fv = f[i, k] * vol[j]  # V_j grad_i W_ij = V_j F_ij x_ij
            gx = fv * dx
            gy = fv * dy
            uji = u[j] - ui
            vji = v[j] - vi
            sxx += 2.0 * uji * gx - vji * gy
            sxy += vji * gx + uji * gy
            syy += 2.0 * vji * gy - uji * gx
        exx[i] = (2.0 / 3.0) * sxx
        exy[i] = sxy
        eyy[i] = (2.0 / 3.0) * syy


def strain_rate(x, y, u, v, m, rho, nl, lx, ly, px, py, exx, exy, eyy):
    """Eq. 8: shear strain rates ``eps_xx, eps_xy, eps_yy`` of every particle (in place).

    The volumes ``V_j = m_j / rho_j`` are divided once per particle, not once per pair, so the pass
    gathers one field of a neighbour instead of two (``benchmarks/bench_search.py``: 1.0-1.1x as fast
    in lattice order at 40 000 particles, up to 1.5x with the particles shuffled).
    """
    with np.errstate(divide="ignore", invalid="ignore"):
        vol = m / rho
    _strain_kernel(x, y, u, v, vol, nl.index, nl.f, nl.count, lx, ly, px, py, exx, exy, eyy)


# --------------------------------------------------------------------------- momentum


#: The pair shares :func:`force_pass` can compose, by term name (see :mod:`.terms`).
PAIR_TERMS = ("pressure", "artificial_viscosity", "viscous_stress", "repulsive_core")


@numba.njit(cache=True, nogil=True, inline="always")
def viscous_share(mu, inv_rhoi, inv_rhoj, exx, exy, eyy, gx, gy):
    """Eq. 6 viscous part per unit partner mass: ``mu (eps_i + eps_j) . grad_i W_ij / (rho_i rho_j)``."""
    s = mu * (inv_rhoi * inv_rhoj)
    return s * (exx * gx + exy * gy), s * (exy * gx + eyy * gy)


@numba.njit(cache=True, nogil=True, inline="always")
def own_fields(i, u, v, rho, inv_rho, p, c, exx, exy, eyy):
    """Particle ``i``'s fields that :func:`pair_accel` reads, read once a row: ``(u, v, rho, 1/rho, p, c,
    exx, exy, eyy)`` (a pass that also writes into ``j`` would otherwise load them again for every pair:
    the compiler cannot know the arrays apart)."""
    return u[i], v[i], rho[i], inv_rho[i], p[i], c[i], exx[i], exy[i], eyy[i]


@numba.njit(cache=True, nogil=True, inline="always")
def pair_accel(P, AV, VS, fi, j, dx, dy, fij, u, v, rho, inv_rho, p, c, exx, exy, eyy, mu, h, alpha, beta):
    """The acceleration of ``i`` by ``j`` per unit mass of ``j``, ``b_ij``: ``dv_i/dt += m_j b_ij``.

    The sum of the switched-on pair shares (``P``, ``AV``, ``VS``: compile-time constants of the
    caller, so a share that is off leaves no code). Every share is a factor symmetric in ``i, j``
    times ``grad_i W_ij = F_ij x_ij``, so ``b_ji = -b_ij``: the pair list adds ``m_j b_ij`` to ``i``
    and ``-m_i b_ij`` to ``j`` (Newton's third law). A new pair share is one more line here, and it
    must keep that antisymmetry. ``fi`` is :func:`own_fields` of ``i``; ``inv_rho`` is ``1 / rho``,
    divided once a particle.
    """
    ui, vi, rhoi, inv_rhoi, pi, ci, exxi, exyi, eyyi = fi
    gx = fij * dx
    gy = fij * dy
    rhoj = rho[j]
    bx = 0.0
    by = 0.0
    coef = 0.0
    if P:
        coef += pressure_coef(pi, p[j], inv_rhoi, inv_rho[j])
    if AV:
        vdotx = (ui - u[j]) * dx + (vi - v[j]) * dy
        coef += artificial_viscosity(vdotx, dx * dx + dy * dy, h, rhoi, rhoj, ci, c[j], alpha, beta)
    if P or AV:
        bx -= coef * gx
        by -= coef * gy
    if VS:
        sx, sy = viscous_share(mu, inv_rhoi, inv_rho[j], exxi + exx[j], exyi + exy[j], eyyi + eyy[j], gx, gy)
        bx += sx
        by += sy
    return bx, by


def pair_flags(terms: tuple[str, ...]) -> tuple[bool, bool, bool, bool]:
    """Which of :data:`PAIR_TERMS` are on: the constants of :func:`pair_accel` (pressure, artificial
    viscosity, viscous stress) and the repulsive core's (a push of its own, weighed by the reduced mass);
    an unknown term is refused."""
    unknown = sorted(set(terms) - set(PAIR_TERMS))
    if unknown:
        raise ValueError(f"no pair share for term(s) {', '.join(unknown)}; pair terms are {', '.join(PAIR_TERMS)}")
    return ("pressure" in terms, "artificial_viscosity" in terms, "viscous_stress" in terms,
            "repulsive_core" in terms)


@lru_cache(maxsize=None)
def force_pass(terms: tuple[str, ...], px: bool, py: bool):
    """Compile Eq. 6 with only the pair shares of ``terms``, over the padded neighbour rows.

    Parameters
    ----------
    terms : tuple of str
        The switched-on pair terms, any of :data:`PAIR_TERMS`.
    px, py : bool
        Periodic along x, y (minimum-image separations).

    Returns
    -------
    callable
        ``forces(kin, fields, params, index, f, count, ax, ay)`` with
        ``kin = (x, y, u, v, m, rho)``, ``fields = (p, c, exx, exy, eyy)`` and
        ``params = (mu, h, alpha_pi, beta_pi, lx, ly, core_r0, core_strength)``; it overwrites ``ax, ay``
        with the internal (particle-particle) acceleration.
    """
    P, AV, VS, RC = pair_flags(terms)
    PX, PY = px, py

    @numba.njit(cache=True, nogil=True, parallel=True, fastmath=True)
    def forces(kin, fields, params, index, f, count, ax, ay):
        x, y, u, v, m, rho = kin
        p, c, exx, exy, eyy = fields
        mu, h, alpha, beta, lx, ly, r0, core = params
        inv_rho = 1.0 / rho
        for i in numba.prange(x.size):
            axi = 0.0
            ayi = 0.0
            fi = own_fields(i, u, v, rho, inv_rho, p, c, exx, exy, eyy)
            for k in range(count[i]):
                j = index[i, k]
                dx = min_image(x[i] - x[j], lx, PX)
                dy = min_image(y[i] - y[j], ly, PY)
                bx, by = pair_accel(P, AV, VS, fi, j, dx, dy, f[i, k], u, v, rho, inv_rho, p, c, exx, exy, eyy,
                                    mu, h, alpha, beta)
                axi += m[j] * bx
                ayi += m[j] * by
                if RC:  # the pair's reduced mass: momentum is kept, equal masses get the push as it is
                    s = repulsive_core(dx * dx + dy * dy, r0, core) * 2.0 * m[j] / (m[i] + m[j])
                    axi += s * dx
                    ayi += s * dy
            ax[i] = axi
            ay[i] = ayi

    return forces


@numba.njit(cache=True, nogil=True)
def tait_sound_speed(rho, rho0, B, gamma, c):
    """Local sound speed ``sqrt(dp/drho)`` for the Tait equation (serial, as the equation of state)."""
    k = gamma * B / rho0
    for i in range(rho.size):
        r = rho[i] / rho0
        c[i] = math.sqrt(k * power(r, gamma - 1.0)) if r > 0 else 0.0


@numba.njit(cache=True, nogil=True)
def attractor_accel(x, y, target, px, py, strength, radius, ax, ay):
    """Add the pull of assigned attractor points: ``s (p - x) / max(|p - x|, radius)``.

    ``target[i]`` is the attractor of particle ``i`` or ``-1`` for none. The pull is
    a linear spring inside ``radius`` and of constant magnitude ``s`` beyond it.
    """
    for i in range(x.size):
        k = target[i]
        if k < 0:
            continue
        dx = px[k] - x[i]
        dy = py[k] - y[i]
        d = math.sqrt(dx * dx + dy * dy)
        scale = strength[k] / max(d, radius[k])
        ax[i] += scale * dx
        ay[i] += scale * dy


@numba.njit(cache=True, nogil=True, parallel=True)
def wall_velocity(u, v, mobile, index, w, count, ug, vg):
    """No-slip velocity of kinematic particles (Adami, Hu & Adams 2012).

    A kinematic particle ``i`` with prescribed velocity ``v_i`` gets
    ``2 v_i - v~_i`` in the viscous sums, where ``v~_i`` is the Shepard
    average of the mobile particles around it. The velocity then vanishes at
    the wall surface instead of being merely smaller there.
    """
    for i in numba.prange(u.size):
        if mobile[i]:
            ug[i] = u[i]
            vg[i] = v[i]
            continue
        sw = 0.0
        su = 0.0
        sv = 0.0
        for k in range(count[i]):
            j = index[i, k]
            if mobile[j]:
                sw += w[i, k]
                su += w[i, k] * u[j]
                sv += w[i, k] * v[j]
        if sw > 0.0:
            ug[i] = 2.0 * u[i] - su / sw
            vg[i] = 2.0 * v[i] - sv / sw
        else:
            ug[i] = u[i]
            vg[i] = v[i]


@numba.njit(cache=True, nogil=True)
def cap_norm(ux, uy, active, cap):
    """Scale each active particle's vector ``(ux, uy)`` down to length ``cap`` where it is longer.

    The direction is kept: ``u <- u min(1, cap / |u|)``, a robot's saturating
    actuator. Returns how many vectors were scaled.
    """
    capped = 0
    c2 = cap * cap
    for i in range(ux.size):
        if not active[i]:
            continue
        s2 = ux[i] * ux[i] + uy[i] * uy[i]
        if s2 > c2:
            k = cap / math.sqrt(s2)
            ux[i] *= k
            uy[i] *= k
            capped += 1
    return capped
