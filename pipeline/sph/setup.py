"""Initial particle layouts: lattices and seeded random placements."""

from __future__ import annotations

import numpy as np


def lattice(box: tuple[float, float, float, float], spacing: float, offset: float = 0.5) -> np.ndarray:
    """Square lattice of points inside ``box`` with the given ``spacing``, ``(n, 2)``.

    Points sit at cell centres (``offset=0.5``), so a periodic box tiles exactly.

    Examples
    --------
    >>> lattice((0, 2, 0, 1), 0.5).shape
    (8, 2)
    """
    if spacing <= 0:
        raise ValueError(f"spacing must be positive, got {spacing}")
    xmin, xmax, ymin, ymax = box
    xs = np.arange(xmin + offset * spacing, xmax - 1e-12 * spacing, spacing)
    ys = np.arange(ymin + offset * spacing, ymax - 1e-12 * spacing, spacing)
    gx, gy = np.meshgrid(xs, ys)
    return np.column_stack([gx.ravel(), gy.ravel()])


def random_in_box(n: int, box: tuple[float, float, float, float], seed: int = 0) -> np.ndarray:
    """``n`` uniformly random points in ``box`` from ``numpy.random.default_rng(seed)``."""
    rng = np.random.default_rng(seed)
    xmin, xmax, ymin, ymax = box
    return np.column_stack([rng.uniform(xmin, xmax, n), rng.uniform(ymin, ymax, n)])


def lattice_density(kernel: str, h: float, spacing: float, mass: float, renormalise: bool = True) -> float:
    """Summation density of an infinite square lattice (the rest density of a lattice colony).

    Taking ``rho0`` from this instead of ``mass / spacing**2`` makes the Tait
    pressure of the undisturbed lattice exactly zero. A positive background
    pressure would give the lattice a spurious shear stiffness.

    Examples
    --------
    >>> round(lattice_density("gaussian", 1.3, 1.0, 1.0, renormalise=False), 3)
    0.985
    """
    from .kernels import SUPPORT, kernel_value

    reach = int(np.ceil(SUPPORT * h / spacing)) + 1
    g = np.arange(-reach, reach + 1) * spacing
    gx, gy = np.meshgrid(g, g)
    return float(mass * kernel_value(kernel, np.hypot(gx, gy), h, renormalise).sum())
