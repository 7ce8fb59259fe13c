"""The counting sort of the pair search: serial and in blocks, the sort of ``neighbours.bin_particles``."""

import numpy as np
import pytest

from pipeline.sph.binning import bin_gather, bin_gather_threads
from pipeline.sph.neighbours import bin_particles


@pytest.mark.parametrize("n, blocks", [(0, 2), (1, 2), (3, 8), (2000, 2), (2001, 3)])
def test_both_sorts_are_the_cell_sort_with_positions_gathered(n, blocks):
    rng = np.random.default_rng(n)
    x = rng.uniform(-2.0, 12.0, n)  # some past the grid's edges: counted in the edge cells
    y = rng.uniform(-1.0, 9.0, n)
    active = rng.random(n) < 0.9
    grid = (0.0, 0.0, 1.3, 1.3, 8, 6)
    start, order, _ = bin_particles(x, y, active, *grid)
    assert order.size == active.sum()
    for got in (bin_gather(x, y, active, *grid), bin_gather_threads(x, y, active, *grid, blocks)):
        assert np.array_equal(got[0], start) and np.array_equal(got[1], order)
        assert np.array_equal(got[2], x[order]) and np.array_equal(got[3], y[order])


def test_a_colony_sorted_by_cell_comes_out_as_it_went_in():
    # stable: within a cell the particles keep their memory order, so a sorted colony is not moved
    rng = np.random.default_rng(1)
    x, y = rng.uniform(0, 10, 500), rng.uniform(0, 10, 500)
    grid = (0.0, 0.0, 2.0, 2.0, 5, 5)
    first = bin_gather(x, y, np.ones(500, bool), *grid)[1]
    x, y = x[first], y[first]
    again = bin_gather_threads(x, y, np.ones(500, bool), *grid, 2)[1]
    assert np.array_equal(again, np.arange(500))
