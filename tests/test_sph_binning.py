"""The counting sort of the pair search: the sort of ``neighbours.bin_particles``, the positions gathered."""

import numpy as np
import pytest

from pipeline.sph.binning import bin_gather
from pipeline.sph.neighbours import bin_particles


@pytest.mark.parametrize("n", [0, 1, 3, 2000])
def test_the_sort_is_the_cell_sort_with_positions_gathered(n):
    rng = np.random.default_rng(n)
    x = rng.uniform(-2.0, 12.0, n)  # some past the grid's edges: counted in the edge cells
    y = rng.uniform(-1.0, 9.0, n)
    active = rng.random(n) < 0.9
    grid = (0.0, 0.0, 1.3, 1.3, 8, 6)
    start, order, _ = bin_particles(x, y, active, *grid)
    assert order.size == active.sum()
    got = bin_gather(x, y, active, *grid)
    assert np.array_equal(got[0], start) and np.array_equal(got[1], order)
    assert np.array_equal(got[2], x[order]) and np.array_equal(got[3], y[order])


def test_a_colony_sorted_by_cell_comes_out_as_it_went_in():
    # stable: within a cell the particles keep their memory order, so a sorted colony is not moved
    rng = np.random.default_rng(1)
    x, y = rng.uniform(0, 10, 500), rng.uniform(0, 10, 500)
    grid = (0.0, 0.0, 2.0, 2.0, 5, 5)
    first = bin_gather(x, y, np.ones(500, bool), *grid)[1]
    x, y = x[first], y[first]
    again = bin_gather(x, y, np.ones(500, bool), *grid)[1]
    assert np.array_equal(again, np.arange(500))
