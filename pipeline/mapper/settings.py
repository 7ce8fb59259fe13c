"""The mapper's knobs: :class:`MapperSettings`, validated when made.

Presets (:mod:`pipeline.run.presets`) choose them. Two controllers read them:

* ``control = "field"`` (default): every particle is steered by fields shared
  by all particles (an inward wall, a drive toward the parts of the mask the
  colony does not cover yet, optionally a drive along each finger) and, for
  the OK/O shapes, one attractor point where thumb and index meet. SPH
  pressure spreads the colony evenly. See :mod:`pipeline.mapper.field`.
* ``control = "local"``: decentralised; the field controller with its fill drive
  sensed by each particle from its neighbours within ``sense`` spacings and the
  target image around itself (mean-shift shape assembly). See
  :mod:`pipeline.mapper.local`.
* ``control = "targets"``: every particle is pulled by a spring toward its own
  place on an ideal lattice (the baseline). See :mod:`pipeline.mapper.targets`.

Examples
--------
>>> MapperSettings(particles=500).control
'field'
>>> MapperSettings(hfac=0)
Traceback (most recent call last):
...
pipeline.errors.SettingsError: mapper setting 'hfac' must be a number in [0.3, 10], got 0
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace

from ..errors import SettingsError
from ..sph.kernels import KERNELS  # noqa: F401  (one home: the SPH core's registry; checked below)


def controls() -> tuple[str, ...]:
    """The controllers' names, from the one registry :data:`.control.CONTROLLERS` (read when asked)."""
    from .control import CONTROLLERS

    return tuple(CONTROLLERS)


#: Settings bounds: (low, high, low inclusive). A value outside is refused by name.
_BOUNDS = {
    "particles": (10, 2_000_000, True),
    "hfac": (0.3, 10.0, True),
    "B": (0.0, 1e4, False),
    "cfl": (0.0, 10.0, False),
    "attract": (0.0, 1e4, True),
    "attract_radius": (0.0, 100.0, False),
    "hold_attract": (0.0, 1.0, True),
    "inward": (0.0, 1e4, True),
    "wall_inset": (0.0, 10.0, True),
    "damping": (0.0, 1e3, True),
    "flow_damping": (0.0, 1e3, True),
    "fill": (0.0, 1e4, True),
    "fill_every": (1, 1000, True),
    "cover": (0.0, 2.0, False),
    "field_inset": (0.0, 10.0, True),
    "drive": (0.0, 1e4, True),
    "contact": (0.0, 1e4, True),
    "contact_reach": (0.0, 100.0, True),
    "anneal": (1.0, 100.0, True),
    "sense": (0.5, 50.0, True),
    "speed_cap": (0.0, 1e4, False),
    "accel_cap": (0.0, 1e6, False),
    "min_separation": (0.0, 1.0, False),
    "wall_boundary": (-5.0, 10.0, True),
    "shifting": (0.0, 10.0, True),
    "background": (0.0, 10.0, True),
    "hold_dense": (1.0, 10.0, False),
    "travel_speed": (0.0, 1e4, False),
    "thin_cover": (0.0, 100.0, True),
    "channel_inset": (0.0, 1.0, True),
    "rest_area": (0.0, 1.0, False),
    "wall_clear": (0.0, 10.0, True),
}

#: The phases ``wall_from`` may name, in the schedule's order (``extend`` also stands for ``converge``).
WALL_FROM = ("gather", "branch", "extend", "hold")
#: Robots' limits: None (no cap) or a positive number.
_CAPS = ("speed_cap", "accel_cap", "min_separation", "wall_boundary", "hold_dense", "travel_speed", "rest_area")
#: Settings that count things (a whole number is required, not 10.5) ...
_INTEGERS = ("particles", "fill_every")
#: ... and the schedule's times (numbers, checked for order below).
_TIMES = ("t_gather", "t_branch", "t_extend", "t_end")


@dataclass(frozen=True)
class MapperSettings:
    """Knobs of the mapping. Every value is checked when the settings are made (:class:`SettingsError`).

    Parameters
    ----------
    control : {'field', 'local', 'targets'}
        Which controller steers the colony (see the module docstring).
    particles : int
        The particle budget.
    hfac : float
        Smoothing length in particle spacings.
    kernel : str
        SPH kernel name.
    B, cfl : float
        Tait stiffness (times the rest density) and Courant number.
    t_gather, t_branch, t_extend, t_end : float
        Ends of the schedule's phases: gather -> branch -> extend/converge -> hold.
    damping : float
        Targets controller: linear drag ``-c v``.
    inward : float
        Gain of the inward wall force (per spacing outside the wall).
    attract, attract_radius, hold_attract, wall_inset : float
        Targets controller: spring pull toward each particle's own target,
        its spring zone in spacings, the share kept in hold, and the wall's
        inset in spacings.
    flow_damping : float
        Field controller: linear drag ``-c v`` while the fluid flows (lower than
        the targets controller's: pressure must be able to spread the colony).
    fill : float
        Field controller: acceleration toward the nearest uncovered part of the mask.
    fill_every : int
        Steps between updates of the fill field.
    cover : float
        A grid cell counts as covered where the SPH colour function reaches this.
    field_inset : float
        Field controller: the wall's inset in spacings (the free surface bulges past it).
    drive : float
        Field controller: acceleration along each finger's skeleton, palm to tip,
        in branch and extend (0 switches the field off).
    contact, contact_reach : float
        Field controller, OK/O shapes: pull of the one attractor where thumb and
        index meet, on the particles within ``contact_reach`` spacings of it
        (geodesic, inside the mask), in converge and hold.
    anneal : float
        Field controller: damping multiplier reached at the end of hold, while
        the drives fade out.
    sense : float
        Local controller: the sensing radius in spacings (neighbours and target
        cells farther than this are not seen).
    terms : tuple of str or None
        SPH terms switched on; ``None`` takes the controller's own set.
    background_pressure : bool
        Also switch on the scene's ``background_pressure`` term (a uniform pressure ``p_b = B`` added
        to the equation of state, which evens the colony; see :mod:`pipeline.sph.terms`) wherever
        ``pressure`` is on.
    background : float
        The background pressure's size ``p_b``, in units of ``B`` (the scene's ``background``); read only
        with ``background_pressure``.
    wall_boundary : float or None
        Field and local controllers: a wall the SPH kernel sees (the scene's ``wall_boundary`` term),
        this many spacings inside the mask's edge (less in thin parts, as the field wall); the
        field wall then starts ``BACKSTOP`` spacings beyond it. None: the field wall alone.
    wall_from : {'gather', 'branch', 'extend', 'hold'}
        The phase from which that wall is there (``extend`` stands for ``converge`` too); before
        it the field wall alone holds the colony, as without ``wall_boundary``.
    hold_dense : float or None
        Field and local controllers: while the median particle density is above this many rest
        densities in hold, the hold's fade waits (fill on, damping low): a colony packed into less
        than its area, as after losing a side of it, spreads before it is annealed. None: the
        fade follows the schedule alone.
    image_edge : bool
        Field and local controllers: the fields sampled past the image's edge are continued
        beyond it (the distance to the mask grows with how far out a particle is, the normal
        points out of the image), so the wall brings back a particle that flowed out where the
        hand is cut by the image's edge. False: clamped at the edge (there the wall may not push).
    shifting : float
        The scene's ``shifting`` term (particle shifting, Lind et al. 2012) with this coefficient
        ``A``; 0 leaves it off.
    speed_cap, accel_cap : float or None
        A robot's top speed (spacings per time unit) and top acceleration: where either is
        set, the scene's ``robot_limits`` term caps every particle to it at every step
        (see :mod:`pipeline.sph.terms`). None: no cap (the paper's fluid).
    min_separation : float or None
        A robot's least distance to any other, in spacings (at most 1): where set, the scene's
        ``repulsive_core`` term keeps every pair at least this far apart at every step, its
        strength sized by ``speed_cap`` (required with it), and the colony starts on a hexagonal
        lattice instead of a random disc (:func:`pipeline.mapper.start.start_lattice`). With an
        ``accel_cap`` too, the ``avoidance`` term instead: the core and a brake on approaching
        pairs, served first from the acceleration budget (:mod:`pipeline.sph.avoidance`). None: no core.
    thin_cover : float
        Field controller: where the shape's half-width nearby is under this many spacings (a
        channel of one or two files of particles), a cell counts as covered from a colour of
        ``thin.THIN_COVER`` (0.5) instead of ``cover``, so the fill drive does not chase the dips
        between the files' particles (:func:`pipeline.mapper.thin.cover_levels`). 0: off.
    channel_inset : float
        Field controller: in a channel too narrow for two files of particles (half-width nearby
        under ``thin.CHANNEL``, 1.25 spacings), the wall sits this share of the half-width inside
        the edge, holding the file round the centre line (elsewhere at most ``thin.THIN``, 0.35,
        of it; 0.35 here too gives one rule everywhere). See :func:`pipeline.mapper.thin.wall_inset`.
    rest_area : float or None
        Field and local controllers: the least share of the shape's area that the colony's ``n`` particles
        cover at their rest density. The spacing ``dx`` is that of the ideal lattice held half a
        spacing inside the edge (:func:`~pipeline.mapper.build.budget`), so ``n dx**2`` falls short
        of the area ``A`` by the band along the outline, a large share of a shape only a few
        spacings wide (50 particles on a letter: ``n dx**2`` is 0.5-0.6 ``A``); the fluid must then
        stretch to fill it, and its footprint, sized by ``dx``, misses. Where ``n dx**2`` is below
        ``rest_area A``, ``dx`` grows to ``sqrt(rest_area A / n)`` (:func:`~pipeline.mapper.build.rest_spacing`).
        None: the lattice's spacing.
    wall_clear : float
        Field controller with a ``wall_boundary``: where the shape's half-width nearby is under this
        many spacings (a part narrower than a spacing and a half), the kernel's wall steps out
        past the edge until a particle on the centre line is this far from it, so the wall's
        missing kernel mass does not push the one file of particles out of the part's tips
        (:func:`pipeline.mapper.thin.kernel_wall_inset`). 0: the wall at ``wall_boundary`` everywhere.
    travel_speed : float or None
        The speed, in spacings per time unit, that the schedule's branch and extend phases are
        long enough for: a plan whose fluid must travel farther than ``min(travel_speed,
        speed_cap) * (t_extend - t_gather)`` spacings from its start to the farthest part of
        the shape has every phase stretched to fit, with a note (:mod:`pipeline.mapper.travel`).
        The default is set where no bundled hand photo is stretched at any budget and a thin
        spiral's reach saturates. None: the schedule is kept as set.
    """

    control: str = "field"
    particles: int = 1000
    hfac: float = 1.3
    kernel: str = "gaussian"
    B: float = 4.0
    cfl: float = 0.3
    t_gather: float = 1.5
    t_branch: float = 4.0
    t_extend: float = 9.0
    t_end: float = 14.0
    damping: float = 1.5
    inward: float = 8.0
    attract: float = 20.0
    attract_radius: float = 1.0
    hold_attract: float = 0.3
    wall_inset: float = 0.5
    flow_damping: float = 0.5
    fill: float = 6.0
    fill_every: int = 8
    cover: float = 0.8
    field_inset: float = 1.3
    drive: float = 0.0
    contact: float = 4.0
    contact_reach: float = 4.0
    anneal: float = 4.0
    sense: float = 3.0
    terms: tuple[str, ...] | None = None
    background_pressure: bool = False
    background: float = 1.0
    speed_cap: float | None = None
    accel_cap: float | None = None
    min_separation: float | None = None
    wall_boundary: float | None = None
    wall_from: str = "gather"
    image_edge: bool = False
    hold_dense: float | None = None
    shifting: float = 0.0
    thin_cover: float = 2.5
    channel_inset: float = 0.6
    travel_speed: float | None = 7.0
    rest_area: float | None = 0.9
    wall_clear: float = 0.75

    def __post_init__(self) -> None:
        if self.control not in controls():
            raise SettingsError(f"mapper setting 'control' must be one of {', '.join(controls())}, "
                                f"got {self.control!r}")
        if self.kernel not in KERNELS:
            raise SettingsError(f"mapper setting 'kernel' must be one of {', '.join(KERNELS)}, got {self.kernel!r}")
        if self.wall_from not in WALL_FROM:
            raise SettingsError(f"mapper setting 'wall_from' must be one of {', '.join(WALL_FROM)}, "
                                f"got {self.wall_from!r}")
        if not isinstance(self.image_edge, bool):
            raise SettingsError(f"mapper setting 'image_edge' must be true or false, got {self.image_edge!r}")
        if not isinstance(self.background_pressure, bool):
            raise SettingsError(f"mapper setting 'background_pressure' must be true or false, "
                                f"got {self.background_pressure!r}")
        for f in fields(self):
            v = getattr(self, f.name)
            if f.name in _CAPS and v is None:
                continue
            if f.name in _INTEGERS and (isinstance(v, bool) or not isinstance(v, int)):
                raise SettingsError(f"mapper setting {f.name!r} must be a whole number, got {v!r}")
            if f.name in _TIMES and (isinstance(v, bool) or not isinstance(v, (int, float))):
                raise SettingsError(f"mapper setting {f.name!r} must be a number of time units, got {v!r}")
            if f.name in _BOUNDS:
                lo, hi, inclusive = _BOUNDS[f.name]
                if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) \
                        or (v < lo if inclusive else v <= lo) or v > hi:
                    kind = f"a number in {'[' if inclusive else '('}{lo:g}, {hi:g}]"
                    raise SettingsError(f"mapper setting {f.name!r} must be {kind}, got {v!r}")
        if self.min_separation is not None and self.speed_cap is None:
            raise SettingsError(f"mapper setting 'min_separation' ({self.min_separation!r} spacings) needs a "
                                "'speed_cap': the core that keeps particles apart is sized by the top speed")
        times = (0.0, self.t_gather, self.t_branch, self.t_extend, self.t_end)
        if not all(math.isfinite(t) for t in times) or any(b < a for a, b in zip(times, times[1:])) \
                or self.t_end <= 0 or self.t_end > 1e4:
            raise SettingsError(f"mapper schedule must satisfy 0 <= t_gather <= t_branch <= t_extend <= t_end "
                                f"<= 1e4 with t_end > 0, got {times[1:]}")
        if self.terms is not None:
            from ..sph.scene import TERMS

            bad = [t for t in self.terms if t not in TERMS]
            if bad:
                raise SettingsError(f"mapper setting 'terms' names unknown terms {bad}; known: {', '.join(TERMS)}")
            object.__setattr__(self, "terms", tuple(self.terms))

    def scene_terms(self, converge: bool) -> tuple[str, ...]:
        """The SPH terms this run switches on: the given ``terms``, else the controller's own set.

        The field controller has an attractor only where the shape converges (OK/O)
        and ``contact > 0``, so its ``attractors`` term is on exactly then. With
        ``background_pressure`` the term of that name joins ``pressure``; with a
        ``speed_cap`` or an ``accel_cap``, ``robot_limits`` joins, and with a ``min_separation``,
        ``repulsive_core`` (a pair share, so before the added forces), or with an ``accel_cap`` as
        well ``avoidance`` (the core and a brake, served first from the acceleration cap); with ``wall_boundary``
        the term of that name (where ``pressure`` is on), with ``shifting > 0`` ``shifting``.
        """
        from .control import CONTROLLERS

        terms = CONTROLLERS[self.control].scene_terms(self, converge, self.terms)
        if self.background_pressure and "pressure" in terms and "background_pressure" not in terms:
            terms = tuple(terms) + ("background_pressure",)
        if (self.speed_cap is not None or self.accel_cap is not None) and "robot_limits" not in terms:
            terms = tuple(terms) + ("robot_limits",)
        if self.min_separation is not None:  # under an acceleration cap the core joins the brake, served first
            core = "avoidance" if self.accel_cap is not None else "repulsive_core"
            if core not in terms:
                terms = tuple(terms) + (core,)
        if self.wall_boundary is not None and "pressure" in terms and "wall_boundary" not in terms \
                and getattr(CONTROLLERS[self.control], "KERNEL_WALL", False):  # field and local, not targets
            terms = ("wall_boundary",) + tuple(terms)
        if self.shifting > 0 and "shifting" not in terms:
            terms = tuple(terms) + ("shifting",)
        return terms


def grow_schedule(settings: MapperSettings, reference: int) -> MapperSettings:
    """``settings`` with its schedule stretched for a budget above ``reference`` particles.

    A colony of ``n`` unit-area particles covers a hand ``sqrt(n)`` spacings across,
    so the distance the fluid must travel from the palm to the fingertips, in
    spacings, grows as ``sqrt(n)`` while its speed (set by the fill drive, the
    damping and the sound speed, all per spacing) does not. Every phase's end is
    therefore multiplied by ``sqrt(particles / reference)`` where the budget is
    larger than the ``reference`` the times were set for, and kept below it.

    Examples
    --------
    >>> s = grow_schedule(MapperSettings(particles=8000), 2000)
    >>> s.t_gather, s.t_end
    (3.0, 28.0)
    >>> grow_schedule(MapperSettings(particles=50), 2000).t_end
    14.0
    """
    if isinstance(reference, bool) or not isinstance(reference, int) or reference < 1:
        raise SettingsError(f"grow_schedule: reference must be a whole number of particles >= 1, got {reference!r}")
    k = math.sqrt(settings.particles / reference)
    if k <= 1.0:
        return settings
    return replace(settings, **{t: getattr(settings, t) * k for t in _TIMES})
