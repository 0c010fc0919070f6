"""Strapdown mechanization on exact increments: accuracy, invariants, Schuler period."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxnav  # noqa: F401
from jaxnav import ins


def _run(truth):
    nav0 = ins.NavState(truth.pos[0], truth.vel[0], truth.quat[0])
    return ins.mechanize(nav0, truth.dtheta, truth.dvel, jnp.diff(truth.t))


def _errors(out, truth, k):
    dp = np.asarray(ins.ned_offset(out.pos[k - 1], truth.pos[k]))
    dv = np.asarray(out.vel[k - 1] - truth.vel[k])
    da = np.asarray(ins.quat_to_rotvec(ins.quat_mul(out.quat[k - 1], ins.quat_conj(truth.quat[k]))))
    return np.linalg.norm(dp), np.linalg.norm(dv), np.linalg.norm(da)


@pytest.fixture(scope="module")
def uav_truth():
    return ins.simulate_truth(ins.scenario("uav"), 50.0, duration=120.0)


def test_uav_pure_ins_perfect_increments_120s(uav_truth):
    out = _run(uav_truth)
    dp, dv, da = _errors(out, uav_truth, 6000)
    assert dp < 0.1, dp  # the bound; measured ~2 mm
    assert dv < 1e-3 and da < 1e-6


def test_error_is_second_order_in_the_step():
    """Halving the IMU interval divides the (algorithmic) error by ~4."""
    errs = []
    for rate in (50.0, 100.0):
        truth = ins.simulate_truth(ins.scenario("circle"), rate, duration=60.0)
        errs.append(_errors(_run(truth), truth, len(truth.t) - 1)[0])
    assert 3.0 < errs[0] / errs[1] < 5.0, errs


def test_quaternion_norm_preserved(uav_truth):
    out = _run(uav_truth)
    np.testing.assert_allclose(np.linalg.norm(np.asarray(out.quat), axis=1), 1.0, atol=1e-14)


def test_static_bounded_drift():
    truth = ins.simulate_truth(ins.scenario("static"), 50.0, duration=600.0)
    dp, dv, da = _errors(_run(truth), truth, len(truth.t) - 1)
    assert dp < 1e-6 and dv < 1e-8 and da < 1e-10


def test_schuler_period():
    """A 0.1 m/s north velocity error on a stationary IMU oscillates with the Schuler period
    2 pi sqrt(R/g) ~ 84.4 min."""
    truth = ins.simulate_truth(ins.scenario("static"), 5.0, duration=10.0)
    rate, minutes = 5.0, 75
    n = int(minutes * 60 * rate)
    dth = jnp.broadcast_to(truth.dtheta[0], (n, 3))
    dv = jnp.broadcast_to(truth.dvel[0], (n, 3))
    nav0 = ins.NavState(truth.pos[0], truth.vel[0] + jnp.array([0.1, 0.0, 0.0]), truth.quat[0])
    out = ins.mechanize(nav0, dth, dv, jnp.full(n, 1.0 / rate))
    vn = np.asarray(out.vel[:, 0])
    t = np.arange(1, n + 1) / rate
    crossings = t[1:][np.sign(vn[1:]) != np.sign(vn[:-1])]
    assert len(crossings) >= 2
    period = 2.0 * (crossings[1] - crossings[0])
    assert abs(period / 60.0 - 84.4) < 0.01 * 84.4, period / 60.0
    # and the theory at this latitude
    lat, h = float(truth.pos[0, 0]), float(truth.pos[0, 2])
    rm, rn = ins.radii(lat)
    theory = 2 * math.pi * math.sqrt(math.sqrt(float(rm * rn)) / float(ins.gravity(lat, h)))
    assert abs(period - theory) < 0.01 * theory


def test_coning_small_angle_agreement():
    """For a pure coning motion at small angle, the coning-compensated rotation vector matches
    the exact rotation to third order, the uncompensated sum does not."""
    a, w, dt = 1e-3, 2 * np.pi * 5, 0.01  # half-cone angle, coning rate, interval
    # omega(t) for q(t) = exp(a [0, cos wt, sin wt]) (small a): rates ~ a w [0, -sin, cos]
    def q_of(t):
        return ins.rotvec_to_quat(jnp.array([0.0, a * jnp.cos(w * t), a * jnp.sin(w * t)]))

    def omega(t):
        q, dq = jax.jvp(q_of, (t,), (1.0,))
        return 2.0 * ins.quat_mul(ins.quat_conj(q), dq)[1:]

    nodes, weights = np.polynomial.legendre.leggauss(12)

    def increment(t0, t1):
        tt = 0.5 * (t1 - t0) * nodes + 0.5 * (t1 + t0)
        return 0.5 * (t1 - t0) * sum(wi * omega(ti) for ti, wi in zip(tt, weights))

    th1, th2 = increment(0.0, dt), increment(dt, 2 * dt)
    exact = ins.quat_mul(ins.quat_conj(q_of(dt)), q_of(2 * dt))
    coned = ins.rotvec_to_quat(th2 + jnp.cross(th1, th2) / 12.0)
    plain = ins.rotvec_to_quat(th2)
    err = lambda q: float(jnp.linalg.norm(ins.quat_to_rotvec(ins.quat_mul(ins.quat_conj(exact), q))))
    assert err(coned) < 0.05 * err(plain)
