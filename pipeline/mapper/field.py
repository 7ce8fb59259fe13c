"""The field controller: the fluid forms the hand, with no particle told where to go.

Each particle's control acceleration depends only on its own position and
velocity, the time, and fields shared by all particles (sampled bilinearly
from a :class:`~pipeline.mapper.fields.FieldGrid` half a spacing fine, all
fields in one compiled pass):

* **wall** — an inward push ``inward * clip(phi + inset, 0, 3)`` along the
  mask's inward normal, where ``phi`` is the signed distance to the mask in
  spacings and the wall sits ``field_inset`` spacings inside the edge (the
  fluid's free surface bulges past it), less in thin fingers, and in a channel
  one file wide round its centre line (:func:`wall_inset`);
* **fill** — an acceleration ``fill`` down the geodesic distance (inside the
  mask) to the nearest part of the mask the colony does not cover yet (where
  the SPH colour function is below ``cover``; in thin parts below 0.5, :func:`cover_levels`),
  rebuilt every ``fill_every`` steps. In *gather*
  only the palm counts, so the colony first settles there; from *branch* on,
  the whole hand, so the fluid flows out into the fingers;
* **drive** (off unless ``drive > 0``) — an acceleration along each finger's
  skeleton toward its tip, in branch and extend;
* **damping** ``-c v`` (``flow_damping``), rising to ``anneal * c`` through *hold* while fill and
  drive fade out, so the fluid settles instead of churning.

SPH pressure does the even spreading: with pressure off the fill drive piles
the colony up against the uncovered parts instead of filling them (see
``benchmarks/ablation.py``). For the OK/O shapes one **attractor point**, the
contact where thumb and index meet, pulls the particles within
``contact_reach`` spacings of it (geodesic, inside the mask) in *converge* and
*hold*: the two branches that run round the ring close on it.
"""

from __future__ import annotations

import math

import cv2
import numba
import numpy as np

from ..sph import Attractors, ParticleState
from ..sph.colour import colour_on_grid
from .fields import CELL, FieldGrid, descent, geodesic_distance, sample, unit_gradient
from .obstacle import approach_direction, obstacle_fields, repulsion
from .plan import ControlPlan, signed_distance
from .thin import cover_levels, kernel_wall_inset, wall_inset

#: Fill fades out over this share of the hold phase.
FADE = 0.6
#: The gather phase fills only within this many palm radii of the palm centre.
GATHER_PALM = 1.1
#: Finger cells for the drive lie beyond this many palm radii ...
DRIVE_BEYOND_PALM = 1.1
#: ... and within this many palm radii of their finger's skeleton.
DRIVE_NEAR_SKELETON = 0.9

#: While the hold's fade waits for a compressed colony (``hold_dense``), the fill drive is this many times its own.
WAIT_FILL = 2.0
#: ... and it pulls only toward holes at least this many cells (half spacings) in radius: a morphological opening
#: drops the specks the colour function leaves inside a colony still flowing, so the pull crosses the palm to the
#: side that is really empty instead of stopping at the nearest speck.
WAIT_OPEN = 1
#: With a wall the kernel sees (``wall_boundary``), the field wall starts this many spacings beyond it.
BACKSTOP = 0.5

_PHI, _NX, _NY, _FX, _FY, _DX, _DY, _GC, _INSET = range(9)
_OPSI, _ONX, _ONY = range(9, 12)  # with an obstacle only (:mod:`pipeline.mapper.obstacle`)


@numba.njit(cache=True, nogil=True)
def _control(f, u, v, inward, fill, drive, damping, out):
    """The control acceleration from the sampled fields ``f`` (n, 9) into ``out`` (n, 2), one pass.

    ``a = -inward clip(phi + inset, 0, 3) n + fill grad_fill + drive t - damping v``, evaluated
    term by term in that order (no fused multiply-adds), so it equals the same sum over whole arrays.
    """
    for i in range(u.size):
        push = inward * min(max(f[i, _PHI] + f[i, _INSET], 0.0), 3.0)
        out[i, 0] = -push * f[i, _NX] + fill * f[i, _FX] + drive * f[i, _DX] - damping * u[i]
        out[i, 1] = -push * f[i, _NY] + fill * f[i, _FY] + drive * f[i, _DY] - damping * v[i]


@numba.njit(cache=True, nogil=True)
def _continue_beyond(x, y, width, height, f, dist, nx, ny, sign):
    """For each point past the rectangle ``[0, width] x [0, height]``: ``f[i, dist] += sign r``, ``f[i, nx:ny]`` the
    unit direction out of it, ``r`` its distance from the rectangle (see ``FieldController._beyond_image``)."""
    for i in range(x.size):
        ox = x[i] - min(max(x[i], 0.0), width)
        oy = y[i] - min(max(y[i], 0.0), height)
        if ox == 0.0 and oy == 0.0:
            continue
        r = math.sqrt(ox * ox + oy * oy)
        f[i, dist] += sign * r
        f[i, nx] = ox / r
        f[i, ny] = oy / r


def _bounds(mask: np.ndarray) -> tuple[slice, slice]:
    """The rows and columns of the smallest box holding every true cell of ``mask`` (the whole grid if none)."""
    rows, cols = np.flatnonzero(mask.any(axis=1)), np.flatnonzero(mask.any(axis=0))
    if rows.size == 0:
        return slice(0, mask.shape[0]), slice(0, mask.shape[1])
    return slice(int(rows[0]), int(rows[-1]) + 1), slice(int(cols[0]), int(cols[-1]) + 1)


def _finger_tangents(grid: FieldGrid, paths: list[np.ndarray], palm_c: np.ndarray, palm_r: float,
                     inside: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit tangents (palm -> tip) of the nearest finger skeleton on the finger cells of the grid; 0 elsewhere."""
    tx, ty = np.zeros(grid.shape), np.zeros(grid.shape)
    if not paths:
        return tx, ty
    gx, gy = grid.centres_px(1.0)  # with dx = 1 these are world coordinates
    cells = np.column_stack([gx[inside], gy[inside]])
    best_d = np.full(len(cells), np.inf)
    best_t = np.zeros((len(cells), 2))
    for path in paths:
        if len(path) < 2:
            continue
        seg = np.diff(path, axis=0)
        length = np.maximum(np.hypot(*seg.T), 1e-9)
        tang = seg / length[:, None]
        rel = cells[:, None, :] - path[None, :-1, :]
        along = np.clip(np.einsum("nkd,kd->nk", rel, tang), 0, length[None, :])
        foot = path[None, :-1, :] + along[..., None] * tang[None]
        d = np.hypot(*(cells[:, None, :] - foot).transpose(2, 0, 1))
        k = d.argmin(axis=1)
        dk = d[np.arange(len(cells)), k]
        better = dk < best_d
        best_d[better] = dk[better]
        best_t[better] = tang[k[better]]
    beyond = np.hypot(*(cells - palm_c).T) > DRIVE_BEYOND_PALM * palm_r
    keep = beyond & (best_d < DRIVE_NEAR_SKELETON * palm_r)
    vx, vy = np.zeros(len(cells)), np.zeros(len(cells))
    vx[keep], vy[keep] = best_t[keep, 0], best_t[keep, 1]
    tx[inside], ty[inside] = vx, vy
    return tx, ty


class FieldController:
    """Callables ``body_force(state, t)`` and ``attractors(state, t)`` for one plan (``control = "field"``).

    ``fill_updates`` counts the rebuilds of the fill field and ``last_uncovered``
    the grid cells found uncovered at the last one.
    """

    #: The SPH terms a scene under this controller switches on (``attractors`` only where it converges).
    TERMS = ("pressure", "artificial_viscosity", "body_force", "attractors")
    #: Whether the scene's ``wall_boundary`` term may hold this controller's colony (settings ``wall_boundary``).
    KERNEL_WALL = True

    @classmethod
    def scene_terms(cls, settings, converge: bool, terms: tuple[str, ...] | None = None) -> tuple[str, ...]:
        """``terms`` (default :data:`TERMS`), the attractor kept only for an OK/O shape with ``contact > 0``."""
        keep = converge and settings.contact > 0
        return tuple(t for t in (cls.TERMS if terms is None else terms) if t != "attractors" or keep)

    def __init__(self, plan: ControlPlan):
        self.plan = plan
        s = plan.settings
        self.grid = grid = FieldGrid.over_image(plan.mask.shape, plan.dx, CELL)
        phi = grid.resample(plan.sdf, plan.dx)  # world units (spacings)
        nx, ny = unit_gradient(phi)
        self._inside = np.ascontiguousarray(phi < 0)
        # the fill field is rebuilt only over the box round the hand: outside it the geodesic distance is
        # infinite and the fill direction 0, and the colour there is never asked for
        self._box = _bounds(self._inside)
        inset = wall_inset(phi, s.field_inset, s.channel_inset)
        self._want = phi < -inset  # the cells the colony should cover
        self._wall = None
        if s.wall_boundary is not None:
            # the wall the kernel sees sits wall_boundary spacings inside the edge (less where thin, and outside
            # it where a part is too thin for a particle to keep wall_clear from it); the field wall becomes a
            # backstop beyond it
            kin = kernel_wall_inset(phi, s.wall_boundary, s.channel_inset, s.wall_clear)
            self._wall = np.ascontiguousarray(np.stack([-(phi + kin), nx, ny], axis=-1))
            self._wall_buf = np.zeros((0, 3))
            phases = [p for p in plan.schedule if p.name == s.wall_from or (s.wall_from == "extend" and p.name == "converge")]
            self._wall_start = phases[0].start if phases else 0.0
            self._backstop = kin - BACKSTOP  # the field wall's inset once the kernel's wall is there
            if self._wall_start <= 0.0:
                inset = self._backstop
        cover = cover_levels(phi, s.field_inset, s.cover, s.thin_cover)
        self._cover = cover if np.isscalar(cover) else np.ascontiguousarray(cover[self._box])
        gx, gy = grid.centres_px(1.0)
        self._palm_cells = np.hypot(gx - plan.palm_center[0], gy - plan.palm_center[1]) < GATHER_PALM * plan.palm_radius
        fields = np.zeros((9,) + grid.shape)
        fields[_PHI], fields[_NX], fields[_NY], fields[_INSET] = phi, nx, ny, inset
        if s.drive > 0:
            fields[_DX], fields[_DY] = _finger_tangents(grid, plan.paths, plan.palm_center, plan.palm_radius,
                                                        self._inside)
        fields[_GC] = np.inf
        if plan.contact is not None:
            seed = np.zeros(grid.shape, bool)
            i = min(grid.shape[0] - 1, max(0, int(plan.contact[1] / CELL)))
            j = min(grid.shape[1] - 1, max(0, int(plan.contact[0] / CELL)))
            seed[i, j] = True
            fields[_GC] = geodesic_distance(seed, self._inside | seed, CELL)
        fields[_GC] = np.minimum(fields[_GC], 1e6)
        self.obstacle_hits = 0  # the most particles found inside the obstacle at any step
        self.obstacle_clearance = np.inf  # the smallest distance of a particle from it (spacings) at any step
        ax = ay = None
        if plan.obstacle is not None:
            sd_px = signed_distance(plan.obstacle)
            psi, onx, ony, ax, ay = obstacle_fields(grid, sd_px, plan.dx, phi)
            self._obstacle_sdf = sd_px / plan.dx
        elif plan.from_outside:
            ax, ay = approach_direction(phi < 0, np.ones(grid.shape, bool), CELL)
        if ax is not None:
            # outside the target the wall pushes down the way in (round any obstacle), not straight at the mask
            off = (phi > 0) & ((ax != 0) | (ay != 0))
            fields[_NX][off], fields[_NY][off] = -ax[off], -ay[off]
        if plan.obstacle is not None:
            fields = np.concatenate([fields, np.stack([psi, onx, ony])])
        self._fields = np.ascontiguousarray(np.moveaxis(fields, 0, -1))  # (H, W, F): a cell's fields side by side
        self._buf = np.zeros((0, 9))
        self._calls = 0
        self._fresh = False  # _buf holds this step's samples (set by body_force, used once by attractors)
        self._phase_of_fill = None
        self._hold_wait = 0.0  # time the hold's fade has waited for a compressed colony to spread (hold_dense)
        self._waiting = False
        self._last_t = None
        self.fill_updates = 0
        self.last_uncovered = -1
        self.g = s

    def retarget(self, plan: ControlPlan, state: ParticleState | None = None) -> "FieldController":
        """Steer toward ``plan``'s hand from now on (a moving hand's next frame, same ``n`` and ``dx``).

        The fields are rebuilt from the new mask; no particle holds an assignment,
        so ``state`` is not read. The fill field is rebuilt at the next step.
        """
        updates = self.fill_updates
        self.__init__(plan)
        self.fill_updates = updates
        return self

    # ------------------------------------------------------------------ schedule
    def weights(self, t: float) -> tuple[float, float, float]:
        """``(fill, drive, damping)`` at time ``t``: full until hold, then fading (fill, drive) and rising (damping).

        With ``hold_dense`` the hold's clock stands still while the colony is compressed (see
        :meth:`watch_density`), so the fade waits for a colony that must still spread.
        """
        s, p = self.g, self.plan
        hold = p.phase("hold")
        if t < hold.start:
            drive = 1.0 if p.phase_at(t) in ("branch", "extend", "converge") else 0.0
            return 1.0, drive, s.flow_damping
        if self._waiting:
            return WAIT_FILL, 0.0, s.flow_damping
        x = max(0.0, t - hold.start - self._hold_wait) / max(hold.end - hold.start, 1e-9)
        fade = max(0.0, 1.0 - x / FADE)
        return fade, 0.0, s.flow_damping * (1.0 + (s.anneal - 1.0) * min(1.0, x / FADE))

    # ------------------------------------------------------------------ fields
    def update_fill(self, state: ParticleState, t: float) -> int:
        """Rebuild the fill field from where the particles are now; returns the uncovered cell count."""
        a = state.active
        vol = state.m[a] / np.maximum(state.rho[a], 1e-12)
        rows, cols = self._box
        colour = colour_on_grid(np.column_stack([state.x[a], state.y[a]]), vol, self.plan.scene.h,
                                (rows.stop - rows.start, cols.stop - cols.start),
                                origin=((cols.start + 0.5) * CELL, (rows.start + 0.5) * CELL), step=CELL,
                                kernel=self.plan.scene.kernel)
        covered = colour >= self._cover  # where the SPH colour function says the fluid is there
        want = self._want & self._palm_cells if self.plan.phase_at(t) == "gather" else self._want
        holes = want[rows, cols] & ~covered
        if self._waiting and WAIT_OPEN > 0:
            k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * WAIT_OPEN + 1, 2 * WAIT_OPEN + 1))
            holes = cv2.morphologyEx(holes.astype(np.uint8), cv2.MORPH_OPEN, k).astype(bool)
        dist = geodesic_distance(holes, self._inside[rows, cols], CELL)
        fx, fy = np.zeros(dist.shape), np.zeros(dist.shape)
        descent(dist, fx, fy)
        self._fields[rows, cols, _FX], self._fields[rows, cols, _FY] = fx, fy
        self.fill_updates += 1
        self.last_uncovered = int(holes.sum())
        return self.last_uncovered

    def sampled(self, state: ParticleState) -> np.ndarray:
        """All fields at the particles: ``(n, 9)`` (phi, normal, fill, drive, contact distance, wall inset)."""
        if self._buf.shape[0] != state.n:
            self._buf = np.zeros((state.n, self._fields.shape[-1]))
        sample(self._fields, state.x, state.y, CELL, self._buf)
        return self._buf

    # ------------------------------------------------------------------ controller inputs
    def boundary(self, state: ParticleState, t: float) -> np.ndarray:
        """The wall the kernel sees (``wall_boundary``): each particle's distance from it (spacings, positive
        inside) and its outward unit normal, ``(n, 3)``."""
        if self._wall is None:
            raise ValueError("this controller's settings have no wall_boundary")
        if self._wall_buf.shape[0] != state.n:
            self._wall_buf = np.zeros((state.n, 3))
        if t < self._wall_start:  # not yet: every particle out of the kernel's reach of it
            if not self._wall_buf[0, 0] == np.inf:
                self._wall_buf[:, 0] = np.inf
                self._wall_buf[:, 1:] = 0.0
            return self._wall_buf
        sample(self._wall, state.x, state.y, CELL, self._wall_buf)
        self._beyond_image(state, self._wall_buf, 0, 1, 2, -1.0)
        return self._wall_buf

    def _beyond_image(self, state: ParticleState, f: np.ndarray, dist: int, nx: int, ny: int, sign: float) -> None:
        """Fields sampled past the image's edge (clamped there) continued beyond it: the distance grows by how
        far the particle is out, along the direction out of the image (``sign`` -1: a distance inside)."""
        h, w = self.grid.shape
        _continue_beyond(state.x, state.y, w * CELL, h * CELL, f, dist, nx, ny, sign)

    def watch_density(self, state: ParticleState, t: float) -> None:
        """``hold_dense``: in hold, while the median density is above ``hold_dense`` times the rest density (the
        colony is packed into less than its area, as after losing a side: it has yet to spread), the time since
        the last call is added to the hold's wait, so the fill drive and the low damping stay on."""
        hold = self.plan.phase("hold").start
        self._waiting = False
        if t >= hold:
            a = state.active
            self._waiting = bool(a.any() and np.median(state.rho[a]) > self.g.hold_dense * self.plan.scene.rho0)
            if self._waiting and self._last_t is not None:
                self._hold_wait += t - max(self._last_t, hold)
        self._last_t = t

    def body_force(self, state: ParticleState, t: float) -> np.ndarray:
        self._advance(state, t)
        phase = self.plan.phase_at(t)
        if self._calls % self.g.fill_every == 0 or phase != self._phase_of_fill:
            self.update_fill(state, t)
            self._phase_of_fill = phase
        return self._accelerations(state, t, self._sample_step(state))

    def _advance(self, state: ParticleState, t: float) -> None:
        """The schedule's state at a step: the hold's wait (``hold_dense``) and, once the kernel's wall is up,
        the field wall stepped back behind it."""
        if self.g.hold_dense is not None:
            self.watch_density(state, t)
        if self._wall is not None and t >= self._wall_start and self._backstop is not None:
            self._fields[..., _INSET] = self._backstop  # the kernel's wall is up: the field wall steps back
            self._backstop = None

    def _sample_step(self, state: ParticleState) -> np.ndarray:
        """This step's fields at the particles (:meth:`sampled`), the wall continued past the image's edge."""
        self._calls += 1
        f = self.sampled(state)
        if self.g.image_edge:  # a particle past the image's edge is pushed back in
            self._beyond_image(state, f, _PHI, _NX, _NY, 1.0)
        self._fresh = True
        return f

    def _accelerations(self, state: ParticleState, t: float, f: np.ndarray) -> np.ndarray:
        """Wall, fill, drive and damping from the fields ``f`` sampled at the particles (``(n, 2)``)."""
        s = self.g
        w_fill, w_drive, c = self.weights(t)
        out = np.empty((state.n, 2))
        _control(f, state.u, state.v, float(s.inward), float(w_fill * s.fill), float(w_drive * s.drive), float(c),
                 out)
        if self.plan.obstacle is not None:
            ox, oy = repulsion(f[:, _OPSI], f[:, _ONX], f[:, _ONY], state.u, state.v)
            out[:, 0] += ox
            out[:, 1] += oy
            self.watch_obstacle(state)
        return out

    def watch_obstacle(self, state: ParticleState) -> tuple[int, float]:
        """Count the particles inside the obstacle now and their least clearance (spacings, pixel-exact sdf).

        Called every step with an obstacle; :attr:`obstacle_hits` and :attr:`obstacle_clearance`
        keep the worst over the run. Returns ``(inside now, clearance now)``.
        """
        a = state.active
        h, w = self._obstacle_sdf.shape
        px = np.clip(np.rint(state.x[a] * self.plan.dx).astype(int), 0, w - 1)
        py = np.clip(np.rint(state.y[a] * self.plan.dx).astype(int), 0, h - 1)
        d = self._obstacle_sdf[py, px]
        inside = int(np.count_nonzero(self.plan.obstacle[py, px]))
        clearance = float(d.min()) if d.size else np.inf
        self.obstacle_hits = max(self.obstacle_hits, inside)
        self.obstacle_clearance = min(self.obstacle_clearance, clearance)
        return inside, clearance

    def attractors(self, state: ParticleState, t: float) -> Attractors:
        """The contact point, pulling the particles near it (geodesic) in converge and hold; nobody otherwise."""
        p = self.plan
        if p.contact is None:
            return Attractors(np.zeros((1, 2)), 0.0, 1.0, np.full(state.n, -1))
        on = p.phase_at(t) in ("converge", "hold")
        # the SPH core asks for the body force first, at the same positions: reuse its samples
        f = self._buf if self._buf.shape[0] == state.n and self._fresh else self.sampled(state)
        self._fresh = False
        near = f[:, _GC] < self.g.contact_reach
        target = np.where(on & near, 0, -1)
        return Attractors(p.contact[None, :], self.g.contact, 1.0, target)
