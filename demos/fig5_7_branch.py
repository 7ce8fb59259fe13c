"""Paper Figs. 5-7: f = [2, 0], then body forces changed along y so the colony splits into two branches.

Until ``t_split`` every particle feels f = [2, 0]. Then, until ``t_hold``,
particles above the colony's centre line feel f = [2, +fy] and those below
f = [2, -fy]: the colony separates into two finger-like branches, which then
flow on side by side. A linear drag ``-k v`` (also a body force) bounds the
speeds. Prints the number of connected branches (clusters at 2h
connectivity, strays under 5 % dropped).
"""

import numpy as np
from _common import Recorder, finish, parse

from pipeline.sph import ParticleState, Scene, Simulation, random_in_box
from pipeline.sph.analysis import clusters

args = parse(__doc__.split("\n")[0])
n = args.particles
side = float(np.sqrt(n))
pos = random_in_box(n, (0, side, 0, side), args.seed)
T_SPLIT, T_HOLD, FY, DRAG = 2.0, 5.0, 1.5, 0.5
scene = Scene(h=1.3, B=5.0, pressure_floor=0.0, alpha_pi=0.5,
              terms=("pressure", "artificial_viscosity", "body_force"), box=(-500, 2000, -800, 800), dt=0.05)
state = ParticleState.from_positions(pos, 1.0)
side_of = None  # which branch each particle joins, fixed at the split


def force(s, t):
    global side_of
    f = np.column_stack([2.0 - DRAG * s.u, -DRAG * s.v])
    if T_SPLIT <= t < T_HOLD:
        if side_of is None:
            side_of = np.where(s.y > np.median(s.y), 1.0, -1.0)
        f[:, 1] += FY * side_of
    return f


sim = Simulation(scene, state, body_force=force)
rec = Recorder(half_width=1.6 * side, every=5)
rec(sim)
while sim.t < 9.0:
    sim.step()
    rec(sim)
groups = clusters(sim.state.positions, 2 * scene.h, min_size=int(0.05 * n))
finish(args, "fig5_7_branch", rec, {
    "particles": n, "steps": sim.steps, "t": round(sim.t, 3), "branches": len(groups),
    "branch_sizes": [len(g) for g in groups],
    "branch_gap": round(float(np.abs(np.diff([sim.state.y[g].mean() for g in groups[:2]]))[0]), 3)
    if len(groups) >= 2 else 0.0,
})
