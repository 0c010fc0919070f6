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


def test_local_earth_equals_the_exact_terms_near_its_centre():
    """The shared expansion (addition theorems and short series) against the closed forms: to
    round-off within 1 km at every latitude to 80 deg, and 1e-12 at 30 km up to 60 deg (the
    error grows as (r / R * max(1, tan lat))^5; the docstring's claim)."""
    for lat0 in (0.0, 0.6, 1.0, 1.4):
        loc = ins.local_earth(jnp.asarray(lat0), jnp.asarray(250.0))
        for r, tol in ((10.0, 2e-15), (1e3, 5e-15), (3e4, 1e-12 if lat0 <= 1.05 else 1e-7)):
            for sgn in (1.0, -1.0):
                lat, h = lat0 + sgn * r / 6.4e6, 250.0 + sgn * 0.3 * r
                exact = np.array(ins.earth_terms(jnp.asarray(lat), jnp.asarray(h)))
                approx = np.array(loc(jnp.asarray(lat), jnp.asarray(h)))
                np.testing.assert_allclose(approx, exact, rtol=tol, atol=1e-300)
    e = ins.earth_terms(jnp.asarray(0.6), jnp.asarray(250.0))
    rm, rn = ins.radii(jnp.asarray(0.6))
    np.testing.assert_allclose(
        [e.inv_rm_h, e.inv_rn_h, e.g],
        [1 / (rm + 250.0), 1 / (rn + 250.0), ins.gravity(jnp.asarray(0.6), 250.0)],
        rtol=1e-15,
    )


def test_process_at_points_equals_the_process_per_point():
    """``InsProcess.points`` (Earth terms shared through ``local_earth``; ``InsProcess.columns``
    the same with the points as columns) equals ``vmap`` of the process at sigma-point-like spreads (metres, and 2 km): the navigation states to
    1e-14 relative and the sensor states exactly."""
    spec = ins.imu_preset("adis16405")
    proc = ins.InsProcess(corr_time=jnp.asarray(spec.corr_time))
    rng = np.random.default_rng(0)
    for spread_m in (5.0, 2000.0):
        n = 40
        pos = np.array([0.6, 2.0, 300.0]) + rng.normal(size=(n, 3)) * np.array(
            [spread_m / 6.4e6, spread_m / 6.4e6, spread_m]
        )
        q = rng.normal(size=(n, 4))
        q /= np.linalg.norm(q, axis=1, keepdims=True)
        X = jnp.asarray(
            np.concatenate([pos, 20 * rng.normal(size=(n, 3)), q, 1e-3 * rng.normal(size=(n, 12))], axis=1)
        )
        W = jnp.asarray(rng.normal(size=(n, 18)) * 1e-3)
        u = ins.ImuSample(
            dtheta_prev=jnp.array([0.01, -0.02, 0.03]),
            dvel_prev=jnp.array([0.1, 0.0, -0.2]),
            dtheta=jnp.array([0.012, -0.018, 0.031]),
            dvel=jnp.array([0.12, 0.01, -0.19]),
            dt=jnp.asarray(0.02),
        )
        got = np.asarray(proc.points(X, W, u))
        # the columns form, which the sigma-point filters call, is the same arithmetic
        np.testing.assert_array_equal(np.asarray(proc.columns(X.T, W.T, u)).T, got)
        ref = np.asarray(jax.vmap(proc, in_axes=(0, 0, None))(X, W, u))
        np.testing.assert_allclose(got[:, :2], ref[:, :2], rtol=1e-15)
        np.testing.assert_allclose(got[:, 2:10], ref[:, 2:10], rtol=1e-14, atol=1e-14)
        np.testing.assert_array_equal(got[:, 10:], ref[:, 10:])


def test_strapdown_rows_takes_tuples_arrays_and_rows_of_a_larger_array_alike():
    """``strapdown_rows``'s vectors as tuples of components, as arrays with the components on
    the first axis, or as ``RowsOf`` rows of the state array (what ``InsProcess`` passes, so that
    the stages get whole arrays): the same arithmetic, bit for bit; and it is the single-point
    ``strapdown_step`` at each point (with the same Earth terms, ``local_earth``)."""
    rng = np.random.default_rng(4)
    n = 9
    X = np.zeros((10, n))
    X[:3] = (
        np.array([0.6, 2.0, 300.0])[:, None] + rng.normal(size=(3, n)) * np.array([1e-6, 1e-6, 5.0])[:, None]
    )
    X[3:6] = 20 * rng.normal(size=(3, n))
    q = rng.normal(size=(4, n))
    X[6:] = q / np.linalg.norm(q, axis=0)
    X = jnp.asarray(X)
    inc = [jnp.asarray(rng.normal(size=(3, n)) * s) for s in (0.01, 0.1, 0.01, 0.1)]
    dt = jnp.asarray(0.02)
    earth = ins.local_earth(jnp.asarray(0.6), jnp.asarray(300.0))  # scalar terms: one point only
    as_tuples = ins.strapdown_rows(
        *(tuple(X[i] for i in range(a, b)) for a, b in ((0, 3), (3, 6), (6, 10))),
        *(tuple(v) for v in inc),
        dt,
        earth,
    )
    as_arrays = ins.strapdown_rows(X[0:3], X[3:6], X[6:10], *inc, dt, earth)
    as_rows_of = ins.strapdown_rows(
        ins.RowsOf(X, 0, 3), ins.RowsOf(X, 3, 3), ins.RowsOf(X, 6, 4), *inc, dt, earth
    )
    flat = lambda out: np.stack([np.asarray(c) for part in out for c in part])  # noqa: E731
    np.testing.assert_array_equal(flat(as_arrays), flat(as_tuples))
    np.testing.assert_array_equal(flat(as_rows_of), flat(as_tuples))
    for i in range(n):
        nav = ins.strapdown_step(
            ins.NavState(X[:3, i], X[3:6, i], X[6:, i]), *(v[:, i] for v in inc), dt, earth
        )
        np.testing.assert_allclose(
            np.concatenate([nav.pos, nav.vel, nav.quat]), flat(as_tuples)[:, i], rtol=1e-15, atol=1e-17
        )
