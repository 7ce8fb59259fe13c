"""Robots' limits: the decentralised controller (control='local') and obstacles (issue 44, part 4)."""

from dataclasses import replace

import cv2
import numpy as np
import pytest

from scipy.spatial import cKDTree

from pipeline.errors import InvalidImage, SceneError, SettingsError
from pipeline.run.imitate import simulate
from pipeline.mapper import FieldController, MapperSettings
from pipeline.mapper import field as field_module
from pipeline.mapper.build import plan_for_mask
from pipeline.mapper.local import OCCUPIED, LocalController
from pipeline.run.colony import ColonyRun
from pipeline.run.spec import RunSpec
from pipeline.scoring import Colony, score
from pipeline.sph import ParticleState, Scene
from pipeline.vision import HandShape


def star(side=120):
    m = np.zeros((side, side), np.uint8)
    a = np.arange(10) * np.pi / 5 - np.pi / 2
    r = np.where(np.arange(10) % 2 == 0, 0.45 * side, 0.2 * side)
    cv2.fillPoly(m, [np.round(np.column_stack([side / 2 + r * np.cos(a), side / 2 + r * np.sin(a)])).astype(np.int32)],
                 1)
    return m


def run(plan):
    sim, _ = simulate(plan)
    st = sim.state
    colony = Colony(st.positions, st.velocities, st.rho.copy(), st.m.copy(), plan.scene.h, plan.dx, plan.scene.kernel)
    return sim, score(HandShape.from_mask(plan.mask), colony)


def test_local_controller_forms_the_shape_without_the_global_colour_function(monkeypatch):
    mask = star()
    local = RunSpec.of("balanced", particles=150, control="local").settings
    field_iou = run(plan_for_mask(mask, replace(local, control="field")))[1]["iou"]  # the same fluid, global control

    def no_global(*a, **k):
        raise AssertionError("the local controller read the colony's global colour function")

    monkeypatch.setattr(field_module, "colour_on_grid", no_global)
    monkeypatch.setattr(FieldController, "update_fill", no_global)
    plan = plan_for_mask(mask, local)
    assert plan.control == "local" and plan.targets is None  # nobody is told a place
    sim, s = run(plan)
    assert s["iou"] > 0.85 and s["iou"] >= field_iou - 0.03
    assert s["entering_rate"] > 0.99
    with pytest.raises(AssertionError, match="global colour"):  # the field controller does read it
        run(plan_for_mask(mask, RunSpec.of("balanced", particles=150, control="field").settings))


def test_the_kernels_wall_costs_a_small_colony_no_footprint():
    """balanced's wall the kernel sees, at the edge, on a star of 150 particles: no lower IoU than the field
    wall alone (the wall a quarter spacing inside the edge lost 0.04 here)."""
    mask = star()
    preset = RunSpec.of("balanced", particles=150, control="field").settings
    assert preset.wall_boundary is not None
    with_wall = run(plan_for_mask(mask, preset))
    without = run(plan_for_mask(mask, replace(preset, wall_boundary=None)))
    assert with_wall[0].scene.has("wall_boundary") and not without[0].scene.has("wall_boundary")
    assert with_wall[1]["iou"] >= without[1]["iou"] - 0.01


def test_the_local_controller_takes_the_preset_fluid_and_its_wall_within_001_of_the_field():
    """balanced's stiff fluid and the wall the kernel sees, for the local controller too: on the star of 150
    particles its IoU is within 0.01 of the field controller's (0.972 against 0.978; with the paper's soft
    fluid and no kernel wall it was 0.932, and the stiff fluid without the wall pushed its front out, 0.619)."""
    mask = star()
    field = RunSpec.of("balanced", particles=150, control="field").settings
    local = RunSpec.of("balanced", particles=150, control="local").settings
    assert local == replace(field, control="local", cfl=1.0)  # the same fluid, wall and schedule; the fill differs
    assert "wall_boundary" in local.scene_terms(False)
    plan = plan_for_mask(mask, local)
    ctrl = LocalController(plan)
    hold = plan.phase("hold").start
    inset = ctrl._fields[..., field_module._INSET].copy()
    st = ParticleState.from_positions(np.array([[30.0, 30.0]]) / plan.dx, 1.0)
    ctrl.body_force(st, hold + 0.01)  # from hold the kernel's wall is up: the field wall steps back behind it
    assert (ctrl._fields[..., field_module._INSET] < inset).all()
    field_iou = run(plan_for_mask(mask, field))[1]["iou"]
    sim, s = run(plan)
    assert sim.scene.has("wall_boundary")
    assert s["iou"] >= field_iou - 0.01 and s["entering_rate"] > 0.99


def _random_state(plan, n, seed=0):
    rng = np.random.default_rng(seed)
    ys, xs = np.nonzero(plan.mask)
    lo, hi = np.array([xs.min(), ys.min()]) / plan.dx, np.array([xs.max(), ys.max()]) / plan.dx
    return rng, rng.uniform(lo, hi, (n, 2))


def test_a_particle_senses_nothing_beyond_its_radius():
    plan = plan_for_mask(star(160), MapperSettings(control="local", particles=300, sense=3.0))
    rng, pos = _random_state(plan, 600)
    i = int(np.argmin(np.hypot(*(pos - pos.mean(axis=0)).T)))  # one in the middle
    far = np.hypot(*(pos - pos[i]).T) > plan.settings.sense + 0.01
    assert 20 < far.sum() < len(pos) - 5
    # every particle it cannot see is piled up at the far end, where it still cannot see them
    corner = pos[np.argmax(np.hypot(*(pos - pos[i]).T))]
    moved = pos.copy()
    moved[far] = corner + rng.normal(0, 1.0, (far.sum(), 2))
    assert np.hypot(*(moved[far] - pos[i]).T).min() > plan.settings.sense
    local = LocalController(plan)
    a = local.local_fill(ParticleState.from_positions(pos, 1.0), 5.0)[i].copy()
    b = local.local_fill(ParticleState.from_positions(moved, 1.0), 5.0)[i].copy()
    np.testing.assert_array_equal(a, b)
    assert np.hypot(*a) > 0  # it does see empty cells around it
    # a neighbour within its radius does change what it feels
    near = np.flatnonzero(~far & (np.hypot(*(pos - pos[i]).T) > OCCUPIED))
    shifted = pos.copy()
    shifted[near] = pos[i] + 0.5 * (pos[near] - pos[i])
    c = local.local_fill(ParticleState.from_positions(shifted, 1.0), 5.0)[i]
    assert not np.allclose(a, c)
    # the global fill field, in contrast, changes where only far particles moved
    glob = FieldController(plan)
    glob.update_fill(ParticleState.from_positions(pos, 1.0), 5.0)
    fa = glob.sampled(ParticleState.from_positions(pos, 1.0))[i, 3:5].copy()
    glob.update_fill(ParticleState.from_positions(moved, 1.0), 5.0)
    fb = glob.sampled(ParticleState.from_positions(moved, 1.0))[i, 3:5]
    assert not np.allclose(fa, fb)


def scene(h=110, w=260):
    """A square on the right, a bar between it and a start on the left (open above and below)."""
    target = np.zeros((h, w), np.uint8)
    target[20:90, 170:240] = 1
    bar = np.zeros_like(target)
    bar[18:h - 18, 110:126] = 1
    return target, bar, (45.0, h / 2)


@pytest.mark.parametrize("control", ["field", "local"])
def test_the_colony_flows_round_an_obstacle_and_never_enters_it(control):
    target, bar, start = scene()
    s = RunSpec.of("balanced", particles=150, control=control).settings
    plan = plan_for_mask(target, s, obstacle=bar, start=start)
    assert plan.start[:, 0].max() * plan.dx < 110  # it starts behind the bar
    sim, sc = run(plan)
    ctrl = sim.body_force.__self__.ctrl
    ctrl.watch_obstacle(sim.state)  # the end state too: the controller saw every step's start
    assert ctrl.obstacle_hits == 0 and ctrl.obstacle_clearance > 0  # no particle inside at any step
    assert sc["iou"] > 0.8 and sc["entering_rate"] > 0.98  # and it got there
    # the obstacle is what kept it out: a hole in the repulsion (and the approach) lets particles in
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(field_module, "repulsion", lambda psi, nx, ny, u, v: (0 * psi, 0 * psi))
        mp.setattr(field_module, "obstacle_fields",
                   lambda grid, sd, dx, phi: (grid.resample(sd, dx) / dx, *(np.zeros(grid.shape),) * 4))
        sim2, _ = run(plan_for_mask(target, s, obstacle=bar, start=start))
        assert sim2.body_force.__self__.ctrl.obstacle_hits > 0


def test_a_pillar_in_the_shape_is_never_entered_by_a_thrown_particle():
    # at balanced's Courant number 1.2 one particle of this colony was thrown into the pillar during hold
    # (0.96 IoU, but a robot inside an obstacle): with an obstacle the step is at most Courant 1.0
    target, _, _ = scene()
    pillar = np.zeros_like(target)
    cv2.circle(pillar, (205, 55), 12, 1, -1)
    s = RunSpec.of("balanced", particles=200, control="field").settings
    plan = plan_for_mask(target, s, obstacle=pillar, seed=3)
    assert plan.scene.cfl == 1.0 and s.cfl > 1.0
    assert plan_for_mask(target, s, seed=3).scene.cfl == s.cfl  # without an obstacle the preset's own
    sim, sc = run(plan)
    ctrl = sim.body_force.__self__.ctrl
    ctrl.watch_obstacle(sim.state)
    assert ctrl.obstacle_hits == 0 and sc["iou"] > 0.9


def test_an_obstacle_is_taken_out_of_the_target_and_bad_ones_are_refused():
    target, bar, start = scene()
    pillar = np.zeros_like(target)
    cv2.circle(pillar, (205, 55), 12, 1, -1)
    plan = plan_for_mask(target, RunSpec.of("balanced", particles=120, control="local").settings, obstacle=pillar)
    assert not (plan.mask & pillar).any() and plan.mask.sum() == (target & ~pillar.astype(bool)).sum()
    sim, _ = run(plan)
    ctrl = sim.body_force.__self__.ctrl
    ctrl.watch_obstacle(sim.state)
    assert ctrl.obstacle_hits == 0
    with pytest.raises(SettingsError, match="targets controller"):
        plan_for_mask(target, RunSpec.of("balanced", particles=120, control="targets").settings, obstacle=bar)
    # a start disc across the bar keeps only the places clear of it; one the obstacle covers is refused
    across = plan_for_mask(target, RunSpec.of("balanced", particles=120, control="field").settings, obstacle=bar, start=(118, 55))
    px = np.rint(across.start * across.dx).astype(int)
    assert not bar[px[:, 1], px[:, 0]].any() and np.ptp(px[:, 0]) > 60  # both sides of it
    left = np.zeros_like(target)
    left[:, :150] = 1
    with pytest.raises(SettingsError, match="covered by the obstacle"):
        plan_for_mask(target, RunSpec.of("balanced", particles=120, control="field").settings, obstacle=left, start=(45, 55))
    with pytest.raises(InvalidImage, match="same size"):
        plan_for_mask(target, RunSpec.of("balanced", particles=120, control="field").settings, obstacle=bar[:, :100])
    with pytest.raises(InvalidImage, match="whole shape"):
        plan_for_mask(target, RunSpec.of("balanced", particles=120, control="field").settings, obstacle=target)


def test_sensing_radius_is_checked_by_name():
    with pytest.raises(SettingsError, match="sense"):
        MapperSettings(control="local", sense=0.0)
    assert replace(MapperSettings(), control="local").sense == 3.0


def watched(spec):
    """Run ``spec`` on the star to its schedule's end, watching every step: the closest pair (spacings),
    the fastest particle and the largest velocity change over a step per unit time, and the IoU."""
    plan = plan_for_mask(star(), spec.settings)
    run_ = ColonyRun(plan, spec)
    rec = {"sep": np.inf, "v": 0.0, "a": 0.0}
    last = [None]

    def watch(sim, t=0.0, phase=None):
        st = sim.state
        p = st.positions
        rec["sep"] = min(rec["sep"], float(cKDTree(p).query(p, 2)[0][:, 1].min()))
        vel = st.velocities
        rec["v"] = max(rec["v"], float(np.hypot(*vel.T).max()))
        if last[0] is not None:
            rec["a"] = max(rec["a"], float(np.hypot(*(vel - last[0]).T).max()) / sim.dt)
        last[0] = vel.copy()

    watch(run_.sim)
    run_.run_schedule(on_step=watch)
    return run_.sim, rec, score(HandShape.from_mask(plan.mask), run_.colony())["iou"]


@pytest.mark.parametrize("v, a", [(2.0, 4.0), (1.0, 2.0)])
def test_least_separation_holds_at_every_step_under_an_acceleration_cap(v, a):
    """Under both caps the core and the brake are served first from the acceleration budget
    (the ``avoidance`` term): no pair closer than 0.5 spacings at any step, neither cap ever exceeded
    (the core capped with every other force let pairs come within 0.22 / 0.30 here)."""
    # rest_area None: at the lattice's spacing the colony without a least separation starts on the random disc
    # (at its own, grown spacing on this small shape it starts on the lattice as well)
    base = replace(RunSpec.of("balanced").settings, rest_area=None)
    spec = RunSpec.of("balanced", settings=base, particles=150, speed_cap=v, accel_cap=a, min_separation=0.5,
                      settle_tol=0.0)
    sim, rec, iou = watched(spec)
    assert sim.scene.has("avoidance") and not sim.scene.has("repulsive_core")
    assert rec["sep"] >= 0.5
    assert rec["v"] <= v * (1 + 1e-9) and rec["a"] <= a * (1 + 1e-9)
    _, free, free_iou = watched(RunSpec.of("balanced", settings=base, particles=150, speed_cap=v, accel_cap=a,
                                           settle_tol=0.0))
    assert free["sep"] < 0.1  # without a least separation pairs do come that close
    assert iou >= free_iou - 0.02


def test_avoidance_is_refused_where_it_cannot_keep_its_promise():
    ok = dict(h=1.3, speed_cap=2.0, accel_cap=4.0, min_separation=0.5)
    Scene(terms=("pressure", "avoidance", "robot_limits"), **ok)
    with pytest.raises(SceneError, match="accel_cap"):
        Scene(terms=("pressure", "avoidance", "robot_limits"), **{**ok, "accel_cap": None})
    with pytest.raises(SceneError, match="both on"):
        Scene(terms=("pressure", "repulsive_core", "avoidance", "robot_limits"), **ok)
    with pytest.raises(SceneError, match="beyond the kernel's support"):  # must brake from 0.5 + 4**2 / 4
        Scene(terms=("pressure", "avoidance", "robot_limits"), **{**ok, "speed_cap": 4.0})
    assert MapperSettings(speed_cap=2.0, min_separation=0.5).scene_terms(False)[-1] == "repulsive_core"


def test_avoidance_pushes_are_the_same_over_the_pair_list_and_the_padded_rows():
    """The ``avoidance`` pass over each pair once and over every particle's padded row: the same pushes;
    at rest only the core pushes, on exactly the pairs within its reach ``1.5 S``."""
    from pipeline.sph import Simulation
    from pipeline.sph import avoidance as av
    from pipeline.sph.terms import core_parameters

    rng = np.random.default_rng(3)
    pos = rng.uniform(0, 12, (150, 2))
    scene = Scene(h=1.3, terms=("pressure", "avoidance", "robot_limits"), speed_cap=2.0, accel_cap=4.0,
                  min_separation=0.5, box=(-20, 32, -20, 32))
    for moving in (True, False):
        st = ParticleState.from_positions(pos, 1.0)
        if moving:
            st.u[:], st.v[:] = rng.normal(0, 1.0, (2, 150))
        sim = Simulation(scene, st)
        st = sim.working_state
        args = (0.5, *core_parameters(scene), 4.0)
        pl = sim.pair_search.build(st.x, st.y, st.active)
        end = getattr(pl, "end", pl.off[1:])
        a = np.zeros((3, 150))
        av.pair_avoidance(st.u, st.v, pl.rows, pl.off, end, pl.j, pl.dx, pl.dy, *args, *a)
        nl = sim.search.build(st.x, st.y, st.active)
        b = np.zeros((3, 150))
        av.padded_avoidance(st.x, st.y, st.u, st.v, nl.index, nl.count, *sim.lengths, *sim.periodic, *args, *b)
        np.testing.assert_allclose(a, b, atol=1e-9)
        np.testing.assert_allclose(a, [sim.avoid_x, sim.avoid_y, sim.avoid_need], atol=1e-9)  # what the step used
        assert (np.hypot(sim.ax, sim.ay) <= 4.0 * (1 + 1e-12)).all()
        if not moving:
            close = cKDTree(pos).query(pos, 2)[0][:, 1] < 0.75
            assert ((a[2] > 0) == close).all() and close.any()
        else:
            assert np.abs(a[:2]).max() > 1.0
