"""Each physics term is declared once (pipeline/sph/terms.py): the scene, the step and the step bound read it."""

import itertools
import math

import numpy as np
import pytest

from pipeline.errors import SceneError
from pipeline.sph import ParticleState, Scene, Simulation, lattice
from pipeline.sph import terms as T
from pipeline.sph.equations import PAIR_TERMS, force_pass
from pipeline.sph.integrator import stable_dt

FLUID = ("pressure", "artificial_viscosity", "viscous_stress")


def test_scene_terms_are_the_registry():
    assert T.NAMES == tuple(t.name for t in T.REGISTRY)
    from pipeline.sph import TERMS

    assert TERMS == T.NAMES
    assert tuple(t.name for t in T.REGISTRY if t.pair) == PAIR_TERMS
    # a term with an input names a Simulation argument
    assert {t.input for t in T.REGISTRY if t.input} == {"body_force", "attractors", "boundary"}


def test_a_term_check_is_the_scene_error():
    with pytest.raises(SceneError, match="mu = 0"):
        Scene(h=1.0, terms=("viscous_stress",), mu=0.0)


def test_force_pass_refuses_a_term_without_a_pair_share():
    with pytest.raises(ValueError, match="no pair share for term"):
        force_pass(("pressure", "body_force"), False, False)


def _sim(terms, **kw):
    pos = lattice((0, 8, 0, 8), 1.0) + 0.05 * np.sin(np.arange(128)).reshape(-1, 2)
    scene = Scene(h=1.3, terms=terms, mu=0.3, alpha_pi=0.5, B=50.0, box=(-50, 50, -50, 50), **kw)
    force = np.array([0.0, -3.0]) if "body_force" in terms else None
    return Simulation(scene, ParticleState.from_positions(pos, 1.0), body_force=force)


@pytest.mark.parametrize("fluid", [c for r in range(4) for c in itertools.combinations(FLUID, r)],
                         ids=lambda c: "+".join(c) or "none")
def test_step_bound_follows_the_switched_on_terms(fluid):
    """For every combination: c only with pressure or linear AV, the viscous limit only with viscous stress."""
    sim = _sim(fluid + ("body_force",))
    s = sim.scene
    uses_c = "pressure" in fluid or "artificial_viscosity" in fluid  # alpha_pi > 0 here
    c = s.sound_speed * max(sim._rmax / s.rho0, 1.0) ** (0.5 * (s.gamma - 1.0)) if uses_c else 0.0
    nu = s.mu / s.rho0 if "viscous_stress" in fluid else 0.0
    expected = stable_dt(s.h, c, sim._vmax, sim._amax, nu, s.cfl)
    assert sim.next_dt() == pytest.approx(min(s.dt, expected), rel=1e-12)
    if not fluid:  # force and body force alone: sqrt(h / a) with a = |g| = 3
        assert sim.next_dt() == pytest.approx(min(s.dt, s.cfl * math.sqrt(s.h / 3.0)), rel=1e-12)


def test_linear_viscosity_off_leaves_the_sound_speed_out():
    # alpha_pi = 0: artificial viscosity alone does not use c, so a stiffer fluid does not shorten the step
    soft = _sim(("artificial_viscosity", "body_force"), dt=10.0)
    stiff = Simulation(soft.scene.replace(alpha_pi=0.0, B=1e6), soft.state, body_force=np.array([0.0, -3.0]))
    soft0 = Simulation(soft.scene.replace(alpha_pi=0.0), soft.state, body_force=np.array([0.0, -3.0]))
    assert stiff.next_dt() == soft0.next_dt()
    assert soft.next_dt() < soft0.next_dt()  # with alpha_pi > 0 the acoustic limit binds


def test_an_off_term_runs_no_pass():
    """Pressure off: the equation of state never runs, so the pressure array stays as given."""
    sim = _sim(("artificial_viscosity", "body_force"))
    sim.state.p[:] = 7.0
    sim.run(3)
    assert np.all(sim.state.p == 7.0) and np.all(sim.exx == 0.0)
    on = _sim(("pressure", "viscous_stress", "body_force"))
    on.run(3)
    assert np.ptp(on.state.p) > 0 and np.abs(on.exx).max() > 0


def test_the_program_chooses_a_passive_threadsafe_threading_layer():
    import subprocess
    import sys

    code = ("import os; os.environ.pop('NUMBA_THREADING_LAYER', None); import pipeline, numba, numpy as np; "
            "from pipeline.sph.equations import summation_density as f; "
            "n = 64; f(np.ones(n), 1.0, np.zeros((n, 1), np.int32), np.zeros((n, 1)), np.zeros(n, np.int32), "
            "np.zeros(n)); print(numba.threading_layer(), os.environ['OMP_WAIT_POLICY'])")
    env = {k: v for k, v in __import__("os").environ.items()
           if k not in ("NUMBA_THREADING_LAYER_PRIORITY", "OMP_WAIT_POLICY", "NUMBA_THREADING_LAYER")}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, env=env)
    layer, policy = out.stdout.split()
    assert policy == "PASSIVE"
    assert layer in ("omp", "tbb")  # never workqueue where OpenMP exists: it is not thread-safe


def test_background_pressure_adds_p_b_before_the_clamp():
    """p = B((rho/rho0)^gamma - 1) + background * B, clamped at the floor afterwards; off, the paper's Eq. 10."""
    kw = dict(pressure_floor=0.0, background=0.1)  # B = 50: p_b = 5
    off = _sim(("pressure", "body_force"), **kw)
    on = _sim(("pressure", "background_pressure", "body_force"), **kw)
    eos = T.REGISTRY_BY_NAME["pressure"].prepare
    for sim in (off, on):
        sim.state.rho[:] = np.linspace(0.9, 1.1, sim.state.n) * sim.scene.rho0
        eos(sim, None)
    tait = 50.0 * (np.linspace(0.9, 1.1, on.state.n) ** 7 - 1.0)
    np.testing.assert_allclose(off.state.p, np.maximum(tait, 0.0), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(on.state.p, np.maximum(tait + 5.0, 0.0), rtol=1e-12, atol=1e-12)
    # a particle slightly thinner than at rest keeps a pressure (and so a stiffness) only with p_b
    thin = (tait < 0.0) & (tait > -5.0)
    assert thin.sum() > 3 and np.all(off.state.p[thin] == 0.0) and np.all(on.state.p[thin] > 0.0)
    assert T.background_pressure(off.scene) == 0.0 and T.background_pressure(on.scene) == 5.0


@pytest.mark.parametrize("terms, background, message", [
    (("background_pressure",), 1.0, "'pressure' is off"),
    (("pressure", "background_pressure"), 0.0, "background = 0"),
])
def test_background_pressure_needs_pressure_and_a_positive_p_b(terms, background, message):
    with pytest.raises(SceneError, match=message):
        Scene(h=1.0, terms=terms, background=background)


def test_background_pressure_evens_a_thin_fluid():
    """A fluid 10 % thinner than at rest (a free-surface colony is, over half its particles): the clamped
    Tait pressure spreads particles dropped at random only until none is denser than at rest, then has
    no stiffness left; with ``p_b`` they keep evening out (Morris et al. 1997's reason for it)."""
    from scipy.spatial import cKDTree

    from pipeline.sph.setup import lattice_density

    def settled(terms):
        rng = np.random.default_rng(3)
        pos = rng.uniform(0, 12, (144, 2))
        rho0 = 1.1 * lattice_density("wendland_c2", 1.1, 1.0, 1.0)
        sc = Scene(h=1.1, kernel="wendland_c2", terms=terms + ("body_force",), rho0=rho0, B=4.0 * rho0,
                   pressure_floor=0.0, alpha_pi=0.5, box=(0, 12, 0, 12), boundary="periodic", cfl=0.5)
        sim = Simulation(sc, ParticleState.from_positions(pos, 1.0), body_force=lambda st, t: -1.0 * st.velocities)
        sim.run_until(6.0)
        p = sim.state.positions
        d = cKDTree(p, boxsize=12.0).query(p, 2)[0][:, 1]
        return d.std() / d.mean()

    plain, even = settled(("pressure",)), settled(("pressure", "background_pressure"))
    assert plain > 0.12 and even < 0.08 and even < 0.5 * plain, (plain, even)


def _pushed(caps: dict, steps: int = 120):
    """A periodic fluid pushed hard along x: the fastest speed and largest acceleration seen after any step."""
    pos = lattice((0, 10, 0, 10), 1.0)
    sc = Scene(h=1.3, terms=("pressure", "artificial_viscosity", "body_force") + (("robot_limits",) if caps else ()),
               B=10.0, alpha_pi=0.5, box=(0, 10, 0, 10), boundary="periodic", cfl=0.5, **caps)
    push = np.zeros((len(pos), 2))
    push[:, 0] = 5.0
    push[: len(pos) // 2, 1] = 3.0  # half the fluid also pushed across: shear
    sim = Simulation(sc, ParticleState.from_positions(pos, 1.0), body_force=lambda st, t: push)
    vmax = amax = 0.0
    for _ in range(steps):
        sim.step()
        vmax = max(vmax, float(np.hypot(sim.state.u, sim.state.v).max()))
        amax = max(amax, float(np.hypot(sim.ax, sim.ay).max()))
    return vmax, amax, sim


def test_robot_limits_cap_speed_and_acceleration_at_every_step():
    """The ``robot_limits`` term: no particle ever moves faster than ``speed_cap`` nor accelerates more than
    ``accel_cap``; without it the same push goes far beyond both."""
    free_v, free_a, _ = _pushed({})
    v, a, sim = _pushed({"speed_cap": 1.5, "accel_cap": 2.0})
    assert free_v > 5.0 and free_a > 4.0, (free_v, free_a)
    assert v <= 1.5 * (1 + 1e-12) and a <= 2.0 * (1 + 1e-12), (v, a)
    assert v > 1.4  # the cap binds, not some other limit
    only_speed, _, _ = _pushed({"speed_cap": 0.7})
    assert 0.69 < only_speed <= 0.7 * (1 + 1e-12)


def test_robot_limits_need_a_cap():
    with pytest.raises(SceneError, match="speed_cap and accel_cap are both None"):
        Scene(h=1.3, terms=("pressure", "robot_limits"))
    with pytest.raises(SceneError, match="speed_cap"):
        Scene(h=1.3, terms=("pressure", "robot_limits"), speed_cap=-1.0)
