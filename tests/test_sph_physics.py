"""Known answers: lattice density, conservation, uniform force, switched-off terms."""

import math

import numpy as np
import pytest

from pipeline.sph import ParticleState, Scene, Simulation, random_in_box
from pipeline.sph.validation import periodic_lattice

ALL = ("pressure", "artificial_viscosity", "viscous_stress", "body_force")


# Wendland C2 carries a larger self weight: at h = 1.3 dx it over-reads by about 1 %.
@pytest.mark.parametrize("kernel, tol", [("gaussian", 5e-3), ("cubic_spline", 5e-3), ("wendland_c2", 1.5e-2)])
def test_uniform_lattice_density_is_rho0(kernel, tol):
    scene, state, _ = periodic_lattice(kernel=kernel, terms=("pressure",))
    sim = Simulation(scene, state)
    assert sim.state.rho == pytest.approx(1.0, rel=tol)
    assert sim.neighbours_mean == pytest.approx(20.0, abs=2.5)  # h = 1.3 dx gives ~20 neighbours


def test_paper_gaussian_constant_sums_to_its_truncated_weight():
    scene, state, _ = periodic_lattice(renormalise_kernel=False, terms=("pressure",))
    sim = Simulation(scene, state)
    assert np.median(sim.state.rho) == pytest.approx(1 - math.exp(-4), rel=5e-3)


def _random_colony(n=400, seed=3):
    pos = random_in_box(n, (0, 20, 0, 20), seed)
    vel = np.random.default_rng(seed + 1).normal(0, 0.5, (n, 2))
    return ParticleState.from_positions(pos, 1.0, vel)


def test_total_momentum_is_conserved_without_body_force():
    scene = Scene(h=1.3, terms=ALL[:3], mu=0.5, alpha_pi=0.5, box=(-200, 200, -200, 200), dt_policy="fixed", dt=2e-3)
    sim = Simulation(scene, _random_colony())
    p0 = sim.state.momentum()
    sim.run(100)
    scale = np.sum(sim.state.m * np.hypot(sim.state.u, sim.state.v))
    assert np.abs(sim.state.momentum() - p0).max() < 1e-12 * scale
    assert sim.state.kinetic_energy() > 0


def test_centroid_accelerates_exactly_as_the_uniform_body_force():
    f = np.array([2.0, -0.5])
    st = _random_colony()
    st.u[:] = 0.0
    st.v[:] = 0.0
    scene = Scene(h=1.3, terms=ALL, mu=0.5, box=(-500, 500, -500, 500))
    sim = Simulation(scene, st, body_force=f)
    c0 = sim.state.centroid()
    sim.run(60)
    expected = c0 + 0.5 * f * sim.t**2
    assert sim.state.centroid() == pytest.approx(expected, abs=1e-9 * (1 + np.abs(expected).max()))


def _run(scene, state, steps=40, **kw):
    sim = Simulation(scene, state, **kw)
    sim.run(steps)
    return sim.state.positions, sim.state.velocities


def test_switched_off_term_changes_nothing():
    base = Scene(h=1.3, terms=("pressure",), box=(-200, 200, -200, 200), dt_policy="fixed", dt=2e-3)
    ref = _run(base, _random_colony())
    # the same physics with extra terms switched on at zero strength gives the same numbers
    zero_av = _run(base.replace(terms=("pressure", "artificial_viscosity"), beta_pi=0.0, alpha_pi=0.0), _random_colony())
    zero_f = _run(base.replace(terms=("pressure", "body_force")), _random_colony(), body_force=np.zeros(2))
    for other in (zero_av, zero_f):
        np.testing.assert_allclose(other[0], ref[0], rtol=0, atol=1e-12)
        np.testing.assert_allclose(other[1], ref[1], rtol=0, atol=1e-12)
    # and a term that is on at non-zero strength does change them
    av = _run(base.replace(terms=("pressure", "artificial_viscosity")), _random_colony())
    assert np.abs(av[1] - ref[1]).max() > 1e-3


def test_inputs_must_match_switched_on_terms():
    from pipeline.errors import SceneError

    scene = Scene(h=1.3, terms=("pressure",))
    with pytest.raises(SceneError, match="term 'body_force' is off"):
        Simulation(scene, _random_colony(), body_force=np.zeros(2))
    with pytest.raises(SceneError, match="no body_force was given"):
        Simulation(scene.replace(terms=("body_force",)), _random_colony())


def test_attractors_pull_assigned_particles_to_their_points():
    from pipeline.sph import Attractors

    st = _random_colony(200)
    st.u[:] = st.v[:] = 0
    target = np.where(np.arange(200) < 100, 0, 1)
    att = Attractors(points=[[5.0, 5.0], [15.0, 15.0]], strength=2.0, radius=1.0, target=target)
    scene = Scene(h=1.3, terms=("pressure", "artificial_viscosity", "attractors"), box=(-50, 50, -50, 50))
    sim = Simulation(scene, st, attractors=att)
    before = [np.median(np.hypot(*(st.positions[target == k] - p).T)) for k, p in enumerate(att.points)]
    sim.run(600)
    pos = sim.state.positions
    packed = math.sqrt(100 / math.pi) / math.sqrt(2)  # median radius of a disc of 100 unit-area particles
    for k, p in enumerate(att.points):
        d = np.median(np.hypot(*(pos[target == k] - p).T))
        assert d < 1.2 * packed < before[k]


def test_walls_keep_particles_in_and_open_edges_let_them_escape():
    st = _random_colony(100)
    st.u[:] = 50.0
    walls = Scene(h=1.3, terms=("pressure",), box=(0, 20, 0, 20), boundary="wall")
    sim = Simulation(walls, st)
    sim.run(50)
    assert sim.escaped == 0 and sim.state.x.min() >= 0 and sim.state.x.max() <= 20
    sim = Simulation(walls.replace(boundary=("open", "wall")), st)
    sim.run_until(1.0)  # at speed 50 every particle crosses the 20-wide box
    assert sim.escaped == 100 and not sim.state.active.any()
    assert np.isfinite(sim.state.x).all()
