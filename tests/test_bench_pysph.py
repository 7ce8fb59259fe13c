"""The side-by-side benchmark with PySPH: both sides build the same scene; without PySPH it says how to get it.

Cheap checks only (no PySPH needed, nothing timed): ``benchmarks/bench_pysph.py`` runs in a
separate venv and rebuilds our scene with numpy alone, so a change to
``pipeline.sph.bench``'s scene that it does not follow is caught here.
"""

from __future__ import annotations

import math

import numpy as np

from benchmark_scripts import load_benchmark
from pipeline.sph.kernels import kernel_value
from pipeline.sph.setup import lattice, lattice_density


def test_pysph_side_builds_our_scene():
    bp = load_benchmark("bench_pysph")
    for n in (400, 2500, 2600):
        pos, side = bp.scene_positions(n)
        s = max(3, int(math.ceil(math.sqrt(n))))
        ours = lattice((0, s, 0, s), 1.0)[:n]
        ours += np.random.default_rng(0).uniform(-0.1, 0.1, ours.shape)
        ours %= s
        assert side == s
        np.testing.assert_array_equal(pos, ours)
    # ours evaluates exp(-q^2) by a polynomial (kernels.exp_neg), to a relative 1e-14
    np.testing.assert_allclose(bp.lattice_rho0(), lattice_density("gaussian", bp.H, 1.0, 1.0), rtol=1e-13, atol=0)
    r = np.linspace(0.0, 3.0, 301)
    np.testing.assert_allclose(bp.truncated_gaussian(r), kernel_value("gaussian", r, bp.H), rtol=1e-13, atol=0)


def test_side_by_side_without_pysph_says_how_to_install(capsys, tmp_path):
    bs = load_benchmark("bench_sph")
    assert bs.side_by_side(None, 400, 1, 1, [1]) is None
    assert bs.side_by_side(tmp_path / "no-python", 400, 1, 1, [1]) is None
    out = capsys.readouterr().out
    assert out.count("make bench-pysph") == 2
    assert bs.pysph_python(str(tmp_path / "x")) == tmp_path / "x"
