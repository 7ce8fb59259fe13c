"""Build a :class:`~pipeline.mapper.plan.ControlPlan` from a :class:`~pipeline.vision.HandShape`.

1. **Budget** (:func:`budget`): ``n`` particles over the hand's area ``A`` give
   the spacing ``dx`` (pixels) of an ideal lattice of ``n`` places half a spacing
   inside the edge, about ``sqrt(A / n)``, and mass ``m = rho0`` per unit
   area; the narrowest finger must be at least ``MIN_ACROSS`` spacings wide,
   or the plan says so in its notes, and so it does for any part of the shape
   narrower than a spacing (:func:`thin_note`), which no lattice place reaches.
   The field and local controllers' colony takes at least the spacing at which its
   particles at rest cover ``rest_area`` of the shape (:func:`rest_spacing`).
2. **Start** (:func:`~pipeline.mapper.start.start_for`): particles placed at random (seeded)
   in a disc at the palm, moved inwards so that it lies inside the image; with a
   ``min_separation``, or where :func:`rest_spacing` grew the spacing, a hexagonal
   lattice on the same disc instead (:mod:`.start`).
3. **Converge** (:func:`ring_contact`): for the OK/O shapes, the point where
   thumb and index meet (the ring's far side from the palm) and the ring.
4. **Schedule** (:func:`schedule`): gather -> branch -> extend (or converge) -> hold, every
   phase stretched where the fluid must travel farther than the settings' times allow
   (:func:`travel_note`, :mod:`.travel`).
5. **Scene** (:func:`scene_for`): the SPH scene with only the terms the
   controller needs, walls a few spacings outside the image.
6. **Targets** (:func:`assign_targets`, targets controller only): an ideal
   lattice of ``n`` points, labelled palm or finger ``k``, matched to the
   start by a monotone polar matching around the palm (O(n log n)).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..errors import BudgetError, SettingsError
from ..geometry import fast_signed_distance, thin_parts
from ..sph import Scene
from ..vision import HandShape
from .obstacle import OBSTACLE_CFL
from .obstacle import check as check_obstacle
from .obstacle import subtract as subtract_obstacle
from .plan import ControlPlan, Phase, finger_width, ideal_lattice, rest_density, signed_distance
from .settings import _BOUNDS, MapperSettings
from .start import START_SPREAD, start_clear_of, start_disc, start_for, start_lattice  # noqa: F401  (re-exported)
from .travel import stretch, travel

#: The largest budget the settings accept.
_BUDGET_LIMIT = int(_BOUNDS["particles"][1])

#: The narrowest finger should be at least this many particle spacings wide.
MIN_ACROSS = 2.0
#: Walls sit this many smoothing lengths (plus 2 spacings) outside the image.
WALL_MARGIN_H = 4.0
#: Targets controller: finger targets lie beyond this many palm radii from the palm centre ...
FINGER_BEYOND_PALM = 1.25
#: ... and within this many palm radii of their finger's skeleton.
FINGER_NEAR_SKELETON = 0.9


def budget(hand: HandShape, s: MapperSettings) -> tuple[np.ndarray, float, list[str]]:
    """The ideal lattice of the budget (pixels), its spacing ``dx`` and notes on whether it resolves the fingers."""
    targets_px, dx = ideal_lattice(hand.mask, s.particles, inset=s.wall_inset)
    if len(targets_px) < 10:
        raise BudgetError(f"{s.particles} particles give only {len(targets_px)} places inside this hand; "
                          "raise --particles")
    notes = []
    width = finger_width(hand)
    if width / dx < MIN_ACROSS:
        notes.append(f"{len(targets_px)} particles are too few for this hand: the narrowest finger is {width:.1f} px "
                     f"wide, {width / dx:.1f} particle spacings (need {MIN_ACROSS:g}); raise --particles")
    thin = thin_note(hand.mask, dx)
    if thin:
        notes.append(thin)
    return targets_px, dx, notes


def rest_spacing(mask: np.ndarray, n: int, dx: float, s: MapperSettings) -> float:
    """The spacing (pixels) of a colony of ``n`` particles on ``mask``: the lattice's ``dx``, grown where its
    particles at rest would cover less than ``s.rest_area`` of the shape (the field and local controllers: a
    fluid that fills the shape itself; the targets controller's springs keep the lattice's).

    The budget's lattice keeps its places half a spacing inside the edge, so ``n dx**2`` is the
    area less a band along the outline; on a shape a few spacings across (a small budget, a thin
    part) that band is a large share of it, and a fluid of ``n`` unit-area particles would have to
    stretch to fill the shape. The spacing is therefore at least ``sqrt(rest_area A / n)``, ``A``
    the mask's area; on a shape many spacings across (a hand photo at its preset's budget,
    ``n dx**2`` above 0.93 ``A``) it stays the lattice's.

    Examples
    --------
    >>> m = np.zeros((100, 100), np.uint8); m[20:80, 20:80] = 1   # 3600 px
    >>> s = MapperSettings(particles=16)
    >>> round(rest_spacing(m, 16, 12.0, s), 2), rest_spacing(m, 16, 15.0, s)  # sqrt(0.9 * 3600 / 16) = 14.23
    (14.23, 15.0)
    >>> rest_spacing(m, 16, 12.0, MapperSettings(particles=16, control="targets"))
    12.0
    """
    if s.control not in ("field", "local") or s.rest_area is None:
        return dx
    return max(dx, math.sqrt(s.rest_area * np.count_nonzero(mask) / n))


def fill_budget(mask: np.ndarray, width: float) -> int:
    """The particle budget whose spacing puts ``MIN_ACROSS`` spacings across a part ``width`` pixels wide.

    ``n = A (MIN_ACROSS / width)**2``, ``A`` the mask's area: the spacing ``sqrt(A / n)`` is then
    ``width / MIN_ACROSS``, the rule :func:`budget` holds the fingers to.

    Examples
    --------
    >>> m = np.ones((100, 100), np.uint8)
    >>> fill_budget(m, 2.0), fill_budget(m, 1.0)
    (10000, 40000)
    """
    return int(math.ceil(np.count_nonzero(mask) * (MIN_ACROSS / width) ** 2))


def thin_note(mask: np.ndarray, dx: float) -> str | None:
    """A note on the parts of ``mask`` narrower than the spacing ``dx`` (pixels), with the budget that fills them.

    Such a part holds no place of the ideal lattice (none lies half a spacing inside
    its edge) and no cell of the field controller's grid, so the colony leaves it
    empty; the note names it rather than let it drop silently. None where there is none.
    """
    parts = thin_parts(mask, dx)
    if not parts:
        return None
    narrow = min(parts, key=lambda p: p.width)
    need = fill_budget(mask, narrow.width)
    limit = _BUDGET_LIMIT
    fill = f"about {need:,} particles would fill {'it' if len(parts) == 1 else 'them'} (--particles {need})" \
        if need <= limit else f"filling {'it' if len(parts) == 1 else 'them'} would take about {need:,} particles, " \
                              f"over the {limit:,} allowed"
    where = f"{narrow.center[0]:.0f}, {narrow.center[1]:.0f}"
    return (f"{len(parts)} thin part{'s' if len(parts) > 1 else ''} of this shape ({sum(p.area for p in parts)} px) "
            f"{'are' if len(parts) > 1 else 'is'} narrower than a particle spacing ({dx:.1f} px): no particle's place "
            f"lies in {'them' if len(parts) > 1 else 'it'}, and the colony may leave {'them' if len(parts) > 1 else 'it'} "
            f"empty; "
            f"the narrowest is {narrow.width:.1f} px wide, {narrow.length:.0f} px long, at x, y = {where}; {fill}")


def travel_note(s: MapperSettings, mask: np.ndarray, dx: float, start: np.ndarray,
                obstacle: np.ndarray | None = None, outside: bool = False) -> tuple[MapperSettings, str | None]:
    """``s`` with its schedule stretched for the distance the fluid must travel, and a note saying so (or None).

    The travel is :func:`~.travel.travel` from ``start`` (world) over ``mask`` (the way in from an
    ``outside`` start included, round ``obstacle``); the factor :func:`~.travel.stretch` makes the
    branch and extend phases long enough to cover it at ``min(travel_speed, speed_cap)``.
    """
    if s.travel_speed is None:
        return s, None
    far = travel(mask, dx, start, obstacle, outside)
    k = stretch(far, s.t_gather, s.t_extend, s.travel_speed, s.speed_cap)
    if k <= 1.0:
        return s, None
    capped = s.speed_cap is not None and s.speed_cap < s.travel_speed
    speed = s.speed_cap if capped else s.travel_speed
    grown = dataclasses.replace(s, **{t: getattr(s, t) * k for t in ("t_gather", "t_branch", "t_extend", "t_end")})
    return grown, (f"the schedule is stretched {k:.2f} times (to t_end = {grown.t_end:.1f}): the fluid must travel "
                   f"{far:.0f} spacings from its start to the farthest part of the shape"
                   f"{' (the way in included)' if outside else ''}, more than the branch and extend phases "
                   f"({s.t_extend - s.t_gather:g} time units) cover at {speed:g} spacings per time unit"
                   f"{' (the speed cap)' if capped else ''}")


def ring_contact(hand: HandShape, dx: float) -> tuple[np.ndarray | None, np.ndarray | None]:
    """OK/O shapes: ``(contact, ring)`` in world units, else ``(None, None)``.

    Where the vision stage read where thumb and index touch (``hand.contact``, the landmark
    route), that is the contact, and the ring is the hole nearest it or, with no hole seen
    (a ring facing away from the camera), the loop the two fingers close (``hand.ring``).
    Otherwise the ring is the hole nearest the palm, and thumb and index meet on its far side.
    """
    if hand.preshape not in ("ok", "O_ring"):
        return None, None
    if hand.contact is not None:
        contact = np.asarray(hand.contact, float)
        if hand.holes:
            ring = min(hand.holes, key=lambda h: np.hypot(*(h.mean(axis=0) - contact)))
        elif hand.ring is not None:
            ring = np.asarray(hand.ring, float)
        else:
            return None, None
        return contact / dx, np.asarray(ring, float) / dx
    if not hand.holes:
        return None, None
    ring = min(hand.holes, key=lambda h: np.hypot(*(h.mean(axis=0) - hand.palm_center)))
    far = ring[np.argmax(np.hypot(*(ring - hand.palm_center).T))]
    return far / dx, ring / dx


def schedule(s: MapperSettings, converge: bool) -> list[Phase]:
    return [Phase("gather", 0.0, s.t_gather), Phase("branch", s.t_gather, s.t_branch),
            Phase("converge" if converge else "extend", s.t_branch, s.t_extend), Phase("hold", s.t_extend, s.t_end)]


def scene_for(s: MapperSettings, image_shape: tuple[int, int], dx: float, converge: bool) -> Scene:
    """The SPH scene: the controller's terms, Tait pressure clamped at 0, walls round the image."""
    rho0 = rest_density(s.kernel, s.hfac)
    h, w = image_shape
    margin = WALL_MARGIN_H * s.hfac + 2
    return Scene(h=s.hfac, kernel=s.kernel, rho0=rho0, B=s.B * rho0, pressure_floor=0.0, alpha_pi=0.5, beta_pi=1.0,
                 terms=s.scene_terms(converge), cfl=s.cfl, dt=0.2,
                 box=(-margin, w / dx + margin, -margin, h / dx + margin), boundary="wall",
                 speed_cap=s.speed_cap, accel_cap=s.accel_cap, min_separation=s.min_separation,
                 shift=s.shifting, background=s.background)


def assign_targets(hand: HandShape, targets_px: np.ndarray, dx: float, start: np.ndarray,
                   paths: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Targets controller: each start particle's lattice target (world) and region (-1 palm, k finger k)."""
    center = hand.palm_center / dx
    targets = targets_px / dx
    n = len(targets)
    region = np.full(n, -1)
    if paths:
        d = np.stack([np.min(np.hypot(targets[:, None, 0] - p[None, :, 0], targets[:, None, 1] - p[None, :, 1]),
                             axis=1) for p in paths])
        beyond = np.hypot(*(targets - center).T) > FINGER_BEYOND_PALM * hand.palm_radius / dx
        near = d.min(axis=0) < FINGER_NEAR_SKELETON * hand.palm_radius / dx
        region = np.where(beyond & near, d.argmin(axis=0), -1)
    perm = _polar_match(start, targets, center)
    return targets[perm], region[perm]


def _polar_match(start: np.ndarray, targets: np.ndarray, center: np.ndarray) -> np.ndarray:
    """Permutation ``perm`` so that particle ``i`` goes to ``targets[perm[i]]`` (monotone in angle, radius)."""
    n = len(start)
    ang_s = np.arctan2(*(start - center)[:, ::-1].T)
    ang_t = np.arctan2(*(targets - center)[:, ::-1].T)
    rad_s = np.hypot(*(start - center).T)
    rad_t = np.hypot(*(targets - center).T)
    # rotate the seam to the largest angular gap of the targets (usually the wrist)
    st = np.sort(ang_t)
    gaps = np.diff(np.r_[st, st[0] + 2 * np.pi])
    seam = st[int(np.argmax(gaps))] + 0.5 * gaps.max()
    ang_s = (ang_s - seam) % (2 * np.pi)
    ang_t = (ang_t - seam) % (2 * np.pi)
    os_, ot = np.argsort(ang_s, kind="stable"), np.argsort(ang_t, kind="stable")
    bins = max(1, int(math.sqrt(n) / 2))
    edges = np.linspace(0, n, bins + 1).round().astype(int)
    perm = np.empty(n, np.int64)
    for a, b in zip(edges[:-1], edges[1:]):
        ps, pt = os_[a:b], ot[a:b]
        perm[ps[np.argsort(rad_s[ps], kind="stable")]] = pt[np.argsort(rad_t[pt], kind="stable")]
    return perm


def build_plan(hand: HandShape, settings: MapperSettings = MapperSettings(), seed: int = 0,
               obstacle: np.ndarray | None = None, start: tuple[float, float] | None = None) -> ControlPlan:
    """Turn a perceived hand into a control plan for the SPH core.

    ``obstacle`` (a mask of the image's size, nonzero where the colony must not go) is
    taken out of the hand's mask and steered round (:mod:`pipeline.mapper.obstacle`;
    field and local controllers). ``start`` ``(x, y)`` (pixels) moves the start disc
    there from the palm, e.g. to one side of an obstacle.

    Examples
    --------
    >>> import numpy as np, cv2
    >>> from pipeline.vision import perceive
    >>> img = np.zeros((120, 100), np.uint8)
    >>> _ = cv2.circle(img, (50, 80), 22, 255, -1); _ = cv2.rectangle(img, (44, 10), (56, 70), 255, -1)
    >>> plan = build_plan(perceive(img), MapperSettings(particles=300))
    >>> abs(plan.n - 300) <= 3, [p.name for p in plan.schedule], plan.control, plan.targets is None
    (True, ['gather', 'branch', 'extend', 'hold'], 'field', True)
    >>> targets = build_plan(perceive(img), MapperSettings(particles=300, control="targets")).targets
    >>> abs(len(targets) - 300) <= 3
    True
    """
    s = settings
    obstacle = check_obstacle(hand.mask, obstacle)
    if obstacle is not None:
        if s.control == "targets":
            raise SettingsError("an obstacle needs the field or local controller: the targets controller pulls "
                                "each particle straight at its place")
        hand = dataclasses.replace(hand, mask=subtract_obstacle(hand.mask, obstacle))
        s = dataclasses.replace(s, cfl=min(s.cfl, OBSTACLE_CFL))
    targets_px, dx, notes = budget(hand, s)
    n = len(targets_px)
    grown = rest_spacing(hand.mask, n, dx, s)
    # a colony at a grown spacing fills a shape a few spacings across: it starts on the start disc's hexagonal
    # lattice, as robots that keep apart do, since a random pair a few hundredths of a spacing apart kicks one of
    # them out of so small a shape, and outside it meets others far faster than the sound speed (with an
    # obstacle the random disc is redrawn clear of it instead, as before)
    thin_start, dx = grown > dx and obstacle is None, grown
    paths = [f.polyline / dx for f in hand.fingers]
    told = start is not None  # the colony starts where it was told, maybe off the shape
    centre = hand.palm_center if start is None else np.asarray(start, float)
    if centre.shape != (2,) or not np.isfinite(centre).all():
        raise SettingsError(f"the start must be a point (x, y) in pixels, got {start!r}")
    start = start_for(s, n, centre / dx, hand.mask.shape, dx, seed, obstacle, lattice=thin_start)
    s, note = travel_note(s, hand.mask, dx, start, obstacle, outside=told)
    if note:
        notes.append(note)
    contact, ring = ring_contact(hand, dx)
    converge = contact is not None
    targets = region = None
    if s.control == "targets":
        targets, region = assign_targets(hand, targets_px, dx, start, paths)
    return ControlPlan(scene=scene_for(s, hand.mask.shape, dx, converge), settings=s, n=n, dx=dx, start=start,
                       paths=paths, sdf=signed_distance(hand.mask) / dx, mask=hand.mask, schedule=schedule(s, converge),
                       palm_center=hand.palm_center / dx, palm_radius=hand.palm_radius / dx, targets=targets,
                       region=region, notes=notes, contact=contact, ring=ring, obstacle=obstacle,
                       from_outside=told)


def plan_for_mask(mask: np.ndarray, settings: MapperSettings = MapperSettings(), seed: int = 0,
                  obstacle: np.ndarray | None = None, start: tuple[float, float] | None = None) -> ControlPlan:
    """A control plan for a bare binary ``mask`` (nonzero inside), perception skipped: any shape, not only a hand.

    The shape is :meth:`HandShape.from_mask <pipeline.vision.HandShape.from_mask>`: no
    fingers, so no finger drive or finger labels; the colony starts and gathers at the
    mask's deepest point, then the controller (field or targets, ``settings.control``)
    fills the rest. Score it with ``pipeline.scoring.score(plan_shape, colony)`` where
    ``plan_shape`` is the same ``HandShape.from_mask(mask)``, or with an ``obstacle``
    (taken out of the target first, so that the colony gathers at the deepest point of
    what is left) ``HandShape.from_mask(plan.mask)``. ``start``: as :func:`build_plan`.

    Examples
    --------
    >>> import cv2
    >>> m = np.zeros((120, 120), np.uint8)
    >>> _ = cv2.putText(m, "R", (20, 105), cv2.FONT_HERSHEY_SIMPLEX, 3.5, 1, 14)
    >>> plan = plan_for_mask(m, MapperSettings(particles=50))
    >>> abs(plan.n - 50) <= 3, plan.paths, plan.contact is None, plan.notes
    (True, [], True, [])
    """
    obstacle = check_obstacle(mask, obstacle)
    if obstacle is not None:
        mask = subtract_obstacle(mask, obstacle)
    return build_plan(HandShape.from_mask(mask), settings, seed, obstacle=obstacle, start=start)


#: :func:`retarget` notes a hand whose area differs from the colony's by more than this factor.
AREA_NOTE = 1.25


def lattice_of(mask: np.ndarray, n: int, inset: float = 0.0, seed: int = 0,
               sdf: np.ndarray | None = None) -> np.ndarray:
    """Exactly ``n`` lattice points (pixels) inside ``mask``, as :func:`~pipeline.geometry.ideal_lattice` places
    them (``sdf``: the mask's signed distance in pixels, if known), its few extra dropped or missing ones filled
    by seeded, jittered copies."""
    pts, d = ideal_lattice(mask, n, inset=inset, sdf=sdf)
    if len(pts) < 1:
        raise BudgetError("the hand mask holds no lattice point")
    rng = np.random.default_rng(seed)
    if len(pts) > n:
        pts = pts[np.sort(rng.choice(len(pts), n, replace=False))]
    elif len(pts) < n:
        extra = pts[rng.integers(0, len(pts), n - len(pts))] + rng.uniform(-0.25, 0.25, (n - len(pts), 2)) * d
        pts = np.vstack([pts, extra])
    return pts


def retarget(plan: ControlPlan, hand: HandShape, positions: np.ndarray | None = None,
             settings: MapperSettings | None = None) -> ControlPlan:
    """A plan for a new ``hand`` at the colony's own ``n`` and ``dx``: a moving hand's next frame.

    The budget is not redone (the colony keeps its particles and world unit, and
    the plan keeps ``plan.scene`` and ``plan.start``); the paths, signed distance,
    mask, palm, contact/ring and schedule (from ``settings``, default the plan's)
    are the new hand's. Where the hand's area differs from the colony's (``n``
    unit areas) by more than :data:`AREA_NOTE` times, a note says so. Targets
    controller: ``n`` lattice places in the new mask, matched to ``positions``
    (world, default ``plan.start``), the particles' current places, by
    :func:`assign_targets` -- that re-assignment is this controller's cost of a
    new gesture; the field controller needs none.
    """
    s = settings if settings is not None else plan.settings
    if hand.mask.shape != plan.mask.shape:
        raise ValueError(f"retarget: the new hand's image is {hand.mask.shape}, the colony's {plan.mask.shape}")
    n, dx = plan.n, plan.dx
    paths = [f.polyline / dx for f in hand.fingers]
    contact, ring = ring_contact(hand, dx)
    notes = []
    ratio = float(np.count_nonzero(hand.mask)) / (n * dx * dx)
    if not 1 / AREA_NOTE <= ratio <= AREA_NOTE:
        notes.append(f"this hand's area is {ratio:.2f} times the colony's ({n} particles of {dx:.2f} px): at a fixed "
                     f"budget the fluid must {'crowd' if ratio < 1 else 'thin out'} to fit it")
    sdf = fast_signed_distance(hand.mask)
    targets = region = None
    if s.control == "targets":
        pos = plan.start if positions is None else np.asarray(positions, float)
        targets, region = assign_targets(hand, lattice_of(hand.mask, n, s.wall_inset, sdf=sdf), dx, pos, paths)
    return ControlPlan(scene=plan.scene, settings=s, n=n, dx=dx, start=plan.start, paths=paths,
                       sdf=sdf / dx, mask=hand.mask, schedule=schedule(s, contact is not None),
                       palm_center=hand.palm_center / dx, palm_radius=hand.palm_radius / dx, targets=targets,
                       region=region, notes=notes, contact=contact, ring=ring)
