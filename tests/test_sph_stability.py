"""Numerical stability at the extremes: either finite results or a named error, never silent NaN."""

import numpy as np
import pytest

from pipeline.errors import NeighbourOverflow, SimulationDiverged
from pipeline.sph import ParticleState, Scene, Simulation, lattice, random_in_box

ALL = ("pressure", "artificial_viscosity", "viscous_stress", "body_force")


def outcome(scene, pos, steps=60, force=(0.0, 0.0), mass=1.0):
    """Run and classify: 'finite' (every array checked), or the named error's class name."""
    state = ParticleState.from_positions(pos, mass)
    try:
        sim = Simulation(scene, state, body_force=np.array(force, float) if scene.has("body_force") else None)
        sim.run(steps)
    except (SimulationDiverged, NeighbourOverflow) as e:
        msg = str(e)
        assert "\n" not in msg
        if isinstance(e, SimulationDiverged):
            assert f"step {e.step}" in msg and e.quantity and e.cause
        return type(e).__name__
    s = sim.state
    for arr in (s.x, s.y, s.u, s.v, s.rho, s.p, sim.ax, sim.ay):
        assert np.isfinite(arr).all()
    return "finite"


def scene(**kw):
    base = dict(h=1.3, terms=ALL, mu=0.2, box=(-1e3, 1e3, -1e3, 1e3))
    base.update(kw)
    return Scene(**base)


@pytest.mark.parametrize("n", [1, 2])
def test_one_and_two_particles(n):
    pos = np.array([[0.0, 0.0], [0.9, 0.3]])[:n]
    assert outcome(scene(), pos, force=(1.0, 0.0)) == "finite"


def test_coincident_particles():
    pos = np.vstack([np.zeros((10, 2)), random_in_box(50, (-3, 3, -3, 3), 1)])
    assert outcome(scene(), pos) == "finite"


def test_all_particles_in_one_cell():
    # 300 particles in a 0.05-wide square: pressure blows them apart, and the CFL step shrinks to follow
    pos = random_in_box(300, (0, 0.05, 0, 0.05), 2)
    assert outcome(scene(), pos, steps=30) == "finite"


def test_collapse_beyond_memory_is_a_named_error(monkeypatch):
    import pipeline.sph.neighbours as nb

    monkeypatch.setattr(nb, "MAX_ENTRIES", 10_000)
    pos = random_in_box(400, (0, 0.05, 0, 0.05), 2)
    assert outcome(scene(), pos, steps=1) == "NeighbourOverflow"


@pytest.mark.parametrize("hfac", [0.3, 0.5, 1.0, 2.0, 5.0])
def test_smoothing_length_from_tiny_to_huge(hfac):
    pos = lattice((0, 20, 0, 20), 1.0)
    # a box a few colonies wide: at h = 0.3 the default 2000-wide box would be 11 M neighbour cells to sweep
    assert outcome(scene(h=hfac, box=(-60, 80, -60, 80)), pos, steps=40, force=(2.0, 0.0)) == "finite"


@pytest.mark.parametrize("factor, expected", [
    (2.0, "finite"),  # half the bound at Courant number 1 (the bound here includes cfl = 0.25): stable
    (10.0, "later"),  # 2.5x: accepted up front (below UNSTABLE_FACTOR); stopped once the motion tightens the bound
    (100.0, "at once"),  # 25x: refused before the first step
    (1e4, "at once"),
])
def test_dt_far_above_the_cfl_bound(factor, expected):
    pos = lattice((0, 10, 0, 10), 1.0) + random_in_box(100, (0, 0.3, 0, 0.3), 5)
    sc = scene(B=100.0)
    probe = Simulation(sc, ParticleState.from_positions(pos, 1.0), body_force=np.zeros(2))
    bound = probe._bounds(probe._vmax, probe._amax, probe._rmax)
    fixed = sc.replace(dt_policy="fixed", dt=factor * bound)
    if expected == "finite":
        assert outcome(fixed, pos, steps=200) == "finite"
        return
    with pytest.raises(SimulationDiverged) as e:
        Simulation(fixed, ParticleState.from_positions(pos, 1.0), body_force=np.zeros(2)).run(200)
    assert e.value.quantity == "time step" and "cannot stay stable" in e.value.cause, str(e.value)
    assert (e.value.step == 0) == (expected == "at once"), str(e.value)


def test_divergence_names_the_step_quantity_and_cause():
    pos = lattice((0, 10, 0, 10), 1.0) + random_in_box(100, (0, 0.3, 0, 0.3), 5)
    sc = scene(B=100.0, dt_policy="fixed", dt=5.0)
    with pytest.raises(SimulationDiverged, match=r"diverged at step \d+: .*stability bound") as e:
        Simulation(sc, ParticleState.from_positions(pos, 1.0), body_force=np.zeros(2)).run(200)
    assert e.value.step >= 0 and "x the stability bound" in e.value.cause


@pytest.mark.parametrize("f", [0.0, 1.0, 1e2, 1e4])
def test_body_forces_from_zero_to_huge(f):
    pos = lattice((0, 10, 0, 10), 1.0)
    assert outcome(scene(), pos, steps=50, force=(f, -f)) == "finite"


@pytest.mark.parametrize("ratio", [0.01, 0.1, 10.0, 100.0])
def test_density_far_from_rest_with_gamma_7(ratio):
    pos = lattice((0, 10, 0, 10), 1.0)
    # mass sets rho/rho0 of the lattice; gamma = 7 makes p ~ ratio**7
    # even p ~ 1e14 B at ratio 100 stays finite: the acoustic bound follows the densest particle
    assert outcome(scene(gamma=7.0), pos, steps=30, mass=ratio) == "finite"


def test_particles_leaving_an_open_domain():
    pos = lattice((0, 10, 0, 10), 1.0)
    sc = scene(box=(-5, 15, -5, 15))
    state = ParticleState.from_positions(pos, 1.0)
    sim = Simulation(sc, state, body_force=np.array([50.0, 0.0]))
    sim.run_until(3.0)
    assert sim.escaped == state.n and np.isfinite(sim.state.x).all()


def test_the_extremes_see_a_position_that_is_not_finite_on_an_active_particle_only():
    # the step's check: an active particle's position is part of it (one pass, no copy of the active ones)
    from pipeline.sph.integrator import extremes

    rng = np.random.default_rng(0)
    x, y, u, v, ax, ay = (rng.normal(size=50) for _ in range(6))
    rho = rng.uniform(0.5, 1.5, 50)
    active = np.ones(50, bool)
    assert extremes(x, y, u, v, ax, ay, rho, active)[0]
    x[7] = np.nan
    assert not extremes(x, y, u, v, ax, ay, rho, active)[0]
    active[7] = False  # an inactive particle's position is not asked about
    ok, vmax, amax, rmax, rmin = extremes(x, y, u, v, ax, ay, rho, active)
    assert ok and vmax == np.sqrt(np.max((u * u + v * v)[active])) and rmin == rho[active].min()
