"""The colony's footprint: the SPH colour function ``c(x) = sum_j (m_j / rho_j) W(x - x_j, h) >= 0.5``.

Rasterised on the image grid, so no disc radius is chosen by hand: the
footprint is what the particles themselves say they cover.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from ..sph.kernels import kernel_alpha, kernel_id, kernel_wf


@numba.njit(cache=True)
def _splat(px, py, vol, h, kid, alpha, width, height, scale, out):
    reach = 2.0 * h
    for j in range(px.size):
        x, y = px[j], py[j]
        if not (np.isfinite(x) and np.isfinite(y)):
            continue
        i0 = max(0, int(math.floor((y - reach) * scale)))
        i1 = min(height - 1, int(math.ceil((y + reach) * scale)))
        j0 = max(0, int(math.floor((x - reach) * scale)))
        j1 = min(width - 1, int(math.ceil((x + reach) * scale)))
        for i in range(i0, i1 + 1):
            wy = i / scale - y
            for k in range(j0, j1 + 1):
                wx = k / scale - x
                q = math.sqrt(wx * wx + wy * wy) / h
                if q < 2.0:
                    w, _ = kernel_wf(kid, q, alpha, h, 1.0)
                    out[i, k] += vol[j] * w


def colour_field(positions: np.ndarray, volumes: np.ndarray, h: float, shape: tuple[int, int], dx: float,
                 kernel: str = "gaussian", renormalise: bool = True) -> np.ndarray:
    """Colour function on an image grid of ``shape`` (rows, cols).

    Parameters
    ----------
    positions : (n, 2)
        Particle positions in world units (image pixels / ``dx``).
    volumes : (n,)
        ``m_j / rho_j``.
    h : float
        Smoothing length (world units).
    dx : float
        Pixels per world unit.

    Examples
    --------
    >>> import numpy as np
    >>> from pipeline.sph import lattice
    >>> pts = lattice((0, 10, 0, 10), 1.0)
    >>> c = colour_field(pts, np.ones(len(pts)), 1.3, (50, 50), dx=5.0)
    >>> round(float(c[25, 25]), 1)  # a unit-volume lattice covers its area once
    1.0
    """
    out = np.zeros(shape, np.float64)
    pos = np.asarray(positions, float).reshape(-1, 2)
    vol = np.ascontiguousarray(np.broadcast_to(np.asarray(volumes, float), (len(pos),)))
    _splat(np.ascontiguousarray(pos[:, 0]), np.ascontiguousarray(pos[:, 1]), vol, float(h), kernel_id(kernel),
           kernel_alpha(kernel, h, renormalise), shape[1], shape[0], float(dx), out)
    return out


def footprint(positions, volumes, h, shape, dx, kernel="gaussian", threshold: float = 0.5) -> np.ndarray:
    """Binary footprint ``c(x) >= threshold`` (uint8 0/1)."""
    return (colour_field(positions, volumes, h, shape, dx, kernel) >= threshold).astype(np.uint8)
