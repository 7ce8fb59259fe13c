"""PySPH on the scene of ``fluidhand bench sph``: the other side of the side-by-side table.

Run it with the python of a venv that has PySPH (``make bench-pysph`` builds one in
``.venv-pysph``; ``benchmarks/bench_sph.py`` calls this script there)::

    .venv-pysph/bin/python benchmarks/bench_pysph.py --particles 40000 --steps 20 --threads 1,2

It prints one JSON object per line and thread count, with the keys of
:func:`pipeline.sph.bench.bench_sph` (``particles``, ``steps``, ``threads``,
``neighbours_mean``, ``step_s_median``, ``particle_steps_per_s``, ``setup_s``).
The first run of each variant compiles PySPH's generated Cython (10-20 s); it is
cached under ``~/.pysph`` and, like the warm-up step, outside the timings.

The scene is ours, built the same way as :func:`pipeline.sph.bench.bench_sph`
(numpy only, so that this script needs nothing of fluidhand): ``N`` particles on
a square lattice of spacing 1 with a uniform jitter of +-0.1 (``default_rng(0)``),
mass 1, ``h = 1.3``, in a periodic square box of side ``ceil(sqrt(N))``;
``rho0`` = the lattice's summation density, Tait ``B = 10``, ``gamma = 7``
(``c0 = sqrt(gamma B / rho0)``), artificial viscosity ``alpha = 0``,
``beta = 1``, ``mu = 0.1``, body force ``(2, 0)``, fixed ``dt = 1e-3``.

Per step, in PySPH's own pieces where PySPH has them:

- ``Group([SummationDensity], real=False)`` (as PySPH's ``WCSPHScheme`` does it
  with ``summation_density=True``);
- ``Group([TaitEOS, StrainRate], real=False)``;
- ``Group([MomentumEquation(alpha=0, beta=1, gx=2), ViscousStress])``;
- one neighbour search and one periodic ghost update (``DomainManager``) per
  step: ``LinkedListNNPS`` with ``cache=True`` keeps its neighbour lists for the
  three groups, as ours are kept (``--no-cache``, PySPH's ``Application``
  default, searches again in every group: 30 % slower here);
- OpenMP (``use_openmp``), threads set with ``omp_set_num_threads``.

What differs from fluidhand's formulation, and why:

- **Kernel.** PySPH's ``Gaussian`` is cut at 3h (44 neighbours at ``h = 1.3``
  instead of 20; it ran at a third of the rate). This script gives PySPH our kernel
  instead, as a kernel class in PySPH's own form (``TruncatedGaussian``: cut at
  2h, value divided by ``1 - e^-4`` and gradient scaled to first-order
  consistency, exactly as ``pipeline.sph.kernels`` with
  ``renormalise_kernel = true``), so both sides have about 20 neighbours.
  ``--kernel pysph-gaussian`` runs PySPH's own 3h kernel instead (with the
  same ``rho0``, so its rest state is not pressure-free).
- **Pressure term.** PySPH's ``MomentumEquation`` uses
  ``p_i/rho_i^2 + p_j/rho_j^2``; ours (Liu & Liu Eq. 6) uses
  ``(p_i + p_j)/(rho_i rho_j)``. Its artificial viscosity is ours:
  ``(-alpha c_ij mu_ij + beta mu_ij^2)/rho_ij`` with
  ``mu_ij = h v.x/(r^2 + 0.01 h^2)`` for approaching pairs. It also computes
  the CFL factor ``dt_cfl`` and ``|a|^2`` per particle (which we do in a
  separate pass), and works in 3-D vectors (``z``/``w``/``aw`` carried along).
  ``--momentum liu`` replaces it by ours written as a PySPH equation
  (``LiuMomentum``): then PySPH's first accelerations equal ours to 1e-13 on
  2 500 particles, and after 200 steps the velocity spread agrees to 1e-8.
- **Viscous stress.** PySPH has no form of Liu & Liu's Eq. 8 (the viscous stress
  from the shear strain rates, two passes). This script writes it as two PySPH
  ``Equation`` classes (``StrainRate``, ``ViscousStress``) with the same sums as
  ``pipeline.sph.equations``; PySPH transpiles them into its loops like its own.
  ``--viscous laminar`` uses PySPH's ``LaminarViscosity`` (Morris 1997, one pass,
  ``nu = mu/rho0``) instead.
- **Time integration.** Kick-drift-kick leapfrog with one force evaluation per
  step, as ours, written as a PySPH ``IntegratorStep`` (``KickDriftKickStep``)
  and ``Integrator`` (``KickDriftKickIntegrator``); PySPH's ``LeapFrogStep`` is
  drift-kick-drift and also integrates ``rho``, ``e`` and XSPH terms.
- **Periodicity.** PySPH copies ghost particles (all properties) beyond each
  periodic edge and computes the density and strain rate of the ghosts too
  (``real=False``); ours takes minimum-image separations, with no copies.
- **Checks.** Ours also checks every step for non-finite values and the step
  bound; PySPH does not (the fixed ``dt`` here is about 40x under the bound).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import sys
import time
from math import exp  # noqa: F401  (the kernel's source is transpiled by PySPH; exp is libc's there)

import numpy as np

H = 1.3
SPACING = 1.0
MASS = 1.0
B = 10.0
GAMMA = 7.0
MU = 0.1
ALPHA_PI = 0.0
BETA_PI = 1.0
BODY_FORCE = (2.0, 0.0)
DT = 1e-3
SUPPORT = 2.0
_TRUNC = 1.0 - math.exp(-4.0)
_GSCALE = _TRUNC / (1.0 - 5.0 * math.exp(-4.0))


# --------------------------------------------------------------------------- the scene (numpy only)


def scene_positions(particles: int, seed: int = 0) -> tuple[np.ndarray, float]:
    """The particles of ``bench_sph`` and the side of their periodic box: ``(pos (n, 2), side)``."""
    side = max(3, int(math.ceil(math.sqrt(particles))))
    offset = 0.5 * SPACING
    xs = np.arange(offset, side - 1e-12 * SPACING, SPACING)
    gx, gy = np.meshgrid(xs, xs)
    pos = np.column_stack([gx.ravel(), gy.ravel()])[:particles]
    pos += np.random.default_rng(seed).uniform(-0.1, 0.1, pos.shape)
    pos %= side
    return pos, float(side)


def truncated_gaussian(r: np.ndarray, h: float = H) -> np.ndarray:
    """Our Gaussian cut at 2h and renormalised (``pipeline.sph.kernels``, ``renormalise=True``)."""
    q = np.asarray(r, dtype=float) / h
    return np.where(q < SUPPORT, np.exp(-q * q) / (math.pi * h * h * _TRUNC), 0.0)


def lattice_rho0(h: float = H) -> float:
    """Summation density of the infinite lattice (``pipeline.sph.setup.lattice_density``)."""
    reach = int(np.ceil(SUPPORT * h / SPACING)) + 1
    g = np.arange(-reach, reach + 1) * SPACING
    gx, gy = np.meshgrid(g, g)
    return float(MASS * truncated_gaussian(np.hypot(gx, gy), h).sum())


# --------------------------------------------------------------------------- PySPH pieces

try:  # the scene functions above work without PySPH (tests/test_bench_pysph.py imports them)
    from pysph.sph.equation import Equation
    from pysph.sph.integrator import Integrator
    from pysph.sph.integrator_step import IntegratorStep
except ImportError:  # pragma: no cover - only where PySPH is absent
    Equation = Integrator = IntegratorStep = object


class TruncatedGaussian(object):
    """Our Gaussian in PySPH's kernel form: ``exp(-q^2)/(pi h^2 (1 - e^-4))`` for ``q < 2``, 2-D only.

    The gradient is scaled by ``(1 - e^-4)/(1 - 5 e^-4)`` (first-order consistency of
    the truncated kernel), as ``pipeline.sph.kernels.gradient_scale``.
    """

    def __init__(self, dim=2):
        self.radius_scale = 2.0
        self.dim = dim
        self.fac = 1.0 / (math.pi * (1.0 - math.exp(-4.0)))
        self.gscale = (1.0 - math.exp(-4.0)) / (1.0 - 5.0 * math.exp(-4.0))

    def get_deltap(self):
        return 0.70710678118654746

    def kernel(self, xij=[0., 0, 0], rij=1.0, h=1.0):
        h1 = 1. / h
        q = rij * h1
        val = 0.0
        if q < 2.0:
            val = exp(-q * q) * self.fac * h1 * h1
        return val

    def dwdq(self, rij=1.0, h=1.0):
        h1 = 1. / h
        q = rij * h1
        val = 0.0
        if q < 2.0:
            if rij > 1e-12:
                val = -2.0 * q * exp(-q * q) * self.gscale
        return val * self.fac * h1 * h1

    def gradient(self, xij=[0., 0., 0.], rij=1.0, h=1.0, grad=[0, 0, 0]):
        h1 = 1. / h
        q = rij * h1
        tmp = 0.0
        if q < 2.0:
            tmp = -2.0 * self.gscale * exp(-q * q) * self.fac * h1 * h1 * h1 * h1
        grad[0] = tmp * xij[0]
        grad[1] = tmp * xij[1]
        grad[2] = tmp * xij[2]

    def gradient_h(self, xij=[0., 0., 0.], rij=1.0, h=1.0):
        h1 = 1. / h
        q = rij * h1
        w = 0.0
        dw = 0.0
        if q < 2.0:
            w = exp(-q * q)
            dw = -2.0 * q * w
        return -self.fac * h1 * h1 * h1 * (dw * q + w * self.dim)


class StrainRate(Equation):
    """Liu & Liu Eq. 8, as ``pipeline.sph.equations.strain_rate``."""

    def initialize(self, d_idx, d_exx, d_exy, d_eyy):
        d_exx[d_idx] = 0.0
        d_exy[d_idx] = 0.0
        d_eyy[d_idx] = 0.0

    def loop(self, d_idx, s_idx, s_m, s_rho, d_exx, d_exy, d_eyy, VIJ, DWIJ):
        vol = s_m[s_idx] / s_rho[s_idx]
        uji = -VIJ[0]
        vji = -VIJ[1]
        d_exx[d_idx] += vol * (2.0 * uji * DWIJ[0] - vji * DWIJ[1])
        d_exy[d_idx] += vol * (vji * DWIJ[0] + uji * DWIJ[1])
        d_eyy[d_idx] += vol * (2.0 * vji * DWIJ[1] - uji * DWIJ[0])

    def post_loop(self, d_idx, d_exx, d_eyy):
        d_exx[d_idx] *= 2.0 / 3.0
        d_eyy[d_idx] *= 2.0 / 3.0


class ViscousStress(Equation):
    """Eq. 6's viscous part: ``sum_j m_j mu/(rho_i rho_j) (eps_i + eps_j) . grad_i W_ij``."""

    def __init__(self, dest, sources, mu):
        self.mu = mu
        super(ViscousStress, self).__init__(dest, sources)

    def loop(self, d_idx, s_idx, s_m, d_rho, s_rho, d_exx, d_exy, d_eyy,
             s_exx, s_exy, s_eyy, d_au, d_av, DWIJ):
        s = s_m[s_idx] * self.mu / (d_rho[d_idx] * s_rho[s_idx])
        sxx = d_exx[d_idx] + s_exx[s_idx]
        sxy = d_exy[d_idx] + s_exy[s_idx]
        syy = d_eyy[d_idx] + s_eyy[s_idx]
        d_au[d_idx] += s * (sxx * DWIJ[0] + sxy * DWIJ[1])
        d_av[d_idx] += s * (sxy * DWIJ[0] + syy * DWIJ[1])


class LiuMomentum(Equation):
    """Eq. 6's pressure and artificial viscosity as ours (``--momentum liu``), plus the body force.

    ``-sum_j m_j ((p_i + p_j)/(rho_i rho_j) + Pi_ij) grad_i W_ij + g``; otherwise as
    PySPH's ``MomentumEquation`` (which it replaces), without the time-step factors.
    """

    def __init__(self, dest, sources, alpha, beta, gx, gy):
        self.alpha = alpha
        self.beta = beta
        self.gx = gx
        self.gy = gy
        super(LiuMomentum, self).__init__(dest, sources)

    def initialize(self, d_idx, d_au, d_av):
        d_au[d_idx] = 0.0
        d_av[d_idx] = 0.0

    def loop(self, d_idx, s_idx, d_rho, d_cs, d_p, d_au, d_av, s_m, s_rho, s_cs, s_p,
             VIJ, XIJ, HIJ, R2IJ, DWIJ):
        rhoi = d_rho[d_idx]
        rhoj = s_rho[s_idx]
        coef = (d_p[d_idx] + s_p[s_idx]) / (rhoi * rhoj)
        vdotx = VIJ[0] * XIJ[0] + VIJ[1] * XIJ[1]
        if vdotx < 0.0:
            phi = HIJ * vdotx / (R2IJ + 0.01 * HIJ * HIJ)
            cij = 0.5 * (d_cs[d_idx] + s_cs[s_idx])
            coef += (-self.alpha * cij * phi + self.beta * phi * phi) / (0.5 * (rhoi + rhoj))
        d_au[d_idx] += -s_m[s_idx] * coef * DWIJ[0]
        d_av[d_idx] += -s_m[s_idx] * coef * DWIJ[1]

    def post_loop(self, d_idx, d_au, d_av):
        d_au[d_idx] += self.gx
        d_av[d_idx] += self.gy


class KickDriftKickStep(IntegratorStep):
    """``v += dt/2 a; x += dt v`` | forces | ``v += dt/2 a`` (``pipeline.sph.integrator``)."""

    def stage1(self, d_idx, d_x, d_y, d_u, d_v, d_au, d_av, dt):
        d_u[d_idx] += 0.5 * dt * d_au[d_idx]
        d_v[d_idx] += 0.5 * dt * d_av[d_idx]
        d_x[d_idx] += dt * d_u[d_idx]
        d_y[d_idx] += dt * d_v[d_idx]

    def stage2(self, d_idx, d_u, d_v, d_au, d_av, dt):
        d_u[d_idx] += 0.5 * dt * d_au[d_idx]
        d_v[d_idx] += 0.5 * dt * d_av[d_idx]


class KickDriftKickIntegrator(Integrator):
    """One force evaluation and one ghost update per step."""

    def one_timestep(self, t, dt):
        self.stage1()
        self.update_domain()
        self.do_post_stage(dt, 1)
        self.compute_accelerations()
        self.stage2()
        self.do_post_stage(dt, 2)


class PySPHScene:
    """The benchmark scene set up and compiled in PySPH, ready to :meth:`step`."""

    def __init__(self, particles: int, kernel: str = "truncated", viscous: str = "strain",
                 momentum: str = "pysph", cache: bool = True, seed: int = 0):
        from compyle.config import get_config

        get_config().use_openmp = True
        from pysph.base.kernels import Gaussian
        from pysph.base.nnps import DomainManager, LinkedListNNPS
        from pysph.base.utils import get_particle_array
        from pysph.sph.acceleration_eval import make_acceleration_evals
        from pysph.sph.basic_equations import SummationDensity
        from pysph.sph.equation import Group
        from pysph.sph.sph_compiler import SPHCompiler
        from pysph.sph.wc.basic import MomentumEquation, TaitEOS
        from pysph.sph.wc.viscosity import LaminarViscosity

        pos, side = scene_positions(particles, seed)
        self.particles = pos.shape[0]
        self.rho0 = rho0 = lattice_rho0()
        c0 = math.sqrt(GAMMA * B / rho0)
        n = self.particles
        pa = get_particle_array(name="fluid", x=pos[:, 0].copy(), y=pos[:, 1].copy(),
                                m=np.full(n, MASS), h=np.full(n, H), rho=np.full(n, rho0))
        for prop in ("p", "cs", "au", "av", "aw", "dt_cfl", "dt_force", "exx", "exy", "eyy"):
            pa.add_property(prop)
        self.pa = pa
        self.kernel = Gaussian(dim=2) if kernel == "pysph-gaussian" else TruncatedGaussian(dim=2)
        state = [TaitEOS(dest="fluid", sources=None, rho0=rho0, c0=c0, gamma=GAMMA)]
        if momentum == "pysph":
            momentum = [MomentumEquation(dest="fluid", sources=["fluid"], c0=c0, alpha=ALPHA_PI, beta=BETA_PI,
                                         gx=BODY_FORCE[0], gy=BODY_FORCE[1])]
        elif momentum == "liu":
            momentum = [LiuMomentum(dest="fluid", sources=["fluid"], alpha=ALPHA_PI, beta=BETA_PI,
                                    gx=BODY_FORCE[0], gy=BODY_FORCE[1])]
        else:
            raise ValueError(f"momentum must be pysph or liu, got {momentum!r}")
        if viscous == "strain":
            state.append(StrainRate(dest="fluid", sources=["fluid"]))
            momentum.append(ViscousStress(dest="fluid", sources=["fluid"], mu=MU))
        elif viscous == "laminar":
            momentum.append(LaminarViscosity(dest="fluid", sources=["fluid"], nu=MU / rho0))
        elif viscous != "none":
            raise ValueError(f"viscous must be strain, laminar or none, got {viscous!r}")
        equations = [
            Group(equations=[SummationDensity(dest="fluid", sources=["fluid"])], real=False),
            Group(equations=state, real=False),
            Group(equations=momentum),
        ]
        self.integrator = KickDriftKickIntegrator(fluid=KickDriftKickStep())
        a_evals = make_acceleration_evals([pa], equations, self.kernel)
        SPHCompiler(a_evals, self.integrator).compile()
        domain = DomainManager(xmin=0.0, xmax=side, ymin=0.0, ymax=side,
                               periodic_in_x=True, periodic_in_y=True)
        self.nnps = LinkedListNNPS(dim=2, particles=[pa], radius_scale=self.kernel.radius_scale,
                                   domain=domain, cache=cache)
        for ae in a_evals:
            ae.set_nnps(self.nnps)
        self.integrator.set_nnps(self.nnps)
        self.integrator.set_fixed_h(True)
        self.integrator.compute_accelerations()
        self.t = 0.0

    def step(self) -> None:
        self.integrator.step(self.t, DT)
        self.t += DT

    def neighbours_mean(self, sample: int = 400) -> float:
        """Mean neighbour count of the first ``sample`` real particles (self excluded)."""
        from cyarray.carray import UIntArray

        nbrs = UIntArray()
        self.nnps.update()
        counts = []
        for i in range(min(sample, self.particles)):
            self.nnps.get_nearest_particles(0, 0, i, nbrs)
            counts.append(nbrs.length - 1)
        return float(np.mean(counts))


def set_threads(n: int) -> int:
    from pysph.base.omp_threads import get_number_of_threads, set_number_of_threads

    set_number_of_threads(int(n))
    return int(get_number_of_threads())


def bench_pysph(scene: PySPHScene, steps: int, threads: int) -> dict:
    """Time ``steps`` steps of ``scene`` on ``threads`` OpenMP threads (one warm-up step first)."""
    threads = set_threads(threads)
    t0 = time.perf_counter()
    scene.step()
    warm_s = time.perf_counter() - t0
    times = []
    for _ in range(steps):
        t = time.perf_counter()
        scene.step()
        times.append(time.perf_counter() - t)
    total = float(np.sum(times))
    x = scene.pa.get("x", "y", "u", "v", only_real_particles=True)
    return {
        "code": "pysph",
        "particles": scene.particles,
        "real_after": int(scene.pa.num_real_particles),
        "steps": int(steps),
        "threads": threads,
        "step_s_median": float(statistics.median(times)),
        "particle_steps_per_s": scene.particles * steps / total,
        "warm_step_s": warm_s,
        "finite": bool(np.all(np.isfinite(x))),
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--particles", type=int, default=40_000)
    ap.add_argument("--steps", type=int, default=20)
    ap.add_argument("--threads", default="1,2", help="comma-separated OpenMP thread counts, run in this order")
    ap.add_argument("--repeats", type=int, default=1, help="runs per thread count (each line is one run)")
    ap.add_argument("--kernel", choices=("truncated", "pysph-gaussian"), default="truncated")
    ap.add_argument("--viscous", choices=("strain", "laminar", "none"), default="strain")
    ap.add_argument("--momentum", choices=("pysph", "liu"), default="pysph",
                    help="PySPH's MomentumEquation, or ours written as a PySPH equation")
    ap.add_argument("--no-cache", dest="cache", action="store_false",
                    help="recompute neighbours in every group (PySPH's Application default)")
    a = ap.parse_args(argv)
    import pysph

    t0 = time.perf_counter()
    scene = PySPHScene(a.particles, kernel=a.kernel, viscous=a.viscous, momentum=a.momentum, cache=a.cache)
    setup_s = time.perf_counter() - t0
    nbrs = scene.neighbours_mean()
    for _ in range(a.repeats):
        for t in (int(v) for v in a.threads.split(",") if v.strip()):
            r = bench_pysph(scene, a.steps, t)
            r.update(version=pysph.__version__, kernel=a.kernel, viscous=a.viscous, momentum=a.momentum, cache=a.cache,
                     rho0=scene.rho0, neighbours_mean=round(nbrs, 2), setup_s=setup_s,
                     omp_wait_policy=os.environ.get("OMP_WAIT_POLICY", ""))
            print(json.dumps(r), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
