"""Build a :class:`~pipeline.mapper.plan.ControlPlan` from a :class:`~pipeline.vision.HandShape`.

1. **Budget**: ``n`` particles over the hand's area ``A`` give the spacing
   ``dx = sqrt(A / n)`` (pixels) and mass ``m = rho0`` per unit area; the
   narrowest finger must be at least ``MIN_ACROSS`` spacings wide, or the plan
   says so in its notes.
2. **Targets**: an ideal lattice of ``n`` points inside the mask (held half a
   spacing inside the edge so the colour function does not spill out), each
   labelled palm or finger ``k``.
3. **Start**: particles placed at random (seeded) in a disc at the palm.
4. **Assignment**: a monotone polar matching around the palm centre (angle
   bins, then radius within each bin), so the particles facing a finger are
   the ones that branch into it. O(n log n).
5. **Schedule**: gather -> branch -> extend (or converge, for the OK/O shapes
   whose thumb and index tips meet) -> hold.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..sph import Scene
from ..vision import HandShape
from .plan import ControlPlan, Phase, finger_width, ideal_lattice, rest_density, signed_distance

MIN_ACROSS = 2.0


@dataclass(frozen=True)
class MapperSettings:
    """Knobs of the mapping (presets choose them; see :mod:`pipeline.presets`)."""

    particles: int = 1000
    hfac: float = 1.3  # h in particle spacings
    kernel: str = "gaussian"
    B: float = 4.0  # Tait stiffness
    cfl: float = 0.3
    t_gather: float = 1.5
    t_branch: float = 4.0
    t_extend: float = 9.0
    t_end: float = 14.0
    attract: float = 20.0  # attractor pull (acceleration) toward each particle's moving target
    attract_radius: float = 1.0  # spring zone of the pull, in spacings
    hold_attract: float = 0.3  # fraction of the pull kept in the hold phase
    inward: float = 8.0  # inward signed-distance force gain
    wall_inset: float = 0.5  # wall held this many spacings inside the mask edge
    damping: float = 1.5  # linear drag -c v
    terms: tuple[str, ...] = ("pressure", "artificial_viscosity", "body_force", "attractors")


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


def build_plan(hand: HandShape, settings: MapperSettings = MapperSettings(), seed: int = 0) -> ControlPlan:
    """Turn a perceived hand into a control plan for the SPH core.

    Examples
    --------
    >>> import numpy as np, cv2
    >>> from pipeline.vision import perceive
    >>> img = np.zeros((120, 100), np.uint8)
    >>> _ = cv2.circle(img, (50, 80), 22, 255, -1); _ = cv2.rectangle(img, (44, 10), (56, 70), 255, -1)
    >>> plan = build_plan(perceive(img), MapperSettings(particles=300))
    >>> abs(plan.n - 300) <= 3, [p.name for p in plan.schedule]
    (True, ['gather', 'branch', 'extend', 'hold'])
    """
    s = settings
    if s.particles < 10:
        raise ValueError(f"need at least 10 particles, got {s.particles}")
    targets_px, dx = ideal_lattice(hand.mask, s.particles, inset=s.wall_inset)
    n = len(targets_px)
    notes = []
    width = finger_width(hand)
    if width / dx < MIN_ACROSS:
        notes.append(f"{n} particles are too few for this hand: the narrowest finger is {width:.1f} px wide, "
                     f"{width / dx:.1f} particle spacings (need {MIN_ACROSS:g}); raise --particles")
    center = hand.palm_center / dx
    targets = targets_px / dx
    # regions: palm (-1) or the finger whose skeleton is nearest, beyond the palm disc
    paths = [f.polyline / dx for f in hand.fingers]
    region = np.full(n, -1)
    r_palm = 1.25 * hand.palm_radius / dx
    if paths:
        d = np.stack([np.min(np.hypot(targets[:, None, 0] - p[None, :, 0], targets[:, None, 1] - p[None, :, 1]),
                             axis=1) for p in paths])
        beyond = np.hypot(*(targets - center).T) > r_palm
        near = d.min(axis=0) < 0.9 * hand.palm_radius / dx
        region = np.where(beyond & near, d.argmin(axis=0), -1)
    rng = np.random.default_rng(seed)
    radius = 1.3 * math.sqrt(n / math.pi)
    h, w = hand.mask.shape
    # the start disc sits at the palm, moved inwards so that it lies inside the image
    lo, hi = radius, np.array([w, h]) / dx - radius
    start_center = np.where(lo < hi, np.clip(center, lo, hi), np.array([w, h]) / (2 * dx))
    rr = radius * np.sqrt(rng.uniform(0, 1, n))
    th = rng.uniform(0, 2 * np.pi, n)
    start = start_center + np.column_stack([rr * np.cos(th), rr * np.sin(th)])
    perm = _polar_match(start, targets, center)
    targets, region = targets[perm], region[perm]
    contact = None
    converge = hand.preshape in ("ok", "O_ring") and bool(hand.holes)
    if converge:
        ring = min(hand.holes, key=lambda h: np.hypot(*(h.mean(axis=0) - hand.palm_center)))
        far = ring[np.argmax(np.hypot(*(ring - hand.palm_center).T))]
        contact = far / dx
    schedule = [Phase("gather", 0.0, s.t_gather), Phase("branch", s.t_gather, s.t_branch),
                Phase("converge" if converge else "extend", s.t_branch, s.t_extend), Phase("hold", s.t_extend, s.t_end)]
    rho0 = rest_density(s.kernel, s.hfac)
    margin = 4 * s.hfac + 2
    # walls a few spacings outside the image: nothing escapes, and the inward force brings strays back
    scene = Scene(h=s.hfac, kernel=s.kernel, rho0=rho0, B=s.B * rho0, pressure_floor=0.0, alpha_pi=0.5, beta_pi=1.0,
                  terms=s.terms, cfl=s.cfl, dt=0.2, box=(-margin, w / dx + margin, -margin, h / dx + margin),
                  boundary="wall")
    sdf = signed_distance(hand.mask) / dx
    gains = {"attract": s.attract, "attract_radius": s.attract_radius, "hold_attract": s.hold_attract,
             "inward": s.inward, "wall_inset": s.wall_inset, "damping": s.damping}
    return ControlPlan(scene=scene, n=n, dx=dx, start=start, targets=targets, region=region, paths=paths, sdf=sdf,
                       schedule=schedule, t_end=s.t_end, gains=gains, notes=notes, contact=contact,
                       palm_radius=hand.palm_radius / dx)
