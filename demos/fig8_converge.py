"""Paper Fig. 8: split into two branches, then curve them until their tips meet at one point.

Phases: flow (f = [2, 0]), branch (+-fy across the centre line), converge:
each branch is bent along a circular arc from its root to one meeting point
ahead of the colony (every particle pulled to its place on the arc by its
rank along the branch), so the two tips close in like thumb and index in the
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
T_SPLIT, T_CONVERGE, T_END, FY, DRAG = 2.0, 5.0, 13.0, 1.5, 0.5
scene = Scene(h=1.3, B=5.0, pressure_floor=0.0, alpha_pi=0.5,
              terms=("pressure", "artificial_viscosity", "body_force", "attractors"), box=(-500, 2000, -800, 800),
              dt=0.05)
plan = {}


def force(s, t):
    f = np.column_stack([-DRAG * s.u, -DRAG * s.v])
    if t < T_CONVERGE:
        f[:, 0] += 2.0
    if T_SPLIT <= t < T_CONVERGE:
        if "side" not in plan:
            plan["side"] = np.where(s.y > np.median(s.y), 1.0, -1.0)
        f[:, 1] += FY * plan["side"]
    return f


def arc(root, tip, bulge, f):
    """Points at fractions ``f`` of a circular arc from ``root`` to ``tip`` bulging by ``bulge``."""
    mid = 0.5 * (root + tip)
    chord = tip - root
    normal = np.array([-chord[1], chord[0]]) / np.hypot(*chord)
    ctrl = mid + bulge * normal
    f = f[:, None]
    return (1 - f) ** 2 * root + 2 * f * (1 - f) * ctrl + f**2 * tip  # a quadratic Bezier arc


def attract(s, t):
    if t < T_CONVERGE:
        return Attractors(np.zeros((1, 2)), 0.0, 1.0, np.full(s.n, -1))
    if "targets" not in plan:
        centre = np.median(s.y)
        point = np.array([s.x.max() + 0.6 * side, centre])
        targets = np.zeros((s.n, 2))
        for sign in (1.0, -1.0):
            idx = np.flatnonzero(plan["side"] == sign)
            order = idx[np.argsort(s.x[idx])]
            root = np.array([s.x[idx].min(), s.y[idx].mean()])
            frac = np.linspace(0.0, 1.0, len(order))
            bulge = sign * 0.35 * np.hypot(*(point - root))  # bend outwards, away from the centre line
            targets[order] = arc(root, point, bulge, frac)  # pressure gives the curved finger its width
        plan["targets"], plan["point"] = targets, point
    return Attractors(plan["targets"], 3.0, 2.0, np.arange(s.n))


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
    "smoothing_length": scene.h, "connected_groups_at_end": len(groups),
})
