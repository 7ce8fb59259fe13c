"""Named speed/accuracy presets: ``fast``, ``balanced``, ``accurate``.

Each is a :class:`~pipeline.mapper.MapperSettings`, picked from the Pareto
front that ``benchmarks/tradeoff.py --subset controllers`` measures with both
controllers (see the README): ``fast`` keeps the targets controller (at 400
particles a finger is 2-3 spacings wide, too few for a free fluid to fill);
``balanced`` and ``accurate`` use the field controller, which beats the
lattice-pinned colony from 2000 particles on. The CFL number is the cheapest
knob (Courant 1.0 gives the IoU of 0.3 in a third of the steps), the particle
count buys the rest; ``accurate`` keeps a safety margin (Courant 0.6) and the
long schedule. ``balanced`` forms an even colony (:data:`EVEN`): the paper's
Gaussian kernel leaves 14-17 % of the particles paired with a neighbour.
:meth:`pipeline.run.spec.RunSpec.of` resolves a preset with its overrides.
"""

from __future__ import annotations

from ..mapper import MapperSettings

#: The even colony (docs/colony.md, ``benchmarks/evenness.py``): Wendland C2 at 1.1 spacings, free of the pairing the
#: paper's Gaussian shows, a background pressure that keeps the thin free-surface fluid stiff and, from the hold
#: phase on, a wall the kernel sees at the mask's edge (field controller), so that the edge particles have a full
#: neighbourhood; particles that flowed past the image's edge are brought back. ``hold_dense``: a colony still packed
#: into less than its area in hold (after losing a side of it) spreads before it is annealed. ``B`` 12 (three times
#: the paper's stiffness, a background pressure of twice that): the body forces compress a stiffer fluid less, so
#: its density, and with it the spacing, varies less across the colony; its Courant number (``cfl`` 1.2 in
#: ``balanced``) keeps the steps where they were.
EVEN = dict(kernel="wendland_c2", hfac=1.1, B=12.0, background_pressure=True, background=2.0, image_edge=True,
            wall_boundary=0.0, wall_from="hold", hold_dense=1.2)

#: A preset's settings where a run picks another controller for it (:meth:`pipeline.run.spec.RunSpec.of`,
#: ``control``): the local controller takes ``balanced``'s fluid and its wall the kernel sees at a Courant number
#: of 1 (its front, driven at twice the field's fill, moves faster; at 1.2 a particle was now and then thrown
#: into an obstacle, docs/colony.md).
CONTROL_FLUID: dict[tuple[str, str], dict] = {("balanced", "local"): dict(cfl=1.0)}

PRESETS: dict[str, MapperSettings] = {
    "fast": MapperSettings(control="targets", particles=400, cfl=1.0, t_gather=1.0, t_branch=2.5, t_extend=5.0,
                           t_end=8.0),
    "balanced": MapperSettings(particles=2000, cfl=1.2, **EVEN),
    "accurate": MapperSettings(particles=3000, cfl=0.6, t_gather=2.0, t_branch=6.0, t_extend=14.0, t_end=22.0),
}

#: Early stopping: the hold phase ends once the colony has settled, i.e. the RMS particle
#: displacement over a window of ``SETTLE_WINDOW`` time units, divided by the window, falls
#: below this many particle spacings per unit time. 0 runs the whole schedule.
SETTLE_TOL = 0.02
SETTLE_WINDOW = 0.5
