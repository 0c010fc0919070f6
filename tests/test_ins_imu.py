"""IMU error model: unit conversions, Gauss-Markov statistics, measurement equation."""

import math

import jax
import jax.numpy as jnp
import jax.random as jr
import numpy as np

import jaxnav  # noqa: F401
from jaxnav import ins


def test_spec_sheet_unit_conversions():
    spec = ins.ImuErrorSpec.from_kfgins(
        arw=1.0, vrw=1.0, gbstd=1.0, abstd=1.0, gsstd=1.0, asstd=1.0, corrtime=1.0
    )
    np.testing.assert_allclose(np.asarray(spec.arw), math.pi / 180 / 60)  # rad/sqrt(s)
    np.testing.assert_allclose(np.asarray(spec.vrw), 1 / 60)  # m/s/sqrt(s)
    np.testing.assert_allclose(np.asarray(spec.gb_std), math.pi / 180 / 3600)  # rad/s
    np.testing.assert_allclose(np.asarray(spec.ab_std), 1e-5)  # m/s^2
    np.testing.assert_allclose(np.asarray(spec.gs_std), 1e-6)
    np.testing.assert_allclose(np.asarray(spec.corr_time), 3600.0)
    back = spec.to_kfgins()
    for key in ("arw", "vrw", "gbstd", "abstd", "gsstd", "asstd"):
        np.testing.assert_allclose(back[key], [1.0] * 3, rtol=1e-14)
    assert abs(back["corrtime"] - 1.0) < 1e-14


def test_adis16405_preset_matches_paper_table2():
    spec = ins.imu_preset("adis16405")
    np.testing.assert_allclose(np.asarray(spec.gb_turn_on), 3.0 * math.pi / 180)  # 3 deg/s
    np.testing.assert_allclose(np.asarray(spec.gb_std), 0.007 * math.pi / 180)  # 0.007 deg/s
    np.testing.assert_allclose(np.asarray(spec.arw), 2.0 * math.pi / 180 / 60)
    np.testing.assert_allclose(np.asarray(spec.ab_turn_on), 50e-3 * 9.80665)  # 50 mg
    np.testing.assert_allclose(np.asarray(spec.ab_std), 0.2e-3 * 9.80665)
    np.testing.assert_allclose(np.asarray(spec.vrw), 0.2 / 60)
    np.testing.assert_allclose(np.asarray(spec.gs_std), 500e-6)
    np.testing.assert_allclose(np.asarray(spec.as_std), 300e-6)


def test_gauss_markov_variance_and_autocorrelation():
    """Stationary variance sigma^2 and autocorrelation exp(-tau/T) of the simulated biases."""
    T, sigma, dt, n = 20.0, 0.01, 0.1, 400
    spec = ins.ImuErrorSpec(arw=0.0, vrw=0.0, gb_std=sigma, ab_std=0.0, gs_std=0.0, as_std=0.0, corr_time=T)
    zeros = jnp.zeros((n, 3))
    sim = jax.vmap(lambda k: ins.simulate_imu_errors(k, spec, zeros, zeros, jnp.full(n, dt)))(
        jr.split(jr.key(0), 2000)
    )
    b = np.asarray(sim.gyro_bias[:, :, 0])  # (runs, n)
    var = b.var(axis=0)
    assert abs(var.mean() / sigma**2 - 1) < 0.05
    for lag in (10, 50, 200):
        rho = np.mean(b[:, 0] * b[:, lag]) / sigma**2
        assert abs(rho - math.exp(-lag * dt / T)) < 0.05, (lag, rho)


def test_measurement_equation_and_white_noise_level():
    spec = ins.ImuErrorSpec(
        arw=1e-3,
        vrw=2e-3,
        gb_std=0.0,
        ab_std=0.0,
        gs_std=0.0,
        as_std=0.0,
        corr_time=100.0,
        gb_turn_on=0.01,
        gs_turn_on=1e-3,
    )
    n, dt = 20000, 0.02
    dth = jnp.tile(jnp.array([0.01, -0.02, 0.005]), (n, 1))
    sim = ins.simulate_imu_errors(jr.key(3), spec, dth, jnp.zeros((n, 3)), jnp.full(n, dt))
    # Constant turn-on bias and scale over the run.
    assert np.ptp(np.asarray(sim.gyro_bias), axis=0).max() == 0.0
    resid = np.asarray(sim.dtheta - (1 + sim.gyro_scale) * dth - sim.gyro_bias * dt)
    np.testing.assert_allclose(resid.std(axis=0), 1e-3 * math.sqrt(dt), rtol=0.03)
    np.testing.assert_allclose(np.asarray(sim.dvel).std(axis=0), 2e-3 * math.sqrt(dt), rtol=0.03)
    # Deterministic in the key.
    again = ins.simulate_imu_errors(jr.key(3), spec, dth, jnp.zeros((n, 3)), jnp.full(n, dt))
    assert np.array_equal(np.asarray(again.dtheta), np.asarray(sim.dtheta))
