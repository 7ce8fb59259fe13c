"""Viscous flows against analytic solutions of the Navier-Stokes equations (periodic box)."""

import math

import numpy as np
import pytest

from pipeline.sph import Simulation
from pipeline.sph.validation import periodic_lattice

K = 2 * math.pi  # one wavelength across the unit box
NU = 0.05


def _amplitude(state):
    return 2 * np.mean(state.u * np.sin(K * state.y))


# The test reads an effective viscosity off the decay, nu_eff = -ln(A/A0) / (k^2 t).
# Wendland C2 under-reads the viscous term with only ~20 neighbours (nu_eff 10 % low at h = 1.3 dx);
# it is tested at h = 1.6 dx (36 neighbours), where the wave's own smoothing costs ~4 %.
@pytest.mark.parametrize("kernel, hfac, tol", [("gaussian", 1.3, 0.025), ("cubic_spline", 1.3, 0.025),
                                               ("wendland_c2", 1.6, 0.06)])
def test_shear_wave_decays_at_the_viscous_rate(kernel, hfac, tol):
    """u = U sin(ky) decays as exp(-nu k^2 t) (Taylor's decaying shear wave)."""
    scene, st, _ = periodic_lattice(n=32, hfac=hfac, kernel=kernel, terms=("pressure", "viscous_stress"), mu=NU,
                                    B=1.0, dt=1.0)
    st.u[:] = 0.01 * np.sin(K * st.y)
    sim = Simulation(scene, st)
    for t in (0.25, 0.5, 1.0):
        sim.run_until(t)
        nu_eff = -math.log(_amplitude(sim.state) / 0.01) / (K * K * sim.t)
        assert nu_eff == pytest.approx(NU, rel=tol)
    assert np.abs(sim.state.v).max() < 1e-4


def test_kolmogorov_flow_spins_up_to_its_analytic_profile():
    """Body force F sin(ky): u = F/(nu k^2) (1 - exp(-nu k^2 t)) sin(ky)."""
    scene, st, _ = periodic_lattice(n=32, terms=("pressure", "viscous_stress", "body_force"), mu=NU, B=1.0, dt=1.0)
    force = 0.02
    f = lambda s, t: np.column_stack([force * np.sin(K * s.y), np.zeros(s.n)])  # noqa: E731
    sim = Simulation(scene, st, body_force=f)
    u_inf = force / (NU * K * K)
    for t in (0.2, 0.5, 1.5):
        sim.run_until(t)
        exact = u_inf * (1 - math.exp(-NU * K * K * t)) * np.sin(K * sim.state.y)
        assert np.abs(sim.state.u - exact).max() < 0.03 * u_inf
