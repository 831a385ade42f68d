"""Kernels: normalisation by quadrature, gradient against jax.grad, compact support."""
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxsph.kernels import KERNELS

H = 0.13


def _quad(kern, dim, n=200001):
    r = np.linspace(0.0, kern.radius(H), n)
    w = np.asarray(kern.W(jnp.asarray(r), H, dim))
    shell = {1: 2.0, 2: 2 * math.pi * r, 3: 4 * math.pi * r**2}[dim]
    f = shell * w
    return float(np.sum(0.5 * (f[1:] + f[:-1]) * np.diff(r)))


@pytest.mark.parametrize("name", sorted(KERNELS))
@pytest.mark.parametrize("dim", [1, 2, 3])
def test_kernel_integrates_to_one(name, dim):
    k = KERNELS[name]
    expected = 1.0 - k.mass_deficit[dim - 1]  # the truncated Gaussian misses its tail, stated, not renormalised
    assert _quad(k, dim) == pytest.approx(expected, abs=1e-7)


def test_gaussian_deficit_matches_physics_md():
    d = KERNELS["gaussian"].mass_deficit
    assert d[0] == pytest.approx(2.2e-5, rel=0.01)
    assert d[1] == pytest.approx(1.2e-4, rel=0.03)
    assert d[2] == pytest.approx(4.4e-4, rel=0.01)


@pytest.mark.parametrize("name", sorted(KERNELS))
@pytest.mark.parametrize("dim", [1, 2, 3])
def test_gradient_equals_autodiff(name, dim):
    k = KERNELS[name]
    rng = np.random.default_rng(dim)
    for _ in range(20):
        rvec = jnp.asarray(rng.uniform(-1, 1, dim) * rng.uniform(0.05, 1.0) * k.radius(H))
        auto = jax.grad(lambda v: k.W(jnp.sqrt(jnp.sum(v**2)), H, dim))(rvec)
        np.testing.assert_allclose(np.asarray(k.grad_W(rvec, H, dim)), np.asarray(auto), rtol=1e-10, atol=1e-12)


@pytest.mark.parametrize("name", sorted(KERNELS))
def test_vanishes_beyond_support(name):
    k = KERNELS[name]
    r = jnp.linspace(k.radius(H), 2 * k.radius(H), 50)
    for dim in (1, 2, 3):
        assert float(jnp.max(jnp.abs(k.W(r, H, dim)))) == 0.0
        assert float(jnp.max(jnp.abs(k.dWdr(r, H, dim)))) == 0.0
    # and it is positive just inside
    assert float(k.W(jnp.asarray(0.99 * k.radius(H)), H, 1)) > 0


def test_polynomial_gradients_equal_the_piecewise_kernel_on_their_piece():
    """The moving path's polynomial form of a pair's gradient (tuning device
    ``polynomial_gradients``) is the spline piece itself: equal to the
    piecewise kernel to round-off for every displacement difference inside
    the pair skin; refused where a knot lies within the skin."""
    import jaxsph as js
    from jaxsph.solver import Tuning

    for kernel, ratio in (("cubic", 3.25), ("quintic", 1.3), ("cubic", 2.0)):
        sc = js.propagation(kernel=kernel, h=round(ratio * 0.04, 9))
        skin = js.make_pairs(sc).skin
        kern = js.get_kernel(kernel)
        K = int(np.floor(kern.support * sc.h / sc.dx + 1e-9))
        got = {}
        for l in range(1, K + 1):
            r0 = -l * sc.dx
            c = Tuning().gradient_polynomial(kern, r0, sc.h, skin)
            near_knot = min(abs(l * sc.dx - q * sc.h) for q in kern.knots) < skin or l * sc.dx <= skin
            assert (c is None) == near_knot, (kernel, ratio, l)
            got[l] = c
            if c is not None:
                s = np.linspace(-0.999 * skin, 0.999 * skin, 41)
                exact = np.asarray(kern.dWdr(np.abs(r0 + s), sc.h, 1)) * np.sign(r0 + s)
                poly = np.polynomial.polynomial.polyval(s, c)
                assert np.max(np.abs(poly - exact)) < 1e-12 * np.max(np.abs(exact)), (kernel, l)
        if (kernel, ratio) == ("cubic", 3.25):  # offset 3 sits 0.25 dx from the knot at h, inside the 0.5 dx skin
            assert got[3] is None and all(got[l] is not None for l in (1, 2, 4, 5, 6))
        assert Tuning.plain().gradient_polynomial(kern, -sc.dx * 2, sc.h, skin) is None
