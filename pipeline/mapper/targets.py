"""The targets controller (the baseline): every particle pulled toward its own place on a lattice.

* **Attractors** — every particle is pulled toward its own moving target.
  In *gather* the targets sit at the palm; in *branch* and *extend* each
  finger's particles follow a leader point that runs along the finger's
  skeleton from the palm's edge to the tip, peeling off to their final places
  as it passes them (the paper's fingering and branching); in *converge* the thumb and
  index leaders meet at the contact point; in *hold* a weak pull remains.
* **Body force** — an inward field from the signed distance to the mask
  (zero inside the wall, which sits half a spacing inside the edge, growing
  outside it; sampled bilinearly at the particles) plus linear damping.
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage

from ..sph import Attractors, ParticleState
from .plan import ControlPlan


def _arclength(path: np.ndarray) -> np.ndarray:
    return np.r_[0.0, np.cumsum(np.hypot(*np.diff(path, axis=0).T))]


def _along(path: np.ndarray, s: np.ndarray) -> np.ndarray:
    cum = _arclength(path)
    return np.column_stack([np.interp(s, cum, path[:, 0]), np.interp(s, cum, path[:, 1])])


class TargetsController:
    """Callables ``body_force(state, t)`` and ``attractors(state, t)`` for one plan (``control = "targets"``)."""

    #: The SPH terms a scene under this controller switches on.
    TERMS = ("pressure", "artificial_viscosity", "body_force", "attractors")

    @classmethod
    def scene_terms(cls, settings, converge: bool, terms: tuple[str, ...] | None = None) -> tuple[str, ...]:
        """``terms``, default :data:`TERMS` (every particle has an attractor: its own place)."""
        return cls.TERMS if terms is None else tuple(terms)

    def __init__(self, plan: ControlPlan):
        if plan.targets is None or plan.region is None:
            raise ValueError("the targets controller needs a plan built with control='targets'")
        self.plan = plan
        g = plan.settings
        self.k_att = g.attract
        self.r_att = g.attract_radius
        self.k_in = g.inward
        self.inset = g.wall_inset
        self.c = g.damping
        self.hold = g.hold_attract
        sdf = plan.sdf
        self._sdf = sdf
        gy, gx = np.gradient(sdf)
        norm = np.maximum(np.hypot(gx, gy), 1e-9)
        self._nx, self._ny = gx / norm, gy / norm
        # where along its finger's path each finger target lies (its arrival arclength)
        self._arrive = np.zeros(plan.n)
        self._length, self._start = [], []
        for k, path in enumerate(plan.paths):
            idx = np.flatnonzero(plan.region == k)
            cum = _arclength(path)
            self._length.append(cum[-1])
            out = np.flatnonzero(np.hypot(*(path - path[0]).T) > plan.palm_radius)
            self._start.append(float(cum[out[0]]) if len(out) else 0.0)  # where the path leaves the palm
            if len(idx) and len(path) > 1:
                dense = _along(path, np.linspace(0, cum[-1], 200))
                d = np.hypot(plan.targets[idx, None, 0] - dense[None, :, 0], plan.targets[idx, None, 1] - dense[None, :, 1])
                self._arrive[idx] = np.linspace(0, cum[-1], 200)[d.argmin(axis=1)]
        self._palm = np.median(plan.targets[plan.region < 0], axis=0) if np.any(plan.region < 0) else \
            plan.targets.mean(axis=0)
        self._all = np.arange(plan.n)

    def retarget(self, plan: ControlPlan, state: ParticleState | None = None) -> "TargetsController":
        """Steer toward ``plan``'s hand from now on (a moving hand's next frame, same ``n`` and ``dx``).

        Every particle needs a new place: ``plan`` must carry targets assigned
        from the particles' current positions (:func:`pipeline.mapper.build.retarget`
        with ``positions=state.positions``); ``state`` is only checked against it.
        """
        if state is not None and state.n != plan.n:
            raise ValueError(f"retarget: the colony has {state.n} particles, the plan {plan.n}")
        self.__init__(plan)
        return self

    def progress(self, t: float) -> float:
        """Leader progress 0..1 along the fingers: 0 in gather, ramping through branch and extend."""
        p = self.plan
        t0 = p.phase("gather").end
        t1 = p.phase("extend").end
        return float(np.clip((t - t0) / max(t1 - t0, 1e-9), 0.0, 1.0))

    def targets_at(self, t: float) -> np.ndarray:
        p = self.plan
        phase = p.phase_at(t)
        tg = p.targets.copy()
        if phase == "gather":
            return np.where(p.region[:, None] < 0, tg, self._palm)
        s = self.progress(t)
        for k, path in enumerate(p.paths):
            idx = np.flatnonzero(p.region == k)
            if not len(idx) or len(path) < 2:
                continue
            lead = self._start[k] + s * (self._length[k] - self._start[k])
            waiting = idx[self._arrive[idx] > lead]
            if len(waiting):
                tg[waiting] = _along(path, np.full(len(waiting), lead))
        return tg

    def attractors(self, state: ParticleState, t: float) -> Attractors:
        phase = self.plan.phase_at(t)
        k = self.k_att * (self.hold if phase == "hold" else 1.0)
        return Attractors(self.targets_at(t), k, self.r_att, self._all)

    def body_force(self, state: ParticleState, t: float) -> np.ndarray:
        dx = self.plan.dx
        # world -> pixel coordinates for sampling the grids
        xs, ys = state.x * dx, state.y * dx
        coords = [ys, xs]
        phi = ndimage.map_coordinates(self._sdf, coords, order=1, mode="nearest")
        nx = ndimage.map_coordinates(self._nx, coords, order=1, mode="nearest")
        ny = ndimage.map_coordinates(self._ny, coords, order=1, mode="nearest")
        push = self.k_in * np.clip(phi + self.inset, 0.0, 3.0)
        f = np.column_stack([-push * nx - self.c * state.u, -push * ny - self.c * state.v])
        return f
