"""The colony's footprint: the SPH colour function ``c(x) = sum_j (m_j / rho_j) W(x - x_j, h) >= 0.5``.

Rasterised on the image grid, so no disc radius is chosen by hand: the
footprint is what the particles themselves say they cover.
"""

from __future__ import annotations

import numpy as np

from ..sph.colour import colour_on_grid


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
    if not (np.isfinite(dx) and dx > 0):
        raise ValueError(f"the footprint needs a positive pixels-per-world-unit dx, got {dx}")
    # pixel (i, k) has its centre at world (k / dx, i / dx)
    return colour_on_grid(positions, volumes, h, shape, origin=(0.0, 0.0), step=1.0 / float(dx), kernel=kernel,
                          renormalise=renormalise)


def footprint(positions, volumes, h, shape, dx, kernel="gaussian", threshold: float = 0.5) -> np.ndarray:
    """Binary footprint ``c(x) >= threshold`` (uint8 0/1)."""
    return (colour_field(positions, volumes, h, shape, dx, kernel) >= threshold).astype(np.uint8)
