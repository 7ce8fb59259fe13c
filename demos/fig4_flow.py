"""Paper Figs. 3 -> 4: randomly placed particles under the body force f = [2, 0] flow as one colony.

Prints one JSON line: centroid displacement (against the exact 0.5 f t^2 of a
colony whose internal forces cancel) and the spread of the colony.
"""

import numpy as np
from _common import Recorder, finish, parse

from pipeline.sph import ParticleState, Scene, Simulation, random_in_box

args = parse(__doc__.split("\n")[0])
n = args.particles
side = float(np.sqrt(n))  # unit area per particle: rho0 = m = 1
pos = random_in_box(n, (0, side, 0, side), args.seed)
scene = Scene(h=1.3, B=5.0, pressure_floor=0.0, beta_pi=1.0, alpha_pi=0.5,
              terms=("pressure", "artificial_viscosity", "body_force"), box=(-500, 2000, -500, 500), dt=0.05)
sim = Simulation(scene, ParticleState.from_positions(pos, 1.0), body_force=np.array([2.0, 0.0]))
c0 = sim.state.centroid()
spread0 = sim.state.positions.std(axis=0)
rec = Recorder(half_width=1.2 * side, every=5)
rec(sim)
while sim.t < 8.0:
    sim.step()
    rec(sim)
c = sim.state.centroid()
spread = sim.state.positions.std(axis=0)
finish(args, "fig4_flow", rec, {
    "particles": n, "steps": sim.steps, "t": round(sim.t, 3),
    "centroid_displacement": [round(float(v), 3) for v in c - c0],
    "expected_displacement_x": round(0.5 * 2.0 * sim.t**2, 3),
    "spread_initial": [round(float(v), 3) for v in spread0],
    "spread_final": [round(float(v), 3) for v in spread],
    "escaped": sim.escaped,
})
