"""The SPH colour function ``c(x) = sum_j V_j W(x - x_j, h)`` sampled on a regular grid.

It says how much of a point the particles cover (1 inside a colony at rest
density, falling to 0 across its free surface); the scoring stage thresholds it
into a footprint, the field controller finds the parts still to fill by it.

Examples
--------
>>> import numpy as np
>>> from pipeline.sph import lattice
>>> pts = lattice((0, 10, 0, 10), 1.0)
>>> c = colour_on_grid(pts, np.ones(len(pts)), 1.3, (20, 20), origin=(0.25, 0.25), step=0.5)
>>> round(float(c[10, 10]), 2), round(float(c[0, 0]), 2)  # inside: covered once; a corner: a quarter
(1.0, 0.38)
"""

from __future__ import annotations

import math

import numba
import numpy as np

from .kernels import SUPPORT, exp_neg, kernel_alpha, kernel_id, kernel_wf


@numba.njit(cache=True, nogil=True)
def _splat(px, py, vol, h, kid, alpha, width, height, x0, y0, step, out):
    reach = SUPPORT * h
    r2max = reach * reach
    inv_h2 = 1.0 / (h * h)
    # the Gaussian is separable, exp(-(a^2 + b^2)/h^2) = exp(-a^2/h^2) exp(-b^2/h^2): one exp per row and column
    # a particle reaches instead of one per grid point (the other kernels are evaluated point by point)
    # (the SUPPORT constant is 2, so r2max / h^2 = 4 = the range of exp_neg)
    ex = np.empty(width)
    ey = np.empty(height)
    for j in range(px.size):
        x, y = px[j], py[j]
        if not (np.isfinite(x) and np.isfinite(y)):
            continue
        i0 = max(0, int(math.floor((y - reach - y0) / step)))
        i1 = min(height - 1, int(math.ceil((y + reach - y0) / step)))
        k0 = max(0, int(math.floor((x - reach - x0) / step)))
        k1 = min(width - 1, int(math.ceil((x + reach - x0) / step)))
        if kid == 0:
            for k in range(k0, k1 + 1):
                wx = x0 + k * step - x
                ex[k] = exp_neg(min(wx * wx * inv_h2, 4.0))  # beyond the support it is masked below
            for i in range(i0, i1 + 1):
                wy = y0 + i * step - y
                ey[i] = vol[j] * alpha * exp_neg(min(wy * wy * inv_h2, 4.0))
            for i in range(i0, i1 + 1):
                wy = y0 + i * step - y
                wy2 = wy * wy
                e = ey[i]
                row = out[i]
                for k in range(k0, k1 + 1):  # branch-free, so it vectorises
                    wx = x0 + k * step - x
                    row[k] += (wx * wx + wy2 < r2max) * (e * ex[k])
            continue
        for i in range(i0, i1 + 1):
            wy = y0 + i * step - y
            for k in range(k0, k1 + 1):
                wx = x0 + k * step - x
                r2 = wx * wx + wy * wy
                if r2 < r2max:
                    w, _ = kernel_wf(kid, math.sqrt(r2) / h, alpha, h, 1.0)
                    out[i, k] += vol[j] * w


def colour_on_grid(positions: np.ndarray, volumes, h: float, shape: tuple[int, int], origin=(0.0, 0.0),
                   step: float = 1.0, kernel: str = "gaussian", renormalise: bool = True) -> np.ndarray:
    """Colour function at grid points ``(x0 + k step, y0 + i step)`` for rows ``i`` and columns ``k`` of ``shape``.

    Parameters
    ----------
    positions : (n, 2)
        Particle positions (world units); non-finite ones are skipped.
    volumes : float or (n,)
        ``m_j / rho_j``.
    h : float
        Smoothing length.
    shape : (rows, cols)
    origin : (x0, y0)
        World position of grid point ``(0, 0)``.
    step : float
        Grid spacing (world units).
    """
    if not (math.isfinite(h) and h > 0) or not (math.isfinite(step) and step > 0):
        raise ValueError(f"the colour function needs a positive smoothing length and grid step, got h={h}, step={step}")
    out = np.zeros(shape, np.float64)
    pos = np.asarray(positions, float).reshape(-1, 2)
    vol = np.ascontiguousarray(np.broadcast_to(np.asarray(volumes, float), (len(pos),)))
    _splat(np.ascontiguousarray(pos[:, 0]), np.ascontiguousarray(pos[:, 1]), vol, float(h), kernel_id(kernel),
           kernel_alpha(kernel, h, renormalise), shape[1], shape[0], float(origin[0]), float(origin[1]),
           float(step), out)
    return out
