import math

import numpy as np
import pytest

from pipeline.sph.kernels import KERNELS, kernel_alpha, kernel_id, kernel_integral, kernel_value, kernel_wf


def test_truncated_gaussian_integrates_to_one_minus_exp_minus_4():
    assert kernel_integral("gaussian", h=0.7, renormalise=False) == pytest.approx(1 - math.exp(-4), rel=1e-6)


@pytest.mark.parametrize("name", KERNELS)
@pytest.mark.parametrize("h", [0.3, 1.0, 2.5])
def test_kernels_integrate_to_one(name, h):
    assert kernel_integral(name, h=h) == pytest.approx(1.0, rel=1e-6)


@pytest.mark.parametrize("name", KERNELS)
def test_gradient_factor_matches_finite_difference(name):
    h = 1.3
    kid, a = kernel_id(name), kernel_alpha(name, h)
    for r in np.linspace(0.05, 2.55, 40):
        eps = 1e-6
        dw = (kernel_wf(kid, (r + eps) / h, a, h)[0] - kernel_wf(kid, (r - eps) / h, a, h)[0]) / (2 * eps)
        w, f = kernel_wf(kid, r / h, a, h)
        assert w == pytest.approx(kernel_value(name, np.array([r]), h)[0], rel=1e-12)
        assert f * r == pytest.approx(dw, rel=1e-5, abs=1e-9)


@pytest.mark.parametrize("name", KERNELS)
def test_gradient_factor_finite_at_zero_and_zero_beyond_support(name):
    kid, a = kernel_id(name), kernel_alpha(name, 1.0)
    w0, f0 = kernel_wf(kid, 0.0, a, 1.0)
    assert np.isfinite(w0) and np.isfinite(f0) and w0 > 0 and f0 < 0
    assert kernel_wf(kid, 2.0, a, 1.0) == (0.0, 0.0)


def test_unknown_kernel_is_a_clear_error():
    with pytest.raises(ValueError, match="unknown kernel 'spline'"):
        kernel_id("spline")


@pytest.mark.parametrize("name", KERNELS)
def test_colour_on_grid_equals_the_kernel_summed_point_by_point(name):
    # the Gaussian splat is separable (one exp per row and column); it must still be the kernel sum
    from pipeline.sph.colour import colour_on_grid

    rng = np.random.default_rng(3)
    pts = rng.uniform(0, 6, (25, 2))
    vol = rng.uniform(0.5, 1.5, 25)
    h, step, origin = 0.9, 0.37, (-1.0, -0.5)
    c = colour_on_grid(pts, vol, h, (24, 22), origin=origin, step=step, kernel=name)
    gy, gx = np.mgrid[0:24, 0:22]
    gx = origin[0] + gx * step
    gy = origin[1] + gy * step
    r = np.hypot(gx[..., None] - pts[:, 0], gy[..., None] - pts[:, 1])
    direct = (kernel_value(name, r, h) * vol).sum(axis=-1)
    assert c.max() > 0.5
    np.testing.assert_allclose(c, direct, rtol=1e-12, atol=1e-14)


def test_neighbour_lists_hold_the_kernel_of_each_pair():
    # the Gaussian's W and F are taken from r^2 directly (no square root); they must equal kernel_wf
    from pipeline.sph.kernels import gradient_scale
    from pipeline.sph.neighbours import NeighbourSearch

    rng = np.random.default_rng(4)
    x, y = rng.uniform(0, 12, 300), rng.uniform(0, 12, 300)
    for name in KERNELS:
        h = 1.1
        a, g = kernel_alpha(name, h), gradient_scale(name)
        nl = NeighbourSearch(kernel_id(name), h, a, (0, 12, 0, 12), gscale=g).build(x, y, np.ones(300, bool))
        i = np.repeat(np.arange(300), nl.count)
        cols = np.concatenate([np.arange(c) for c in nl.count])
        j = nl.index[i, cols]
        q = np.hypot(x[i] - x[j], y[i] - y[j]) / h
        want = np.array([kernel_wf(kernel_id(name), qq, a, h, g) for qq in q])
        assert q.max() < 2.0 and len(q) > 1000
        np.testing.assert_allclose(nl.w[i, cols], want[:, 0], rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(nl.f[i, cols], want[:, 1], rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("gamma", [7.0, 1.0, 0.0, 3.0, 16.0, 1.4, 6.5, 17.0])
def test_tait_power_matches_pow(gamma):
    from pipeline.sph.equations import tait_pressure, tait_sound_speed

    rho = np.linspace(0.3, 2.5, 101)
    p, c = np.empty_like(rho), np.empty_like(rho)
    tait_pressure(rho, 1.2, 10.0, gamma, 0.0, False, p)
    tait_sound_speed(rho, 1.2, 10.0, gamma, c)
    np.testing.assert_allclose(p, 10.0 * ((rho / 1.2) ** gamma - 1.0), rtol=1e-13, atol=1e-13)
    np.testing.assert_allclose(c, np.sqrt(gamma * 10.0 / 1.2 * (rho / 1.2) ** (gamma - 1.0)), rtol=1e-13)
