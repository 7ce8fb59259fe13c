"""Paper Fig. 8: two branches, bent by body forces, whose tips one attractor point pulls together.

Phases (every control input is a field shared by all particles or the one
attractor point; no particle has a target of its own):

* flow (t < 5) and branch (5 <= t < 8): as in Figs. 4 and 5-7: f grows along
  f = [2, 0] across the colony against a linear drag ``-k v``, then
  ``f_y = +-fy`` above / below the split line: two finger-like branches.
* curve (t >= 8): a bending field. The drive along x falls to ``f_curve`` and
  each particle feels ``f_y = -kappa sign(y - y_c) s**2`` toward the split line
  ``y_c``, where ``s`` in [0, 1] is its position along the colony (0 at the
  back, 1 at the front). Roots stay put, tips swing inward: both branches curve
  toward each other, like thumb and index in the "perfect" grasp.
* converge (t >= 10): ONE attractor point P on the split line ahead of the
  colony (fixed in the world when the curve starts) pulls every particle that
  is within ``r_capture`` of it at that moment (chosen by position at every
  step): the two branch tips close in on P and meet there, pressure keeping
  them from collapsing onto it.

Prints one JSON line: each branch's tip (the mean of its 3 particles nearest
P, branches = the particles on either side of y_c) and its distance to P,
the distance between the two tips, all in particle spacings (unit area per
particle: spacing 1), and ``ring_open``: the distance from the ring's centre
(on the split line, midway between the back of the colony and P) to the
nearest particle, which stays well above a spacing while the ring stays open.
"""

import numpy as np
from _common import Recorder, finish, parse, r3

from pipeline.sph import Attractors, ParticleState, Scene, Simulation, random_in_box

F, GAIN, GAIN_BRANCH, DRAG, FY = 2.0, 1.5, 0.3, 1.0, 0.8
F_CURVE, KAPPA = 0.3, 1.6
PULL, PULL_RADIUS, CAPTURE, LINE_W = 1.5, 2.0, 6.0, 2.0
T_SPLIT, T_CURVE, T_CONVERGE, T_END = 5.0, 8.0, 10.0, 16.0
TIP_K = 3

args = parse(__doc__.split("\n")[0])
n = args.particles
side = float(np.sqrt(n))
pos = random_in_box(n, (0, side, 0, side), args.seed)
scene = Scene(h=1.3, B=5.0, pressure_floor=0.0, beta_pi=1.0, alpha_pi=0.5,
              terms=("pressure", "artificial_viscosity", "body_force", "attractors"),
              box=(-3 * side, 8 * side, -4 * side, 5 * side), dt=0.05)
field = {}


def force(s, t):
    f = np.column_stack([-DRAG * s.u, -DRAG * s.v])
    if t < T_CURVE:
        gain = GAIN if t < T_SPLIT else GAIN_BRANCH
        f[:, 0] += F * (1 + gain * (s.x - s.x.mean()) / side)
    if t >= T_SPLIT:
        yc = field.setdefault("yc", float(np.median(s.y)))  # the split line, fixed in the world
        side_sign = np.where(s.y >= yc, 1.0, -1.0)
        if t < T_CURVE:
            f[:, 1] += FY * side_sign
        else:
            if "point" not in field:  # P: on the split line, ahead of the colony, fixed from now on
                field["point"] = np.array([s.x.max() + 0.1 * side, yc])
            x0, x1 = s.x.min(), s.x.max()
            along = np.clip((s.x - x0) / max(x1 - x0, 1e-9), 0.0, 1.0)
            f[:, 0] += F_CURVE
            near_line = np.minimum(1.0, np.abs(s.y - yc) / LINE_W)  # fades out on the split line
            f[:, 1] += side_sign * (FY * (1 - along) ** 2 - KAPPA * along**2 * near_line)
    return f


def attract(s, t):
    if t < T_CONVERGE:
        return Attractors(np.zeros((1, 2)), 0.0, 1.0, np.full(s.n, -1))
    p = field["point"]
    near = np.hypot(s.x - p[0], s.y - p[1]) < CAPTURE  # by position, at every step
    return Attractors(p[None, :], PULL, PULL_RADIUS, np.where(near, 0, -1))


def phase(t):
    return ("flow: f grows along f = [2, 0]" if t < T_SPLIT else "branch: f_y = +-fy" if t < T_CURVE
            else "curve: bending field" if t < T_CONVERGE else "converge: one attractor point")


sim = Simulation(scene, ParticleState.from_positions(pos, 1.0), body_force=force, attractors=attract)
rec = Recorder(sim)
rec(sim, "start: random placement", force=True)
while sim.t < T_END:
    sim.step()
    rec(sim, phase(sim.t), marks=[tuple(field["point"])] if "point" in field else ())
rec(sim, phase(sim.t), marks=[tuple(field["point"])], force=True)

s, p, yc = sim.state, field["point"], field["yc"]
tips = []
for sign in (1.0, -1.0):
    idx = np.flatnonzero((s.y >= yc) == (sign > 0))
    d = np.hypot(s.x[idx] - p[0], s.y[idx] - p[1])
    tips.append(s.positions[idx[np.argsort(d)[:TIP_K]]].mean(axis=0))
ring_centre = np.array([0.5 * (s.x.min() + p[0]), yc])
finish(args, "fig8_converge", rec, {
    "particles": n, "steps": sim.steps, "t": r3(sim.t), "point": r3(p),
    "tip_distance": r3(np.linalg.norm(tips[0] - tips[1])),
    "tip_to_point": [r3(np.linalg.norm(tp - p)) for tp in tips],
    "tips": [r3(tp) for tp in tips],
    "ring_open": r3(np.hypot(s.x - ring_centre[0], s.y - ring_centre[1]).min()),
    "spacing": 1.0, "smoothing_length": scene.h, "escaped": sim.escaped,
}, caption="grey: the start; red cross: the one attractor point P")
