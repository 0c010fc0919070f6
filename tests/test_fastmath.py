"""The polynomial sine, cosine and arctangent (jaxnav._fastmath) against NumPy's C library."""

from unittest import mock

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxnav  # noqa: F401  (float64)
from jaxnav import _fastmath as fm
from jaxnav.ins._rotation import quat_to_rotvec, rotvec_to_quat


def _ulps(got, ref):
    """Error in units of the last place of the reference (its spacing; at least the smallest
    normal number's, so that results at zero are measured in absolute terms)."""
    return np.abs(np.asarray(got) - ref) / np.spacing(np.maximum(np.abs(ref), np.finfo(float).tiny))


@pytest.mark.parametrize("half_width", [1e-6, 1e-2, 1.0, np.pi, 50.0, 1e4])
def test_sincos_within_two_ulps_of_libm(half_width):
    x = np.random.default_rng(0).uniform(-half_width, half_width, 100_000)
    s, c = jax.jit(fm._poly_sincos)(x)
    # relative where the value is not small; near a zero of sin or cos the absolute error is the
    # argument's rounding (reduction by pi/2 in three parts keeps it at the ulp of 1)
    for got, ref in ((s, np.sin(x)), (c, np.cos(x))):
        big = np.abs(ref) > 1e-3
        if big.any():
            assert np.max(_ulps(got, ref)[big]) <= 2.0
        assert np.max(np.abs(np.asarray(got) - ref)) <= 2.0 * np.spacing(1.0)


def test_sincos_at_the_quadrant_boundaries():
    k = np.arange(-40, 41)
    x = np.concatenate([k * np.pi / 4, k * np.pi / 2, np.nextafter(k * np.pi / 4, np.inf), [0.0]])
    s, c = jax.jit(fm._poly_sincos)(x)
    np.testing.assert_allclose(np.asarray(s), np.sin(x), rtol=0, atol=4 * np.spacing(1.0))
    np.testing.assert_allclose(np.asarray(c), np.cos(x), rtol=0, atol=4 * np.spacing(1.0))


def test_atan2_within_two_ulps_of_libm_in_every_quadrant():
    rng = np.random.default_rng(1)
    n = 200_000
    y = rng.standard_normal(n) * np.exp(rng.uniform(-20, 20, n))
    x = rng.standard_normal(n) * np.exp(rng.uniform(-20, 20, n))
    ref = np.arctan2(y, x)
    assert np.max(_ulps(jax.jit(fm._poly_atan2)(y, x), ref)) <= 2.0
    # the reduction's switch at |y / x| = 0.66 and the octant boundary |y| = |x|
    t = np.concatenate([np.linspace(0.6, 0.7, 1001), np.linspace(0.99, 1.01, 1001)])
    for sy in (1.0, -1.0):
        for sx in (1.0, -1.0):
            for yy, xx in ((sy * t, sx * np.ones_like(t)), (sy * np.ones_like(t), sx * t)):
                assert np.max(_ulps(jax.jit(fm._poly_atan2)(yy, xx), np.arctan2(yy, xx))) <= 2.0


def test_atan2_signed_zeros_and_axes_as_ieee():
    y = np.array([0.0, -0.0, 0.0, -0.0, 0.0, -0.0, 1.0, -1.0, 1.0, -1.0, 2.0, -3.0])
    x = np.array([1.0, 1.0, -1.0, -1.0, 0.0, -0.0, 0.0, 0.0, -0.0, -0.0, 2.0, -3.0])
    got = np.asarray(jax.jit(fm._poly_atan2)(y, x))
    ref = np.arctan2(y, x)
    np.testing.assert_array_equal(np.signbit(got), np.signbit(ref))
    np.testing.assert_allclose(got, ref, rtol=2 * np.spacing(1.0), atol=0)


def test_derivatives_are_the_closed_forms_under_jit_vmap_grad():
    x = jnp.linspace(-7.0, 7.0, 57)
    ds = jax.vmap(jax.grad(fm.sin))(x)
    dc = jax.vmap(jax.grad(fm.cos))(x)
    np.testing.assert_allclose(np.asarray(ds), np.cos(np.asarray(x)), rtol=0, atol=4e-16)
    np.testing.assert_allclose(np.asarray(dc), -np.sin(np.asarray(x)), rtol=0, atol=4e-16)
    y, xx = jnp.array([0.3, -2.0, 1e-3, 5.0]), jnp.array([1.0, -0.5, -4.0, 1e-2])
    gy, gx = jax.jit(jax.vmap(jax.grad(fm.atan2, argnums=(0, 1))))(y, xx)
    r2 = np.asarray(xx) ** 2 + np.asarray(y) ** 2
    np.testing.assert_allclose(np.asarray(gy), np.asarray(xx) / r2, rtol=1e-15)
    np.testing.assert_allclose(np.asarray(gx), -np.asarray(y) / r2, rtol=1e-15)
    # and against a central difference of the function itself: truncation ~h^2, rounding of the
    # values (up to pi) ~ eps pi / h
    h = 1e-6
    fd = (np.asarray(fm.atan2(y + h, xx)) - np.asarray(fm.atan2(y - h, xx))) / (2 * h)
    np.testing.assert_allclose(np.asarray(gy), fd, rtol=1e-7, atol=4 * np.pi * np.spacing(1.0) / h)
    # second derivative (jvp of the custom jvp): d2 sin = -sin
    d2 = jax.vmap(jax.grad(jax.grad(fm.sin)))(x)
    np.testing.assert_allclose(np.asarray(d2), -np.sin(np.asarray(x)), rtol=0, atol=4e-16)


def test_switch_off_gives_the_library_functions_bit_for_bit():
    x = jnp.linspace(-4.0, 4.0, 101)
    with mock.patch.object(fm, "_USE_POLYNOMIALS", False):
        # new functions, so that no earlier trace of the polynomials is reused from jit's cache
        s, c = jax.jit(lambda v: fm.sincos(v))(x)
        a = jax.jit(lambda v: fm.atan2(v, 1.0 - v))(x)
    np.testing.assert_array_equal(np.asarray(s), np.asarray(jax.jit(jnp.sin)(x)))
    np.testing.assert_array_equal(np.asarray(c), np.asarray(jax.jit(jnp.cos)(x)))
    np.testing.assert_array_equal(np.asarray(a), np.asarray(jax.jit(jnp.arctan2)(x, 1.0 - x)))


def test_rotations_with_the_polynomials_match_the_library_to_round_off():
    rng = np.random.default_rng(2)
    u = rng.standard_normal((500, 3))
    phi = u / np.linalg.norm(u, axis=1, keepdims=True) * np.exp(rng.uniform(-18, 1.1, (500, 1)))  # < pi
    q = jax.vmap(rotvec_to_quat)(phi)
    with mock.patch.object(fm, "_USE_POLYNOMIALS", False):
        q_lib = jax.vmap(rotvec_to_quat.__wrapped__)(phi)
        back_lib = jax.vmap(quat_to_rotvec.__wrapped__)(q_lib)
    # a few units in the last place of the unit quaternion's components (sin(a/2) / a * phi)
    np.testing.assert_allclose(np.asarray(q), np.asarray(q_lib), rtol=0, atol=4 * np.spacing(1.0))
    back = jax.vmap(quat_to_rotvec)(q)
    np.testing.assert_allclose(np.asarray(back), np.asarray(back_lib), rtol=1e-14, atol=1e-17)
    np.testing.assert_allclose(np.asarray(back), phi, rtol=1e-13, atol=1e-17)
