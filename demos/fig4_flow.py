"""Paper Figs. 3 -> 4: randomly placed particles under the body force f = [2, 0] flow, orient and stretch along f.

Why a plain uniform f cannot do it: SPH's internal forces cancel in pairs, so
a uniform force on a free colony only accelerates it as a whole (in the
colony's own frame it is the same as no force at all). A linear drag ``-k v``
(the robots' friction with the floor) does not change that: every particle
then tends to the same speed f / k. Measured at the default 600 particles: the
uniform-f colony ends with aspect 1.03, spread ratio 1.00 (printed as
``uniform_control``).

What does: the body force *grows along its own direction across the colony*,

    f(x) = f * (1 + g (x - x_mean) / L),   g = 1.5,  L = the start's width,

plus the drag. Its mean over the colony is exactly f = [2, 0], so the centroid
moves as under f; but the leading edge is pushed harder than the back, so the
colony is drawn out along f (each particle's drift speed f(x) / k grows
downstream, the spread along f grows like exp(2 g t / (k L))), while pressure
only keeps it from clumping. The stretch is not resisted (pressure is floored at
zero, the fluid has no tension), so the colony also thins: measured, its spread
along f goes from 7.1 to 16.8 spacings and across f stays at 7.7 (start 7.1). This is a field shared by all particles (a force
that depends on a particle's position along f), not a per-particle target.

Drawn in a fixed frame, the start's random placement as a grey ghost. Prints
one JSON line: the colony's spread along f over its spread across f
(``elongation_along_f``), its principal-axis aspect ratio and the major axis'
angle to f, the same for the uniform-f control, and the centroid displacement.
"""

import numpy as np
from _common import Recorder, finish, parse, principal, r3

from pipeline.sph import ParticleState, Scene, Simulation, random_in_box

F, GAIN, DRAG, T_END = np.array([2.0, 0.0]), 1.5, 1.0, 8.0

args = parse(__doc__.split("\n")[0])
n = args.particles
side = float(np.sqrt(n))  # unit area per particle: rho0 = m = 1, spacing 1
pos = random_in_box(n, (0, side, 0, side), args.seed)
scene = Scene(h=1.3, B=5.0, pressure_floor=0.0, beta_pi=1.0, alpha_pi=0.5,
              terms=("pressure", "artificial_viscosity", "body_force"),
              box=(-3 * side, 8 * side, -3 * side, 4 * side), dt=0.05)  # a tight box: a small neighbour grid


def ramp(s, t):
    """f grows along f across the colony (mean exactly f), minus the drag."""
    along = (s.x - s.x.mean()) / side
    return np.column_stack([F[0] * (1 + GAIN * along) - DRAG * s.u, F[1] - DRAG * s.v])


def uniform(s, t):
    return np.column_stack([np.full(s.n, F[0]) - DRAG * s.u, np.full(s.n, F[1]) - DRAG * s.v])


def run(force, rec=None):
    sim = Simulation(scene, ParticleState.from_positions(pos, 1.0), body_force=force)
    if rec is not None:
        rec = rec(sim)
        rec(sim, "start: random placement", force=True)
    while sim.t < T_END:
        sim.step()
        if rec is not None:
            rec(sim, "flow: f grows along f = [2, 0]")
    if rec is not None:
        rec(sim, "flow: f grows along f = [2, 0]", force=True)
    return sim, rec


control, _ = run(uniform)
sim, rec = run(ramp, Recorder)
p, p0 = sim.state.positions, pos
shape, ctrl = principal(p), principal(control.state.positions)
fdir = F / np.linalg.norm(F)
across = np.array([-fdir[1], fdir[0]])
finish(args, "fig4_flow", rec, {
    "particles": n, "steps": sim.steps, "t": r3(sim.t),
    "elongation_along_f": r3((p @ fdir).std() / (p @ across).std()),
    "elongation_initial": r3((p0 @ fdir).std() / (p0 @ across).std()),
    "aspect": r3(shape["aspect"]), "axis_angle_to_f_deg": r3(shape["angle_deg"]),
    "spread_along_f": r3((p @ fdir).std()), "spread_across_f": r3((p @ across).std()),
    "uniform_control": {"elongation_along_f": r3((control.state.positions @ fdir).std()
                                                 / (control.state.positions @ across).std()),
                        "aspect": r3(ctrl["aspect"])},
    "centroid_displacement": r3(sim.state.centroid() - p0.mean(axis=0)),
    "escaped": sim.escaped,
}, caption="grey: the start; f(x) = f (1 + 1.5 (x - x_mean) / L) - k v")
