"""The physics terms a scene can switch on, each declared once.

A :class:`Term` says everything the core needs to know about one term: the
per-particle pass it runs before the pair loop (an equation of state, a strain
rate), whether it adds a share to the compiled pair loop
(:func:`~pipeline.sph.equations.force_pass`), the acceleration it adds after it
(a body force, attractors), the input a :class:`~pipeline.sph.simulation.Simulation`
must be given for it, and what it asks of the time step. :data:`REGISTRY` is the
one list; :data:`~pipeline.sph.scene.TERMS`, the simulation's step, its input
checks and its step bound are all read from it, so a term that is off is never
computed and costs nothing.

Adding a term touches two files: its equation in :mod:`.equations` (a pair share
is one inline function and one line of :func:`~pipeline.sph.equations.pair_accel`,
which both the padded and the pair-list force passes call) and its :class:`Term` here.

Examples
--------
>>> [t.name for t in REGISTRY if t.pair]
['pressure', 'artificial_viscosity', 'viscous_stress', 'repulsive_core']
>>> REGISTRY_BY_NAME["body_force"].input
'body_force'
>>> REGISTRY_BY_NAME["wall_boundary"].input
'boundary'
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Callable

import numba
import numpy as np

from . import boundary as bd
from . import equations as eq
from . import pairs
from .protocols import TermScene, TermSimulation
from .robot_terms import (CORE_MARGIN, CORE_REACH, CORE_STEP, avoidance_pass, cap_accelerations,  # noqa: F401
                          cap_velocities, core_parameters, core_potential, core_step, needs_a_cap, needs_a_distance,
                          needs_both_caps)

if TYPE_CHECKING:  # pragma: no cover
    from .neighbours import NeighbourList
    from .pairs import PairList


def _never(scene: TermScene) -> bool:
    return False


def _no_viscosity(scene: TermScene) -> float:
    return 0.0


def _no_check(scene: TermScene) -> str | None:
    return None


def _no_step_limit(scene: TermScene, vmax: float) -> float:
    return math.inf


@dataclass(frozen=True)
class Term:
    """One switchable physics term.

    Attributes
    ----------
    name : str
        The name a scene switches it on by.
    equation : str
        Where it comes from (the paper's equation numbers).
    pair : bool
        It adds a share to the compiled pair loop.
    prepare : callable ``(sim, neighbours)`` or None
        A per-particle pass run before the pair loop; ``neighbours`` is the step's padded
        :class:`~pipeline.sph.neighbours.NeighbourList` (on several threads) or its
        :class:`~pipeline.sph.pairs.PairList` (on one), so a pass over neighbours takes both.
    add : callable ``(sim)`` or None
        Adds an acceleration to ``sim.ax, sim.ay`` after the pair loop.
    input : str or None
        The :class:`~pipeline.sph.simulation.Simulation` argument it needs.
    uses_sound_speed : callable ``(scene) -> bool``
        Whether it makes the acoustic limit bind the time step.
    viscosity : callable ``(scene) -> float``
        The kinematic viscosity it adds to the step's viscous limit.
    check : callable ``(scene) -> str or None``
        Why a scene cannot switch it on as configured, or None.
    arrays : tuple of str
        The per-particle arrays it keeps on the simulation from one step to the next, by
        attribute name: they are permuted with the particles when the colony is re-sorted
        in memory (:mod:`.order`).
    limit : callable ``(sim)`` or None
        Run after each half-step kick of the velocities: a limit on them (a top speed).
    max_dt : callable ``(scene, vmax) -> float``
        The longest step the term allows, given the fastest particle's speed now
        (``inf``: no limit of its own); the step is the least of every bound.
    move : callable ``(sim)`` or None
        Run after each drift of the positions: a displacement of its own (particle shifting).
    """

    name: str
    equation: str
    pair: bool = False
    prepare: Callable[[TermSimulation, NeighbourList | PairList], None] | None = None
    add: Callable[[TermSimulation], None] | None = None
    input: str | None = None
    uses_sound_speed: Callable[[TermScene], bool] = _never
    viscosity: Callable[[TermScene], float] = _no_viscosity
    check: Callable[[TermScene], str | None] = _no_check
    arrays: tuple[str, ...] = ()
    limit: Callable[[TermSimulation], None] | None = None
    max_dt: Callable[[TermScene, float], float] = _no_step_limit
    move: Callable[[TermSimulation], None] | None = None


# --------------------------------------------------------------------------- the passes


def background_pressure(scene: TermScene) -> float:
    """The background pressure ``p_b`` the equation of state adds: ``background * B`` (``background * RT rho0``
    for the ideal gas) where the ``background_pressure`` term is on, else 0.

    A uniform ``p_b`` exerts no net force inside an even fluid (the pair sum of ``grad W`` vanishes there),
    but where particles crowd or thin out it pushes them apart or draws them in: the regularising
    pressure of Morris, Fox & Zhu (1997, J. Comput. Phys. 136, 214) and of the transport-velocity
    formulation (Adami, Hu & Adams 2013, J. Comput. Phys. 241, 292). Added before the clamp of
    ``pressure_floor``, it keeps the fluid stiff where it is slightly thinner than at rest, which a
    free-surface colony is over about half its particles (``benchmarks/evenness.py``).
    """
    if not scene.has("background_pressure"):
        return 0.0
    return scene.background * (scene.B if scene.eos == "tait" else scene.RT * scene.rho0)


def _equation_of_state(sim: TermSimulation, nl: NeighbourList) -> None:
    s, st = sim.scene, sim.state
    floor = 0.0 if s.pressure_floor is None else s.pressure_floor
    pb = background_pressure(s)
    if s.eos == "tait":
        eq.tait_pressure(st.rho, s.rho0, s.B, s.gamma, floor, s.pressure_floor is not None, st.p, pb)
    else:
        eq.ideal_gas_pressure(st.rho, s.RT, floor, s.pressure_floor is not None, st.p, pb)


def _sound_speed(sim: TermSimulation, nl: NeighbourList) -> None:
    s, st = sim.scene, sim.state
    if s.alpha_pi <= 0:  # only Monaghan's linear part uses c
        return
    if s.eos == "tait":
        eq.tait_sound_speed(st.rho, s.rho0, s.B, s.gamma, sim.c)
    else:
        sim.c.fill(math.sqrt(s.RT))


def _strain_rate(sim: TermSimulation, nl: NeighbourList | PairList) -> None:
    s, st = sim.scene, sim.state
    u, v = st.u, st.v
    on_pairs = isinstance(nl, pairs.PairList)
    if not st.mobile.all():  # walls: no-slip velocities for the viscous sums
        u, v = np.empty_like(st.u), np.empty_like(st.v)
        if on_pairs:
            pairs.no_slip_velocity(st.u, st.v, st.mobile, nl, u, v)
        else:
            eq.wall_velocity(st.u, st.v, st.mobile, nl.index, nl.w, nl.count, u, v)
        sim.pair_velocity = (u, v)
    if on_pairs:
        pairs.strain_rate(u, v, st.m, st.rho, nl, sim.exx, sim.exy, sim.eyy)
    else:
        eq.strain_rate(st.x, st.y, u, v, st.m, st.rho, nl, sim.lengths[0], sim.lengths[1], *sim.periodic,
                       sim.exx, sim.exy, sim.eyy)


def _add_body_force(sim: TermSimulation) -> None:
    f = sim.body_force_now()
    sim.ax += f[:, 0]
    sim.ay += f[:, 1]


def _add_attractors(sim: TermSimulation) -> None:
    a, st = sim.attractors_now(), sim.state
    eq.attractor_accel(st.x, st.y, a.target, a.points[:, 0].copy(), a.points[:, 1].copy(), a.strength, a.radius,
                       sim.ax, sim.ay)


def _wall_density(sim: TermSimulation, nl: NeighbourList) -> None:
    """The ``wall_boundary`` term's first half: the wall's missing kernel mass joins each density."""
    st = sim.state
    b = sim.boundary_now()
    d, nx, ny = (np.ascontiguousarray(b[:, k]) for k in range(3))
    sim.wall = (d, nx, ny)
    gamma, _, step = sim.wall_tables()
    bd.wall_density(st.rho, sim.scene.rho0, d, gamma, step, st.active)


def _wall_push(sim: TermSimulation) -> None:
    """The ``wall_boundary`` term's second half: the wall fluid's pressure on each particle."""
    st = sim.state
    d, nx, ny = sim.wall
    _, line, step = sim.wall_tables()
    bd.wall_push(st.p, st.rho, d, nx, ny, line, step, st.active, sim.ax, sim.ay)


#: A particle shifts at most this many smoothing lengths in one step.
SHIFT_LIMIT = 0.1


def _shift_prepare(sim: TermSimulation, nl: NeighbourList) -> None:
    """Particle shifting's vectors from the concentration gradient now, applied after the next drift."""
    s, st = sim.scene, sim.state
    with np.errstate(divide="ignore", invalid="ignore"):
        vol = np.where(st.rho > 0, st.m / st.rho, 0.0)
    n = st.n
    c, gx, gy = np.empty(n), np.empty(n), np.empty(n)
    if isinstance(nl, pairs.PairList):  # each pair once
        lists = (nl.rows, nl.off, nl.end, nl.j, nl.w, nl.f, nl.dx, nl.dy)
        if numba.get_num_threads() > 1:  # the cell rows of each colour at once
            bd.pair_concentration_threads(vol, sim.neighbours_w0, *lists, *nl.colours, c, gx, gy)
        else:
            bd.pair_concentration(vol, sim.neighbours_w0, *lists, c, gx, gy)
    else:
        bd.concentration(st.x, st.y, vol, sim.neighbours_w0, nl.index, nl.w, nl.f, nl.count, sim.lengths[0],
                         sim.lengths[1], *sim.periodic, c, gx, gy)
    if s.has("wall_boundary"):  # the wall is fluid to the concentration too
        d, nx, ny = sim.wall
        gamma, line, step = sim.wall_tables()
        bd.wall_concentration(c, gx, gy, d, nx, ny, gamma, line, step, st.active)
    bd.shift_vectors(c, gx, gy, s.shift * s.h * s.h, s.shift_surface, SHIFT_LIMIT * s.h, st.active & st.mobile,
                     sim.shift_x, sim.shift_y)


def _shift_move(sim: TermSimulation) -> None:
    st = sim.working_state  # run from the step, outside the passes: the particles as they lie in memory
    st.x += sim.shift_x
    st.y += sim.shift_y


def _needs_pressure(scene: TermScene) -> str | None:
    if "pressure" not in scene.terms:
        return "term 'background_pressure' is on but 'pressure' is off; it is a share of the equation of state"
    if not scene.background > 0.0:
        return f"term 'background_pressure' is on but background = {scene.background!r}; set background > 0"
    return None


def _needs_mu(scene: TermScene) -> str | None:
    if scene.mu == 0.0:
        return "term 'viscous_stress' is on but mu = 0; set mu > 0 or switch the term off"
    return None


def _needs_pressure_for_wall(scene: TermScene) -> str | None:
    if "pressure" not in scene.terms:
        return "term 'wall_boundary' is on but 'pressure' is off; the wall pushes with the fluid's pressure"
    return None


def _needs_a_shift(scene: TermScene) -> str | None:
    if not scene.shift > 0.0:
        return f"term 'shifting' is on but shift = {scene.shift!r}; set shift > 0"
    return None


REGISTRY: tuple[Term, ...] = (
    # first: its density correction comes before the equation of state
    Term("wall_boundary", "Kulasegaram et al. 2004; Ferrand et al. 2013", prepare=_wall_density, add=_wall_push,
         input="boundary", check=_needs_pressure_for_wall),
    Term("pressure", "Eqs. 6, 9, 10", pair=True, prepare=_equation_of_state,
         uses_sound_speed=lambda s: True),
    # no pass of its own: the equation of state above adds p_b (see background_pressure)
    Term("background_pressure", "Morris, Fox & Zhu 1997", check=_needs_pressure),
    Term("artificial_viscosity", "Eq. 7", pair=True, prepare=_sound_speed,
         uses_sound_speed=lambda s: s.alpha_pi > 0),
    Term("viscous_stress", "Eqs. 6, 8", pair=True, prepare=_strain_rate,
         viscosity=lambda s: s.mu / s.rho0, check=_needs_mu),
    Term("repulsive_core", "a Lennard-Jones core (Monaghan 1994)", pair=True, check=needs_a_distance,
         max_dt=core_step),
    Term("body_force", "Eq. 6 (F)", add=_add_body_force, input="body_force"),
    Term("attractors", "formation control", add=_add_attractors, input="attractors"),
    Term("shifting", "Lind et al. 2012", prepare=_shift_prepare, move=_shift_move, check=_needs_a_shift,
         arrays=("shift_x", "shift_y")),
    # no pair share of the force pass: its own pair pass, kept apart for robot_limits to serve first
    Term("avoidance", "a core and a brake served first (Monaghan 1994; Wang, Ames & Egerstedt 2017; Reynolds 1987)",
         prepare=avoidance_pass, check=needs_both_caps, arrays=("avoid_x", "avoid_y", "avoid_need"),
         max_dt=core_step),
    # last: it caps the sum of every force above
    Term("robot_limits", "a robot's top speed and acceleration (Reynolds 1999)", add=cap_accelerations,
         limit=cap_velocities, check=needs_a_cap),
)
"""Every term, in the order a step computes them."""

REGISTRY_BY_NAME: dict[str, Term] = {t.name: t for t in REGISTRY}
NAMES: tuple[str, ...] = tuple(t.name for t in REGISTRY)

__all__ = ["CORE_MARGIN", "CORE_REACH", "CORE_STEP", "NAMES", "background_pressure", "core_parameters",
           "core_potential", "cap_accelerations", "cap_velocities", "REGISTRY", "REGISTRY_BY_NAME", "Term", "TermScene", "TermSimulation"]
