"""One SPH run: a scene, a particle state, and the controller's inputs.

Examples
--------
>>> import numpy as np
>>> from pipeline.sph import Scene, Simulation, ParticleState, lattice
>>> pos = lattice((0, 10, 0, 10), 1.0)
>>> scene = Scene(h=1.3, terms=("pressure", "body_force"), box=(-50, 50, -50, 50))
>>> sim = Simulation(scene, ParticleState.from_positions(pos, 1.0), body_force=np.array([2.0, 0.0]))
>>> sim.run(10)
>>> bool(sim.state.centroid()[0] > 5.0)
True
"""

from __future__ import annotations

import math
from contextlib import contextmanager
from typing import Callable

import numba
import numpy as np

from ..errors import SceneError, SimulationDiverged
from . import equations as eq
from .integrator import apply_boundaries, drift, extremes, kick, stable_dt
from .kernels import gradient_scale, kernel_alpha, kernel_id, kernel_wf
from .boundary import wall_tables
from .neighbours import NeighbourSearch
from .order import CellOrder
from . import pairs
from .pairs import PairList, PairSearch
from .scene import Scene
from .state import AttractorInput, Attractors, BodyForce, ParticleState
from .terms import REGISTRY, core_parameters

_BOUNDARY_CODE = {"open": 0, "wall": 1, "periodic": 2}
#: A fixed step this many times above the stability bound (at Courant number 1) is refused.
UNSTABLE_FACTOR = 4.0
#: With ``threads=None`` a colony of fewer particles steps on one thread: below about 5000 particles
#: waking the thread pool for each parallel pass costs what the second core saves (balanced, 2000
#: particles: 0.42-0.44 s on one thread or two), and one thread is the better neighbour on a busy
#: machine. From 8000 on two threads are 20-40 % faster (warm ``imitate(..., particles=N)`` runs under
#: ``NUMBA_NUM_THREADS=1`` and ``2``, measured before this limit existed; ``Simulation(threads=2)`` repeats them).
SERIAL_BELOW = 5000

#: Whether a step on several threads walks the pair list (its cell rows coloured, :mod:`.pairs`)
#: rather than the padded rows (:mod:`.neighbours`); chosen by ``benchmarks/bench_sph.py``.
PAIRS_ON_THREADS = True
#: With ``sort_every=None`` a colony of at least this many particles is kept sorted by cell in memory
#: (:mod:`.order`); a smaller one fits the caches in any order (see docs/speed.md).
SORT_ABOVE = 5000
#: ... re-sorted every this many steps (docs/speed.md: the measurement behind both numbers).
SORT_EVERY = 20
#: The simulation's own per-particle arrays, permuted with the particles (a term adds its ``Term.arrays``).
PER_PARTICLE = ("ax", "ay", "c", "exx", "exy", "eyy")


class Simulation:
    """Drive a particle colony under a :class:`Scene`.

    Parameters
    ----------
    scene : Scene
        What to model. Only its switched-on terms are compiled and computed.
    state : ParticleState
        Initial particles (copied).
    body_force : array (2,) or (n, 2), or callable ``f(state, t) -> (n, 2)``
        Required when the scene's ``body_force`` term is on, refused otherwise.
    attractors : Attractors or callable ``f(state, t) -> Attractors``
        Required when the ``attractors`` term is on, refused otherwise.
    boundary : array (n, 3), or callable ``f(state, t) -> (n, 3)``
        Each particle's distance from a wall the kernel sees (positive on the fluid's side) and
        the wall's unit normal pointing out of the fluid, ``(d, nx, ny)``. Required when the
        ``wall_boundary`` term is on, refused otherwise (see :mod:`.boundary`).
    threads : int, optional
        Threads of the compiled passes (capped at numba's); by default one below
        :data:`SERIAL_BELOW` particles and numba's current number above. A step on one thread
        walks each neighbouring pair once (:mod:`.pairs`; with a Verlet skin, refreshed from kept
        candidates), and so does a step on several (the cell rows coloured;
        :data:`PAIRS_ON_THREADS`; else each particle's padded row, :mod:`.neighbours`): the same
        sums to round-off.
    sort_every : int, optional
        Re-sort the particles by cell in memory every this many steps (0: never); by default
        :data:`SORT_EVERY` from :data:`SORT_ABOVE` particles on, else never.

    Notes
    -----
    Sorted or not, :attr:`state` read from outside shows the particles in the order they were
    given (a copy refreshed on each read; what is written into it is taken by the next step), and
    the callables ``body_force`` and ``attractors`` are given and answer in that order too.
    Inside a step, where the terms' passes run, :attr:`state` is :attr:`working_state`: the
    particles as they lie in memory, slot ``k`` holding particle :attr:`ids` ``[k]``; so are
    the per-particle arrays ``ax, ay, c, exx, exy, eyy``.
    """

    def __init__(self, scene: Scene, state: ParticleState, body_force: BodyForce | None = None,
                 attractors: AttractorInput = None, threads: int | None = None, sort_every: int | None = None,
                 boundary=None):
        if threads is not None and int(threads) < 1:
            raise ValueError(f"threads must be >= 1, got {threads}")
        if sort_every is not None and int(sort_every) < 0:
            raise ValueError(f"sort_every must be >= 0, got {sort_every}")
        self.threads = None if threads is None else int(threads)
        self.scene = scene
        inputs = {"body_force": body_force, "attractors": attractors, "boundary": boundary}
        for term in REGISTRY:
            if term.input is None:
                continue
            given = inputs[term.input]
            if scene.has(term.name) and given is None:
                raise SceneError(f"term {term.name!r} is on but no {term.input} was given")
            if not scene.has(term.name) and given is not None:
                raise SceneError(f"a {term.input} was given but the scene's term {term.name!r} is off")
        #: the switched-on terms, in the order a step computes them
        self.terms = tuple(t for t in REGISTRY if scene.has(t.name))
        self._limits = tuple(t.limit for t in self.terms if t.limit is not None)
        self._moves = tuple(t.move for t in self.terms if t.move is not None)
        self._stepping = False  # inside a step, ``state`` is the sorted one
        self._st = ParticleState(state.x, state.y, state.u, state.v, state.m, state.rho, state.p, state.active,
                                 state.mobile)
        self.body_force = body_force
        self.attractors = attractors
        self.boundary = boundary
        self.wall = None  # the boundary's (d, nx, ny) this step, where the wall_boundary term is on
        self._wall_tables = None
        s = scene
        self._kid = kernel_id(s.kernel)
        self._alpha = kernel_alpha(s.kernel, s.h, s.renormalise_kernel)
        self._w0 = kernel_wf(self._kid, 0.0, self._alpha, s.h)[0]
        self.neighbours_w0 = self._w0
        self.periodic = tuple(b == "periodic" for b in s.boundary)
        self.lengths = (s.box[1] - s.box[0], s.box[3] - s.box[2])
        self.search = NeighbourSearch(self._kid, s.h, self._alpha, s.box, self.periodic,
                                      gradient_scale(s.kernel, s.renormalise_kernel), s.skin)
        pair = tuple(t.name for t in self.terms if t.pair)
        self._forces = eq.force_pass(pair, *self.periodic) if pair else None
        core = core_parameters(s) if s.has("repulsive_core") else (0.0, 0.0)
        self._params = (s.mu, s.h, s.alpha_pi, s.beta_pi, *self.lengths, *core)
        #: the search into a pair list, each pair once (:mod:`.pairs`), with the scene's Verlet skin
        self.pair_search = PairSearch(self._kid, s.h, self._alpha, s.box, self.periodic,
                                      gradient_scale(s.kernel, s.renormalise_kernel), s.skin, particles=state.n)
        #: the pair list's force pass, on one thread and on several
        self._pair_forces = (pairs.pair_force_pass(pair), pairs.pair_force_pass(pair, True)) if pair else None
        n = self._st.n
        self.sort_every = int(SORT_EVERY if n >= SORT_ABOVE else 0) if sort_every is None else int(sort_every)
        self.order = CellOrder(self.search.grid)
        self._fixed: dict[str, object] = {}  # fixed inputs put in memory order, until the next sort
        self.ax, self.ay = np.zeros(n), np.zeros(n)
        self.c = np.zeros(n)
        self.exx, self.exy, self.eyy = np.zeros(n), np.zeros(n), np.zeros(n)
        for term in self.terms:
            for name in term.arrays:
                setattr(self, name, np.zeros(n))
        self.t = 0.0
        self.steps = 0
        self.escaped = 0
        self.dt = 0.0
        self.neighbours_mean = 0.0
        self._bcodes = tuple(_BOUNDARY_CODE[b] for b in s.boundary)
        st = self._st
        self.escaped += apply_boundaries(st.x, st.y, st.u, st.v, st.active, *s.box, *self._bcodes)
        self._sort_if_due()
        with self._thread_count():
            self._accelerate()
        self.order.changed()
        self._check()

    # ------------------------------------------------------------------ memory order
    @property
    def state(self) -> ParticleState:
        """The particles: in the order given when read from outside, in memory order inside a step."""
        if self._stepping:
            return self._st
        return self.order.unsorted(self._st)

    @property
    def working_state(self) -> ParticleState:
        """The particles as they lie in memory (sorted by cell; slot ``k`` is particle ``ids[k]``)."""
        return self._st

    @property
    def ids(self) -> np.ndarray:
        """The original index of the particle in each memory slot."""
        return np.arange(self._st.n) if self.order.ids is None else self.order.ids.copy()

    def _sort_if_due(self) -> None:
        """Every :attr:`sort_every` steps, reorder every per-particle array by cell."""
        if not self.sort_every or self.steps % self.sort_every:
            return
        names = PER_PARTICLE + tuple(a for t in self.terms for a in t.arrays)
        perm = self.order.sort(self._st, {name: getattr(self, name) for name in names})
        self._fixed.clear()
        self.search.forget()  # kept candidate lists name the old slots
        if self.pair_search is not None:
            self.pair_search.renumber(perm)

    def _memory_order(self, key: str, value):
        """A fixed per-particle input (``(n, 2)`` forces, attractor targets) in memory order, kept until the next sort."""
        if self.order.ids is None:
            return value
        if key not in self._fixed:
            if isinstance(value, Attractors):
                value = Attractors(value.points, value.strength, value.radius, self.order.to_memory(value.target))
            else:
                value = self.order.to_memory(value)
            self._fixed[key] = value
        return self._fixed[key]

    @contextmanager
    def _thread_count(self):
        """Run the compiled passes inside on :attr:`threads` threads (see :data:`SERIAL_BELOW`)."""
        before = numba.get_num_threads()
        if self.threads is not None:
            want = min(self.threads, numba.config.NUMBA_NUM_THREADS)
        else:
            want = 1 if self._st.n < SERIAL_BELOW else before
        if want == before:
            yield
            return
        numba.set_num_threads(want)
        try:
            yield
        finally:
            numba.set_num_threads(before)

    # ------------------------------------------------------------------ physics
    def _accelerate(self) -> None:
        """Density, then each switched-on term: its per-particle pass, the pair loop, the added forces."""
        st = self._st
        self.order.changed()  # densities, pressures, ... change: the public copy is refreshed when next read
        # the passes walk each pair once (on several threads, if PAIRS_ON_THREADS), or each particle's padded row
        if self.pair_search is not None and (PAIRS_ON_THREADS or numba.get_num_threads() == 1):
            nl = self.pair_search.build(st.x, st.y, st.active)
        else:
            nl = self.search.build(st.x, st.y, st.active)
        self.neighbours_mean = nl.mean
        if isinstance(nl, PairList):
            pairs.density(st.m, self._w0, nl, st.rho)
        else:
            eq.summation_density(st.m, self._w0, nl.index, nl.w, nl.count, st.rho)
        self.pair_velocity = (st.u, st.v)  # a term's pass may replace it (no-slip walls)
        self._stepping = True
        try:
            self._terms_and_forces(nl)
        finally:
            self._stepping = False
        inactive = ~st.active
        self.ax[inactive] = 0.0
        self.ay[inactive] = 0.0

    def _terms_and_forces(self, nl) -> None:
        st = self._st
        for term in self.terms:
            if term.prepare is not None:
                term.prepare(self, nl)
        if self._forces is not None:
            u, v = self.pair_velocity
            fields = (st.p, self.c, self.exx, self.exy, self.eyy)
            if isinstance(nl, PairList):
                lists = (nl.rows, nl.off, nl.end, nl.j, nl.f, nl.dx, nl.dy)
                threads = numba.get_num_threads() > 1
                self._pair_forces[threads]((u, v, st.m, st.rho), fields, self._params[:4] + self._params[6:],
                                           lists + nl.colours if threads else lists, self.ax, self.ay)
            else:
                self._forces((st.x, st.y, u, v, st.m, st.rho), fields, self._params, nl.index, nl.f, nl.count,
                             self.ax, self.ay)
        else:
            self.ax.fill(0.0)
            self.ay.fill(0.0)
        for term in self.terms:
            if term.add is not None:
                term.add(self)

    def body_force_now(self) -> np.ndarray:
        """The body force per particle at the current time, shape ``(n, 2)``, in memory order."""
        bf = self.body_force
        f = bf(self.order.unsorted(self._st, handed=False), self.t) if callable(bf) else bf
        f = np.asarray(f, dtype=float)
        n = self._st.n
        if f.shape == (2,):
            return np.broadcast_to(f, (n, 2))
        if f.shape != (n, 2):
            raise SceneError(f"body force must have shape (2,) or ({n}, 2), got {f.shape}")
        return self.order.to_memory(f) if callable(bf) else self._memory_order("body_force", f)

    def boundary_now(self) -> np.ndarray:
        """The wall distance and normal per particle at the current time, ``(n, 3)``, in memory order."""
        fn = self.boundary
        b = fn(self.order.unsorted(self._st, handed=False), self.t) if callable(fn) else fn
        b = np.asarray(b, dtype=float)
        if b.shape != (self._st.n, 3):
            raise SceneError(f"boundary must have shape ({self._st.n}, 3) (distance, normal x, normal y), got {b.shape}")
        return self.order.to_memory(b) if callable(fn) else self._memory_order("boundary", b)

    def wall_tables(self) -> tuple[np.ndarray, np.ndarray, float]:
        """The scene kernel's wall tables ``(Gamma, L, step)`` (:func:`.boundary.wall_tables`), made once."""
        if self._wall_tables is None:
            self._wall_tables = wall_tables(self._kid, self._alpha, self.scene.h)
        return self._wall_tables

    def attractors_now(self) -> Attractors:
        """The attractors at the current time, checked against the particle count; targets in memory order."""
        st = self._st
        fn = self.attractors
        a = fn(self.order.unsorted(st, handed=False), self.t) if callable(fn) else fn
        if not isinstance(a, Attractors) or a.target.size != st.n:
            raise SceneError(f"attractors must be an Attractors with one target per particle ({st.n})")
        if callable(fn):
            return a if self.order.ids is None else Attractors(a.points, a.strength, a.radius,
                                                               self.order.to_memory(a.target))
        return self._memory_order("attractors", a)

    # ------------------------------------------------------------------ time stepping
    def _bounds(self, vmax: float, amax: float, rho_max: float) -> float:
        s = self.scene
        c = 0.0
        # the sound speed limits the step only where a switched-on term uses it (see terms.py)
        if any(t.uses_sound_speed(s) for t in self.terms):
            c = s.sound_speed  # c0; Tait's rises with the density: c = c0 (rho/rho0)^((gamma - 1)/2)
            if s.eos == "tait":
                c *= max(rho_max / s.rho0, 1.0) ** (0.5 * (s.gamma - 1.0))
        nu = sum(t.viscosity(s) for t in self.terms)
        return min([stable_dt(s.h, c, vmax, amax, nu, s.cfl), *(t.max_dt(s, vmax) for t in self.terms)])

    def _check(self) -> None:
        st = self._st
        finite, vmax, amax, rmax, _ = extremes(st.x, st.y, st.u, st.v, self.ax, self.ay, st.rho, st.active)
        self._vmax, self._amax, self._rmax = vmax, amax, rmax
        if not finite:
            self._diverged("velocity/acceleration/density", "became non-finite")
        if vmax > self.scene.max_speed:
            self._diverged("speed", f"reached {vmax:.3g} > max_speed {self.scene.max_speed:.3g}")

    def _diverged(self, quantity: str, what: str) -> None:
        bound = getattr(self, "_last_bound", math.inf)
        if self.dt > bound:
            cause = f"(dt = {self.dt:.3g} is {self.dt / bound:.3g}x the stability bound {bound:.3g})"
        else:
            cause = f"(dt = {self.dt:.3g} within its bound {bound:.3g}; forces or density ratio too extreme)"
        raise SimulationDiverged(self.steps, quantity, f"{what} {cause}")

    def next_dt(self) -> float:
        """The step the next :meth:`step` will take."""
        s = self.scene
        bound = self._bounds(self._vmax, self._amax, self._rmax)
        self._last_bound = bound
        if s.dt_policy == "fixed":
            hard = bound / s.cfl  # the bound itself, at Courant number 1
            if s.dt > UNSTABLE_FACTOR * hard:
                raise SimulationDiverged(self.steps, "time step",
                                         f"dt = {s.dt:.3g} is {s.dt / hard:.3g}x the stability bound {hard:.3g}; "
                                         "the explicit scheme cannot stay stable (use dt_policy = 'cfl')")
            return s.dt
        dt = min(s.dt, bound)
        if dt < 1e-12 * s.dt:
            raise SimulationDiverged(self.steps, "time step",
                                     f"collapsed to {dt:.3g} (max speed {self._vmax:.3g}, "
                                     f"max acceleration {self._amax:.3g}, max density {self._rmax:.3g})")
        return dt

    def step(self, max_dt: float | None = None) -> None:
        """Advance one leapfrog step (no longer than ``max_dt`` if given)."""
        st = self._st
        self.order.take_back(st)  # what a caller wrote into ``state`` since the last step
        self.order.changed()
        dt = self.next_dt()
        if max_dt is not None:
            dt = min(dt, max_dt)
        self.dt = dt
        kickable = st.active & st.mobile
        kick(st.u, st.v, self.ax, self.ay, kickable, 0.5 * dt)
        self._limit()
        drift(st.x, st.y, st.u, st.v, st.active, dt)
        for move in self._moves:
            move(self)
        if not (np.isfinite(st.x).all() and np.isfinite(st.y).all()):
            self._diverged("position", "became non-finite")
        self.escaped += apply_boundaries(st.x, st.y, st.u, st.v, st.active, *self.scene.box, *self._bcodes)
        self.t += dt
        self.steps += 1
        self._sort_if_due()
        with self._thread_count():
            self._accelerate()
        kick(st.u, st.v, self.ax, self.ay, st.active & st.mobile, 0.5 * dt)  # slots may have been re-sorted
        self._limit()
        self.order.changed()
        self._check()

    def _limit(self) -> None:
        """The switched-on terms' limits on the velocities just kicked (a robot's top speed)."""
        for limit in self._limits:
            limit(self)

    def run(self, steps: int, callback: Callable[["Simulation"], bool | None] | None = None) -> None:
        """Advance ``steps`` steps; ``callback(sim)`` after each, returning True stops early."""
        if steps < 0:
            raise ValueError(f"steps must be >= 0, got {steps}")
        for _ in range(int(steps)):
            self.step()
            if callback is not None and callback(self):
                break

    def run_until(self, t_end: float) -> None:
        """Advance until simulated time reaches ``t_end`` (last step shortened to land on it)."""
        while self.t < t_end - 1e-12 * max(1.0, abs(t_end)):
            self.step(max_dt=t_end - self.t)
