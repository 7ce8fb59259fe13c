"""Known-answer SPH set-ups: periodic lattices, Poiseuille channel flow and its analytic solution.

Used by the physics tests and ``benchmarks/validate_sph.py``.
"""

from __future__ import annotations

import math

import numpy as np

from .scene import Scene
from .setup import lattice, lattice_density
from .simulation import Simulation
from .state import ParticleState


def periodic_lattice(n: int = 32, length: float = 1.0, hfac: float = 1.3, **scene_kw):
    """Square lattice in a periodic unit box; ``rho0`` is the lattice's own density (zero pressure)."""
    dx = length / n
    pos = lattice((0, length, 0, length), dx)
    kernel = scene_kw.get("kernel", "gaussian")
    rho0 = scene_kw.pop("rho0", None) or lattice_density(kernel, hfac * dx, dx, dx * dx,
                                                          scene_kw.get("renormalise_kernel", True))
    scene = Scene(h=hfac * dx, box=(0, length, 0, length), boundary="periodic", rho0=rho0, **scene_kw)
    return scene, ParticleState.from_positions(pos, dx * dx), dx


def poiseuille(ny: int = 20, width: float = 1.0, nu: float = 1.0, umax: float = 0.1, kernel="gaussian"):
    """Morris et al. (1997) channel: periodic x, three layers of wall particles at rest."""
    dx = width / ny
    h = 1.3 * dx
    lx = 10 * dx
    force = 8 * umax * nu / width**2
    fluid = lattice((0, lx, 0, width), dx)
    walls = np.vstack([lattice((0, lx, -3 * dx, 0), dx), lattice((0, lx, width, width + 3 * dx), dx)])
    pos = np.vstack([fluid, walls])
    state = ParticleState.from_positions(pos, dx * dx)
    state.mobile[len(fluid):] = False
    c = 10 * umax
    rho0 = lattice_density(kernel, h, dx, dx * dx)
    scene = Scene(h=h, kernel=kernel, rho0=rho0, B=rho0 * c * c / 7.0, mu=nu, box=(0, lx, -3.5 * dx, width + 3.5 * dx),
                  boundary=("periodic", "open"), terms=("pressure", "viscous_stress", "body_force"), dt=1.0)
    f = np.zeros((len(pos), 2))
    f[: len(fluid), 0] = force
    return Simulation(scene, state, body_force=f), len(fluid), force


def poiseuille_exact(y, t, width=1.0, nu=1.0, force=0.8, terms=60):
    """Morris et al. (1997) Eq. 21: the start-up of plane Poiseuille flow under body force ``force``."""
    u = force / (2 * nu) * y * (width - y)
    for n in range(terms):
        k = 2 * n + 1
        u -= (4 * force * width**2 / (nu * math.pi**3 * k**3) * np.sin(math.pi * y * k / width)
              * math.exp(-(k**2) * math.pi**2 * nu * t / width**2))
    return u
