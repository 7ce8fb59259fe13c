"""Paper Figs. 5-7: flow under f = [2, 0], then body forces changed along y split the colony into two finger-like branches.

Phases (all body forces: fields shared by every particle, nothing assigned per particle):

* flow (t < 4): as in Fig. 4, f grows along f = [2, 0] across the colony
  (``f (1 + g (x - x_mean) / L)``, mean exactly f) against a linear drag
  ``-k v``: the random colony is drawn out along f into one thick finger.
* branch (t >= 4): the body force is changed along y, ``f_y = +fy`` above the
  centre line the colony had at the split and ``-fy`` below it (a field fixed
  in the world, read at each particle's position). Each half of the
  elongated colony keeps being drawn out along f while it drifts away from the
  other, so each branch is a finger: long along its own principal axis, narrow
  across it.

Prints one JSON line: the connected branches (clusters at 2h, strays under
5 % dropped), each branch's aspect ratio (sqrt of its principal variances'
ratio: length / width for a uniform strip), length, width, and axis angle,
and the gap between the branches.
"""

import numpy as np
from _common import Recorder, finish, parse, principal, r3

from pipeline.sph import ParticleState, Scene, Simulation, random_in_box
from pipeline.sph.analysis import clusters

F, GAIN, GAIN_BRANCH, DRAG, FY = 2.0, 1.5, 0.3, 1.0, 0.8
T_SPLIT, T_END = 5.0, 9.0

args = parse(__doc__.split("\n")[0])
n = args.particles
side = float(np.sqrt(n))  # unit area per particle: spacing 1
pos = random_in_box(n, (0, side, 0, side), args.seed)
scene = Scene(h=1.3, B=5.0, pressure_floor=0.0, beta_pi=1.0, alpha_pi=0.5,
              terms=("pressure", "artificial_viscosity", "body_force"),
              box=(-3 * side, 8 * side, -4 * side, 5 * side), dt=0.05)
field = {}


def force(s, t):
    along = (s.x - s.x.mean()) / side
    f = np.column_stack([F * (1 + (GAIN if t < T_SPLIT else GAIN_BRANCH) * along) - DRAG * s.u, -DRAG * s.v])
    if t >= T_SPLIT:
        centre = field.setdefault("centre_y", float(np.median(s.y)))  # the split line, fixed in the world
        f[:, 1] += np.where(s.y >= centre, FY, -FY)
    return f


sim = Simulation(scene, ParticleState.from_positions(pos, 1.0), body_force=force)
rec = Recorder(sim)
rec(sim, "start: random placement", force=True)
while sim.t < T_END:
    sim.step()
    rec(sim, "flow: f grows along f = [2, 0]" if sim.t < T_SPLIT else "branch: f_y = +-fy across the centre line")
rec(sim, "branch: f_y = +-fy across the centre line", force=True)
groups = clusters(sim.state.positions, 2 * scene.h, min_size=int(0.05 * n))
shapes = [principal(sim.state.positions[g]) for g in groups]
finish(args, "fig5_7_branch", rec, {
    "particles": n, "steps": sim.steps, "t": r3(sim.t), "branches": len(groups),
    "branch_sizes": [len(g) for g in groups],
    "branch_aspect": [r3(s["aspect"]) for s in shapes],
    "branch_length": [r3(s["length"]) for s in shapes],
    "branch_width": [r3(s["width"]) for s in shapes],
    "branch_angle_deg": [r3(s["angle_deg"]) for s in shapes],
    "branch_gap": r3(abs(np.diff([sim.state.y[g].mean() for g in groups[:2]]))[0]) if len(groups) >= 2 else 0.0,
    "escaped": sim.escaped,
}, caption="grey: the start; flow, then f_y = +-fy above/below the split line")
