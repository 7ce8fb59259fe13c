import numba
import numpy as np
import pytest

from pipeline.sph import ParticleState, Scene, Simulation, lattice
from pipeline.sph.simulation import SERIAL_BELOW


def _run(n_side, threads):
    seen = []

    def force(state, t):  # called inside the step's compiled passes: records the thread count they ran on
        seen.append(numba.get_num_threads())
        return np.tile([0.5, -0.2], (state.n, 1))

    pos = lattice((0, n_side, 0, n_side), 1.0)
    pos += np.random.default_rng(0).uniform(-0.1, 0.1, pos.shape)
    scene = Scene(h=1.3, terms=("pressure", "artificial_viscosity", "viscous_stress", "body_force"), mu=0.1,
                  box=(-20, n_side + 20, -20, n_side + 20))
    sim = Simulation(scene, ParticleState.from_positions(pos, 1.0), body_force=force, threads=threads)
    sim.run(15)
    return sim, seen


@pytest.mark.skipif(numba.config.NUMBA_NUM_THREADS < 2, reason="needs two numba threads")
def test_a_small_colony_steps_on_one_thread_and_gets_the_same_answer():
    before = numba.get_num_threads()
    auto, seen_auto = _run(20, None)  # 400 particles
    two, seen_two = _run(20, 2)
    assert auto.state.n < SERIAL_BELOW
    assert set(seen_auto) == {1} and set(seen_two) == {2}
    assert numba.get_num_threads() == before  # restored after every step
    # one thread walks the pair list row by row, two its cell rows coloured (pairs.py): the same sums
    # in another order, equal to round-off
    np.testing.assert_allclose(auto.state.positions, two.state.positions, rtol=0, atol=1e-11)
    np.testing.assert_allclose(auto.state.rho, two.state.rho, rtol=1e-12)
    assert not np.array_equal(auto.state.rho, two.state.rho)  # the two orders did run
    big, seen_big = _run(72, None)  # 5184 particles: numba's own number of threads
    assert big.state.n >= SERIAL_BELOW and set(seen_big) == {before}


def test_threads_must_be_positive():
    with pytest.raises(ValueError, match="threads must be >= 1"):
        _run(3, 0)
