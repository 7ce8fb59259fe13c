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
