"""The Verlet skin of the neighbour search: the same pairs as a full search, every step."""

import math

import numpy as np
import pytest

from pipeline.errors import SceneError
from pipeline.sph.kernels import exp_neg, gradient_scale, kernel_alpha, kernel_id
from pipeline.sph.neighbours import NeighbourSearch
from pipeline.sph.scene import Scene
from pipeline.sph.setup import lattice, lattice_density
from pipeline.sph.simulation import Simulation
from pipeline.sph.state import ParticleState


def test_exp_neg_matches_exp_over_the_kernel_support():
    x = np.linspace(0.0, 4.0, 4001)
    got = np.array([exp_neg(v) for v in x])
    assert np.max(np.abs(got - np.exp(-x)) / np.exp(-x)) < 1e-13


def _rows(nl, i):
    n = nl.count[i]
    order = np.argsort(nl.index[i, :n])
    return nl.index[i, :n][order], nl.w[i, :n][order], nl.f[i, :n][order]


@pytest.mark.parametrize("periodic", [(False, False), (True, True), (True, False)])
def test_skin_lists_equal_a_full_search_while_particles_move_and_leave(periodic):
    rng = np.random.default_rng(3)
    box, h = (0.0, 12.0, 0.0, 12.0), 0.5
    n = 500
    x, y = rng.uniform(0, 12, n), rng.uniform(0, 12, n)
    active = np.ones(n, bool)
    kid, a, g = kernel_id("gaussian"), kernel_alpha("gaussian", h), gradient_scale("gaussian")
    full = NeighbourSearch(kid, h, a, box, periodic, g)
    skin = NeighbourSearch(kid, h, a, box, periodic, g, skin=0.4)
    for step in range(60):
        # random walks of 0.02 h a step: the candidates are searched again every few steps
        x = x + rng.normal(0, 0.01, n)
        y = y + rng.normal(0, 0.01, n)
        if periodic[0]:
            x %= 12.0
        if periodic[1]:
            y %= 12.0
        if step == 30:
            active[::7] = False  # particles leave: the kept candidates are stale
        nf, ns = full.build(x, y, active), skin.build(x, y, active)
        assert np.array_equal(nf.count, ns.count)
        for i in range(0, n, 3):
            (jf, wf, ff), (js, ws, fs) = _rows(nf, i), _rows(ns, i)
            assert np.array_equal(jf, js)
            np.testing.assert_allclose(ws, wf, rtol=1e-14)
            np.testing.assert_allclose(fs, ff, rtol=1e-14)
    assert 3 <= skin.rebuilds < 50  # it searched again when needed, and not every step


def test_candidates_are_searched_again_only_past_half_the_skin():
    x, y = np.meshgrid(np.arange(10.0), np.arange(10.0))
    x, y = x.ravel(), y.ravel()
    on = np.ones(100, bool)
    s = NeighbourSearch(0, 1.0, 1 / math.pi, (0, 10, 0, 10), skin=0.4)
    s.build(x, y, on)
    x[5] += 0.19  # under 0.2 h
    s.build(x, y, on)
    assert s.rebuilds == 1
    x[5] += 0.02  # now 0.21 h from where it was searched
    s.build(x, y, on)
    assert s.rebuilds == 2


def test_a_run_with_a_skin_is_the_run_without_one():
    side = 30
    pos = lattice((0, side, 0, side), 1.0) + np.random.default_rng(0).uniform(-0.2, 0.2, (side * side, 2))
    h = 1.3
    base = Scene(h=h, rho0=lattice_density("gaussian", h, 1.0, 1.0), mu=0.1, box=(0, side, 0, side),
                 boundary="periodic", terms=("pressure", "artificial_viscosity", "viscous_stress", "body_force"))
    runs = {}
    for skin in (0.0, 0.3):
        sim = Simulation(base.replace(skin=skin), ParticleState.from_positions(pos % side, 1.0),
                         body_force=np.array([0.5, 0.0]))
        sim.run(80)
        runs[skin] = sim
    assert runs[0.3].search.rebuilds < 80 / 2
    np.testing.assert_allclose(runs[0.3].state.x, runs[0.0].state.x, rtol=0, atol=1e-9)
    np.testing.assert_allclose(runs[0.3].state.u, runs[0.0].state.u, rtol=0, atol=1e-9)


@pytest.mark.parametrize("skin", [-0.1, 1.5, math.nan])
def test_a_skin_outside_zero_to_one_is_refused(skin):
    with pytest.raises(SceneError, match="skin"):
        Scene(h=1.0, skin=skin)
    with pytest.raises(ValueError, match="skin"):
        NeighbourSearch(0, 1.0, 1.0, (0, 10, 0, 10), skin=skin)
