"""The robots' least separation: the ``repulsive_core`` pair term, its step bound, the lattice start, the flag."""

import math
import os
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial import cKDTree

from pipeline.errors import SceneError, SettingsError
from pipeline.mapper import MapperSettings
from pipeline.mapper.build import build_plan
from pipeline.run.colony import ColonyRun
from pipeline.run.presets import PRESETS
from pipeline.run.spec import RunSpec
from pipeline.sph import ParticleState, Scene, Simulation
from pipeline.sph import equations as eq
from pipeline.sph.terms import core_parameters
from pipeline.vision import load_image, perceive

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "data" / "hands"


def test_the_pair_share_is_the_lennard_jones_core_of_a_hand_computed_pair():
    """Particles at (0, 0) and (0.6, 0), r0 = 0.75, D = 0.5: r0 / r = 1.25, so the push on each is
    D (1.25**12 - 1.25**4) / r = 0.5 (14.5519152 - 2.4414063) / 0.6 = 10.0920908, away from the other;
    beyond r0 nothing. The compiled pair loop adds exactly that and nothing else."""
    forces = eq.force_pass(("repulsive_core",), False, False)
    x, y = np.array([0.0, 0.6]), np.zeros(2)
    zero, one = np.zeros(2), np.ones(2)
    ax, ay = np.zeros(2), np.zeros(2)
    index, f, count = np.array([[1], [0]]), np.full((2, 1), 123.0), np.array([1, 1])  # f: the kernel's, unused
    forces((x, y, zero, zero, one, one), (zero, zero, zero, zero, zero), (0.0, 1.3, 0.0, 0.0, 10.0, 10.0, 0.75, 0.5),
           index, f, count, ax, ay)
    assert ax == pytest.approx([-10.0920908, 10.0920908], rel=1e-7) and not ay.any()
    assert eq.repulsive_core(0.76 ** 2, 0.75, 0.5) == 0.0


def test_a_scene_sizes_the_core_by_the_top_speed_and_refuses_it_without_a_distance():
    s = Scene(h=1.3, terms=("pressure", "repulsive_core", "robot_limits"), speed_cap=2.0, min_separation=0.5)
    r0, D = core_parameters(s)
    assert r0 == 0.75 and D == pytest.approx(4 * 2.0 ** 2 / (1.5 ** 12 / 12 - 1.5 ** 4 / 4 + 1 / 6))
    with pytest.raises(SceneError, match="min_separation is None"):
        Scene(h=1.3, terms=("repulsive_core",), speed_cap=2.0)
    with pytest.raises(SceneError, match="neither core_strength nor speed_cap"):
        Scene(h=1.3, terms=("repulsive_core",), min_separation=0.5)
    with pytest.raises(SceneError, match="beyond the kernel's support"):
        Scene(h=0.3, terms=("repulsive_core",), min_separation=0.5, speed_cap=1.0)
    with pytest.raises(SceneError, match="'min_separation' must be a positive"):
        Scene(h=1.3, min_separation=-0.5)


@pytest.mark.parametrize("cap", [1.0, 4.0])
def test_a_head_on_collision_at_the_speed_cap_never_closes_below_the_least_separation(cap):
    """Two particles 6 apart, each at the top speed toward the other and pushed on by a constant 6 (the
    field controller's fill): without the core they pass through each other; with it the pair turns
    round no closer than 0.5 at any step, and neither ever moves faster than the cap."""
    def closest(terms, **kw):
        sc = Scene(h=1.3, terms=terms, speed_cap=cap, box=(-20, 20, -20, 20), boundary="wall", **kw)
        st = ParticleState.from_positions(np.array([[-3.0, 0.0], [3.0, 0.0]]), 1.0)
        st.u[:] = [cap, -cap]
        sim = Simulation(sc, st, body_force=lambda s, t: np.sign(-s.x)[:, None] * [6.0, 0.0])
        d, v = math.inf, 0.0
        while sim.t < 12.0 / cap:
            sim.step()
            d = min(d, sim.state.x[1] - sim.state.x[0])  # negative once they have passed
            v = max(v, float(np.hypot(sim.state.u, sim.state.v).max()))
        return d, v

    free, _ = closest(("body_force", "robot_limits"))
    d, v = closest(("repulsive_core", "body_force", "robot_limits"), min_separation=0.5)
    assert free < 0.0, free
    assert d >= 0.5 and v <= cap * (1 + 1e-12), (d, v)


def test_the_core_bounds_the_step_so_a_pair_closes_a_quarter_of_the_distance_at_most():
    st = ParticleState.from_positions(np.array([[0.0, 0.0], [5.0, 0.0]]), 1.0)
    sc = Scene(h=1.3, terms=("repulsive_core", "robot_limits"), speed_cap=2.0, min_separation=0.5, dt=1.0)
    sim = Simulation(sc, st)
    assert sim.next_dt() == pytest.approx(0.25 * 0.5 / (2 * 2.0))
    assert Simulation(sc.replace(terms=("robot_limits",)), st).next_dt() == 1.0  # no core: no such bound


def test_settings_switch_the_core_and_the_lattice_start_on_only_with_a_least_separation():
    hand = perceive(load_image(DATA / "silhouette_five.png"))
    # rest_area None: at 300 particles the 64-pixel silhouette is a few spacings across, where the colony's own
    # spacing grows and the colony starts on the lattice too (tests/test_shapes.py)
    plain = MapperSettings(particles=300, speed_cap=2.0, rest_area=None)
    kept = replace(plain, min_separation=0.5)
    assert "repulsive_core" not in plain.scene_terms(False) and "repulsive_core" in kept.scene_terms(False)
    disc, lattice = build_plan(hand, plain).start, build_plan(hand, kept).start
    gap = lambda p: float(cKDTree(p).query(p, 2)[0][:, 1].min())  # noqa: E731
    assert gap(disc) < 0.1 and gap(lattice) == pytest.approx(1.3 * math.sqrt(2 / math.sqrt(3)))
    assert len(lattice) == len(disc) and not np.array_equal(build_plan(hand, kept, seed=1).start, lattice)
    with pytest.raises(SettingsError, match=r"'min_separation' \(0.5 spacings\) needs a 'speed_cap'"):
        MapperSettings(min_separation=0.5)
    with pytest.raises(SettingsError, match=r"'min_separation' must be a number in \(0, 1\], got 1.5"):
        MapperSettings(speed_cap=2.0, min_separation=1.5)


def test_a_capped_colony_keeps_half_a_spacing_apart_at_every_step():
    """The balanced field controller on the bundled silhouette, 200 particles, a short schedule, top speed 2:
    with the core and the lattice start no pair comes within 0.5 spacings at any step, the start included
    (the random disc starts with pairs a few hundredths apart), and no particle outruns the cap."""
    hand = perceive(load_image(DATA / "silhouette_five.png"))

    def run(min_separation):
        # rest_area None: the lattice's spacing, at which the colony without the core starts on the random disc
        s = replace(PRESETS["balanced"], particles=200, speed_cap=2.0, min_separation=min_separation, t_gather=0.5,
                    t_branch=1.0, t_extend=2.0, t_end=2.5, rest_area=None)
        run = ColonyRun.for_hand(hand, RunSpec.of("balanced", settings=s, settle_tol=0.0))
        seen = {"d": math.inf, "v": 0.0}

        def watch(sim, t=None, phase=None):
            p = sim.state.positions
            seen["d"] = min(seen["d"], float(cKDTree(p).query(p, 2)[0][:, 1].min()))
            seen["v"] = max(seen["v"], float(np.hypot(sim.state.u, sim.state.v).max()))

        watch(run.sim)
        run.run_schedule(on_step=watch)
        return seen, run.sim.steps

    free, _ = run(None)
    kept, steps = run(0.5)
    assert free["d"] < 0.1 and steps > 50, (free, steps)
    assert kept["d"] >= 0.5 and kept["v"] <= 2.0 * (1 + 1e-12), kept


@pytest.mark.parametrize("args, message", [
    (["--speed-cap", "2", "--min-separation", "2"], "--min-separation must be a number in (0, 1], got 2.0"),
    (["--min-separation", "0.5"], "--min-separation (0.5 spacings) needs a --speed-cap"),
    (["--speed-cap", "2", "--min-separation", "nan"], "--min-separation: expected a positive number, got nan"),
])
def test_a_bad_least_separation_is_one_line_and_nonzero(tmp_path, args, message):
    r = subprocess.run([sys.executable, "-m", "pipeline", "form", str(DATA / "silhouette_five.png"), "--quiet",
                        "--out", str(tmp_path / "out"), *args], capture_output=True, text=True, cwd=ROOT,
                       env=dict(os.environ, PYTHONPATH=str(ROOT)), timeout=120)
    lines = [line for line in r.stderr.splitlines() if line.strip()]
    assert r.returncode != 0 and "Traceback" not in r.stderr and len(lines) == 1 and message in lines[0], r.stderr
    assert not (tmp_path / "out").exists()
