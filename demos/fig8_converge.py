"""Paper Fig. 8: split into two branches, then curve them until their tips meet at one point.

Phases: flow (f = [2, 0]), branch (+-fy across the centre line), converge:
the leading quarter of each branch is pulled by an attractor at one meeting
point ahead of the colony, the way thumb and index tips close in the
"perfect" grasp. Prints each branch tip's final distance to the point.
"""

import numpy as np
from _common import Recorder, finish, parse

from pipeline.sph import Attractors, ParticleState, Scene, Simulation, random_in_box
from pipeline.sph.analysis import clusters

args = parse(__doc__.split("\n")[0])
n = args.particles
side = float(np.sqrt(n))
pos = random_in_box(n, (0, side, 0, side), args.seed)
T_SPLIT, T_CONVERGE, T_END, FY, DRAG = 2.0, 5.0, 12.0, 1.5, 0.5
scene = Scene(h=1.3, B=5.0, pressure_floor=0.0, alpha_pi=0.5,
              terms=("pressure", "artificial_viscosity", "body_force", "attractors"), box=(-500, 2000, -800, 800),
              dt=0.05)
plan = {}


def force(s, t):
    f = np.column_stack([2.0 - DRAG * s.u, -DRAG * s.v])
    if T_SPLIT <= t < T_CONVERGE:
        if "side" not in plan:
            plan["side"] = np.where(s.y > np.median(s.y), 1.0, -1.0)
        f[:, 1] += FY * plan["side"]
    if t >= T_CONVERGE:
        f[:, 0] -= 2.0  # the drive stops: the tips follow their attractor, the rest holds (drag only)
    return f


def attract(s, t):
    if t < T_CONVERGE:
        return Attractors(np.zeros((1, 2)), 0.0, 1.0, np.full(s.n, -1))
    if "point" not in plan:
        plan["point"] = np.array([s.x.max() + 0.5 * side, np.median(s.y)])
        target = np.full(s.n, -1)
        for sign in (1.0, -1.0):
            idx = np.flatnonzero(plan["side"] == sign)
            lead = idx[np.argsort(s.x[idx])[-len(idx) // 4:]]  # the leading quarter: the branch's tip
            target[lead] = 0
        plan["target"] = target
    return Attractors(plan["point"][None, :], 4.0, 2.0, plan["target"])


plan["target"] = np.full(n, -1)
sim = Simulation(scene, ParticleState.from_positions(pos, 1.0), body_force=force, attractors=attract)
rec = Recorder(half_width=1.6 * side, every=5)
rec(sim)
while sim.t < T_END:
    sim.step()
    rec(sim, marks=[tuple(plan["point"])] if "point" in plan else ())
p = plan["point"]
tips = []
for sign in (1.0, -1.0):
    idx = np.flatnonzero(plan["side"] == sign)
    d = np.hypot(sim.state.x[idx] - p[0], sim.state.y[idx] - p[1])
    tips.append(float(np.sort(d)[:10].mean()))
groups = clusters(sim.state.positions, 2 * scene.h, min_size=int(0.05 * n))
finish(args, "fig8_converge", rec, {
    "particles": n, "steps": sim.steps, "t": round(sim.t, 3),
    "tip_to_point": [round(v, 3) for v in tips], "tip_to_point_max": round(max(tips), 3),
    "smoothing_length": scene.h, "branches_connected_at_end": len(groups),
})
