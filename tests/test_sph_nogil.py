"""Every compiled pass of the SPH core lets go of the GIL, so a thread (perception) can run beside a step."""

from __future__ import annotations

import importlib
import pkgutil

from numba.core.registry import CPUDispatcher

import pipeline.sph
from pipeline.sph import equations as eq
from pipeline.sph import neighbours as nb
from pipeline.sph import pair_refresh, pairs


def _dispatchers():
    for info in pkgutil.iter_modules(pipeline.sph.__path__):
        mod = importlib.import_module(f"pipeline.sph.{info.name}")
        for name, obj in vars(mod).items():
            if isinstance(obj, CPUDispatcher) and obj.__module__ == mod.__name__:
                yield f"{info.name}.{name}", obj
    # the passes compiled per scene
    yield "force_pass", eq.force_pass(eq.PAIR_TERMS, True, False)
    yield "search", nb._search_pass(0, True, True)
    yield "candidates", nb._search_pass(0, False, False, False)
    yield "refresh", nb._refresh_pass(0, True, False)
    yield "pair_forces", pairs.pair_force_pass(eq.PAIR_TERMS)
    yield "pair_search", pairs._pair_search_pass(0, True, False)
    yield "pair_forces_threads", pairs.pair_force_pass(eq.PAIR_TERMS, True)
    yield "pair_search_threads", pairs._pair_search_pass(0, True, False, True)
    yield "pair_candidates", pairs._pair_search_pass(0, True, False, False, False)
    yield "pair_refresh", pair_refresh.refresh_pass(0, True, False)
    yield "pair_refresh_threads", pair_refresh.refresh_pass(0, True, False, True)


def test_every_compiled_pass_is_nogil_and_cached():
    found = dict(_dispatchers())
    assert {"equations.summation_density", "pairs.pair_density", "binning.bin_particles", "integrator.kick",
            "pair_forces", "pair_search", "pairs.pair_density_threads", "boundary.pair_concentration_threads",
            "pair_forces_threads", "pair_search_threads", "pair_refresh", "pair_refresh_threads"} <= set(found)
    held = [name for name, d in found.items() if not d.targetoptions.get("nogil")]
    assert held == []
    uncached = [name for name, d in found.items() if not d._cache.__class__.__name__ == "FunctionCache"]
    assert uncached == []


def test_a_pass_compiled_per_scene_captures_only_constants():
    """numba's cache keys a closure by the pickled values it captures; a captured compiled function
    pickles with an id new in every process, so its pass would be compiled again in every process
    (seconds a command). The passes made per scene capture switches and codes only."""
    held = {}
    for name, d in _dispatchers():
        cells = d.py_func.__closure__ or ()
        bad = [type(c.cell_contents).__name__ for c in cells
               if not isinstance(c.cell_contents, (bool, int, float, str, tuple, type(None)))]
        if bad:
            held[name] = bad
    assert held == {}


def test_the_mappers_compiled_kernels_let_go_of_the_gil_too():
    """The field controller samples its fields and sweeps its distances every step: during ``follow`` the
    thread perceiving the next frame waits on any of them that holds the GIL."""
    import pipeline.mapper

    found = {}
    for info in pkgutil.iter_modules(pipeline.mapper.__path__):
        mod = importlib.import_module(f"pipeline.mapper.{info.name}")
        for name, obj in vars(mod).items():
            if isinstance(obj, CPUDispatcher) and obj.__module__ == mod.__name__:
                found[f"{info.name}.{name}"] = obj
    assert {"fields.sample", "fields.descent"} <= set(found)
    assert [name for name, d in found.items() if not d.targetoptions.get("nogil")] == []
