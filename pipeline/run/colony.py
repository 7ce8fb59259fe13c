"""The one runner: :class:`ColonyRun` carries a :class:`~pipeline.run.spec.RunSpec` through the stages.

plan (:func:`~pipeline.mapper.build_plan`) -> controller (:func:`~pipeline.mapper.controller_for`)
-> :class:`~pipeline.sph.Simulation` -> :func:`advance` -> :class:`~pipeline.scoring.Colony` -> scores.
The simulation holds the controller through a :class:`Steer`, so that the same
simulation can be pointed at a new hand (:meth:`ColonyRun.retarget`): ``imitate``
runs the still-image schedule once, ``follow`` re-targets the run at every new
frame's hand. The scene computes only the terms it switches on, and the
controller's inputs follow them: a body force where the scene has the
``body_force`` term, attractors where it has ``attractors``.
"""

from __future__ import annotations

import numpy as np

from ..errors import SimulationDiverged
from ..mapper import ControlPlan, MapperSettings, build_plan, controller_for
from ..mapper.build import retarget as retarget_plan
from ..mapper.build import scene_for
from ..mapper.start import start_for
from ..mapper.control import retarget_controller
from ..scoring import Colony, score
from ..sph import ParticleState, Simulation
from ..vision import HandShape
from .presets import SETTLE_WINDOW
from .spec import MAX_STEPS, RunSpec


def advance(sim: Simulation, plan: ControlPlan, until: float, t0: float = 0.0, steps: int | None = None,
            settle_tol: float = 0.0, on_step=None, land: bool = False, max_steps: int = MAX_STEPS) -> Simulation:
    """Step ``sim`` under ``plan`` until the plan's time ``sim.t - t0`` reaches ``until``: the one runner loop.

    ``steps`` caps ``sim.steps``; ``settle_tol > 0`` stops early in the hold phase
    once the colony has settled: its RMS displacement over a window of
    :data:`~pipeline.run.presets.SETTLE_WINDOW`, per unit time, is below
    ``settle_tol`` spacings (only without ``steps``); ``on_step(sim, t, phase)``
    is called after every step with the plan's time and phase; ``land`` shortens
    the last step to end exactly on ``until``. Without ``steps``, a run whose
    step has fallen so low that the rest would take more than ``max_steps``
    steps raises :class:`SimulationDiverged` naming the step, instead of seeming
    to hang.
    """
    check_t, check_pos = None, None
    end = t0 + until
    while sim.t - t0 < until and (not land or end - sim.t > 1e-9 * max(1.0, abs(end))) \
            and (steps is None or sim.steps < steps):
        sim.step(max_dt=end - sim.t if land else None)
        if steps is None and sim.dt > 0 and sim.steps + (end - sim.t) / sim.dt > max_steps:
            raise SimulationDiverged(sim.steps, "time step",
                                     f"fell to {sim.dt:.3g} at t = {sim.t - t0:.3g}: the remaining {end - sim.t:.3g} "
                                     f"time units would take over {max_steps} steps (forces or gains too stiff "
                                     "for the scene)")
        t = sim.t - t0
        phase = plan.phase_at(t)
        if on_step is not None:
            on_step(sim, t, phase)
        if phase == "hold" and steps is None and settle_tol > 0:
            if check_t is None:
                check_t, check_pos = t, sim.state.positions
            elif t - check_t >= SETTLE_WINDOW:
                pos = sim.state.positions
                rms = float(np.sqrt(np.mean(np.sum((pos - check_pos) ** 2, axis=1))))
                if rms / (t - check_t) < settle_tol:
                    break
                check_t, check_pos = t, pos
    return sim


class Steer:
    """The callables a :class:`Simulation` holds for a whole run: the current controller, with the simulation's
    time shifted to the current plan's (``t - t0``)."""

    def __init__(self, ctrl):
        self.ctrl = ctrl
        self.t0 = 0.0

    def body_force(self, state, t):
        return self.ctrl.body_force(state, t - self.t0)

    def attractors(self, state, t):
        return self.ctrl.attractors(state, t - self.t0)

    def boundary(self, state, t):
        return self.ctrl.boundary(state, t - self.t0)


class ColonyRun:
    """One colony under one :class:`RunSpec`: a plan, its controller and the :class:`Simulation` they steer.

    Parameters
    ----------
    plan : ControlPlan
        The plan the colony starts under (its ``start`` positions, its ``scene``).
    spec : RunSpec, optional
        What decides the run (default: the plan's settings, nothing else changed).
    state : ParticleState, optional
        Start from this state instead of the plan's start disc (a colony carried over).
    ctrl : Controller, optional
        The controller (default: the one the plan names, built for it).
    """

    def __init__(self, plan: ControlPlan, spec: RunSpec | None = None, state: ParticleState | None = None,
                 ctrl=None):
        self.spec = spec if spec is not None else RunSpec(plan.settings)
        self.plan = self.base = plan
        self.ctrl = ctrl if ctrl is not None else controller_for(plan)
        self.steer = Steer(self.ctrl)
        sc = plan.scene
        if state is None:
            state = ParticleState.from_positions(plan.start, sc.rho0)  # unit area each: m = rho0 A / N
        self.sim = Simulation(sc, state, body_force=self.steer.body_force if sc.has("body_force") else None,
                              attractors=self.steer.attractors if sc.has("attractors") else None,
                              boundary=self.steer.boundary if sc.has("wall_boundary") else None)

    @classmethod
    def for_hand(cls, hand: HandShape, spec: RunSpec, obstacle: np.ndarray | None = None,
                 start: tuple[float, float] | None = None) -> "ColonyRun":
        """The run for one still hand: its plan at the spec's budget, from a seeded start disc (at ``start``,
        pixels, if given), steered round ``obstacle`` if given (:func:`~pipeline.mapper.build.build_plan`)."""
        return cls(build_plan(hand, spec.settings, spec.seed, obstacle=obstacle, start=start), spec)

    @classmethod
    def for_sequence(cls, ref: HandShape, first: HandShape, spec: RunSpec) -> "ColonyRun":
        """The run for a moving hand: ``n`` and the world unit from ``ref``, the start disc on ``first``'s palm.

        One scene serves the whole sequence, with the attractors term on wherever the
        controller may need it (OK/O frames); the first plan is ``ref``'s re-targeted at
        ``first`` (the targets controller always re-assigns from the start).
        """
        base = build_plan(ref, spec.settings, spec.seed)
        base.scene = scene_for(spec.settings, ref.mask.shape, base.dx, converge=True)
        base.start = start_for(spec.settings, base.n, first.palm_center / base.dx, first.mask.shape, base.dx,
                               spec.seed)
        plan = base
        if ref is not first or spec.settings.control == "targets":
            plan = retarget_plan(base, first, positions=base.start, settings=spec.settings)
        run = cls(plan, spec)
        run.base = base
        return run

    @property
    def n(self) -> int:
        return self.plan.n

    @property
    def dx(self) -> float:
        return self.plan.dx

    def advance(self, until: float, *, settle_tol: float = 0.0, steps: int | None = None, on_step=None,
                land: bool = False) -> Simulation:
        """Advance under the current plan until its time (since the last :meth:`retarget`) reaches ``until``."""
        return advance(self.sim, self.plan, until, t0=self.steer.t0, steps=steps, settle_tol=settle_tol,
                       on_step=on_step, land=land, max_steps=self.spec.max_steps)

    def run_schedule(self, on_step=None, land: bool = False, steps: int | None = None,
                     settle_tol: float | None = None) -> Simulation:
        """The still-image schedule to the plan's end (``steps`` and ``settle_tol``: the spec's unless given)."""
        return self.advance(self.plan.t_end, steps=self.spec.steps if steps is None else steps,
                            settle_tol=self.spec.settle_tol if settle_tol is None else settle_tol,
                            on_step=on_step, land=land)

    def retarget(self, hand: HandShape, settings: MapperSettings | None = None) -> ControlPlan:
        """Point the colony at ``hand`` (same ``n`` and ``dx``); its plan's time starts now.

        The controller is re-pointed, not rebuilt: the field controller assigns
        nothing, the targets controller re-assigns every particle's place from
        where it is now. ``settings`` give the new plan's schedule (default the base plan's).
        """
        self.plan = retarget_plan(self.base, hand, positions=self.sim.state.positions, settings=settings)
        retarget_controller(self.ctrl, self.plan, self.sim.state)
        self.steer.t0 = self.sim.t
        return self.plan

    def translate(self, d: np.ndarray) -> None:
        """Move every particle by ``d`` (world), no further than keeps the colony inside the scene's box."""
        st, (x0, x1, y0, y1) = self.sim.state, self.sim.scene.box
        a = st.active
        if not a.any():
            return
        m = 0.5  # spacings kept from the walls
        dx = float(np.clip(d[0], x0 + m - st.x[a].min(), x1 - m - st.x[a].max()))
        dy = float(np.clip(d[1], y0 + m - st.y[a].min(), y1 - m - st.y[a].max()))
        st.x[a] += dx
        st.y[a] += dy

    def colony(self, frames: dict | None = None) -> Colony:
        """The colony as it stands (a copy of the state)."""
        st, sc = self.sim.state, self.sim.scene
        return Colony(st.positions, st.velocities, st.rho.copy(), st.m.copy(), sc.h, self.plan.dx, sc.kernel,
                      **({"frames": frames} if frames is not None else {}))

    def scores(self, hand: HandShape, colony: Colony | None = None, ceiling: bool = True) -> dict:
        """The colony scored against ``hand`` (:func:`pipeline.scoring.score`)."""
        return score(hand, colony if colony is not None else self.colony(), ceiling=ceiling)


__all__ = ["ColonyRun", "Steer", "advance"]
