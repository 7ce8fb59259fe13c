"""Viscous SPH flows against analytic solutions, with their errors (a table, slower than the tests).

Usage::

    python benchmarks/validate_sph.py

1. Taylor's decaying shear wave (periodic): effective viscosity / nu, per kernel and resolution.
2. Kolmogorov flow (periodic, body force F sin ky): max error / u_inf at t = 1.5.
3. Plane Poiseuille start-up between walls of kinematic particles (Morris et al. 1997): max error / u_max
   at t = 0.1, 0.3, 1.0 (steady), per kernel.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402

from pipeline.sph import Simulation  # noqa: E402
from pipeline.sph.validation import periodic_lattice, poiseuille, poiseuille_exact  # noqa: E402

K, NU = 2 * math.pi, 0.05


def main() -> int:
    print("shear wave: nu_eff / nu at t = 1")
    print(f"{'kernel':<14} {'n':>4} {'h/dx':>5} {'nu_eff/nu':>10}")
    for kernel in ("gaussian", "cubic_spline", "wendland_c2"):
        for n in (32, 64):
            for hf in (1.3, 1.6):
                scene, st, _ = periodic_lattice(n=n, hfac=hf, kernel=kernel, terms=("pressure", "viscous_stress"),
                                                mu=NU, B=1.0, dt=1.0)
                st.u[:] = 0.01 * np.sin(K * st.y)
                sim = Simulation(scene, st)
                sim.run_until(1.0)
                amp = 2 * np.mean(sim.state.u * np.sin(K * sim.state.y)) / 0.01
                print(f"{kernel:<14} {n:>4} {hf:>5} {-math.log(amp) / (K * K * sim.t) / NU:>10.4f}")
    print("\nKolmogorov flow: max |u - exact| / u_inf at t = 1.5")
    scene, st, _ = periodic_lattice(n=32, terms=("pressure", "viscous_stress", "body_force"), mu=NU, B=1.0, dt=1.0)
    f0 = 0.02
    sim = Simulation(scene, st, body_force=lambda s, t: np.column_stack([f0 * np.sin(K * s.y), np.zeros(s.n)]))
    sim.run_until(1.5)
    u_inf = f0 / (NU * K * K)
    exact = u_inf * (1 - math.exp(-NU * K * K * sim.t)) * np.sin(K * sim.state.y)
    print(f"  {np.abs(sim.state.u - exact).max() / u_inf:.4f}")
    print("\nPoiseuille between walls (20 particles across): max |u - exact| / u_max")
    print(f"{'kernel':<14} {'t=0.1':>8} {'t=0.3':>8} {'t=1.0':>8}")
    for kernel in ("gaussian", "cubic_spline", "wendland_c2"):
        sim, nf, force = poiseuille(kernel=kernel)
        errs = []
        for t in (0.1, 0.3, 1.0):
            sim.run_until(t)
            y, u = sim.state.y[:nf], sim.state.u[:nf]
            errs.append(np.abs(u - poiseuille_exact(y, sim.t, force=force)).max() / 0.1)
        print(f"{kernel:<14} " + " ".join(f"{e:>8.3f}" for e in errs))
    return 0


if __name__ == "__main__":
    sys.exit(main())
