"""RTK/MIMU integration on simulated data: convergence, large heading error, EKF ~ ACKF for small
errors, fix splitting. Bounds derive from the sensor spec: RTK 5/5/10 cm at 1 Hz and a
calibrated ADIS16405 (VRW 0.2 m/s/sqrt(h), ARW 2 deg/sqrt(h))."""

import numpy as np
import pytest

import jaxnav  # noqa: F401
from jaxnav.nav import (
    FLIGHT_CASES,
    StudySetup,
    build_steps,
    initial_cov,
    limit_attitude_spread,
    make_filter,
    run_study,
)


@pytest.fixture(scope="module")
def shu():
    start, (yaw, pitch, roll) = FLIGHT_CASES["shu"]
    setup = StudySetup(
        scenario="uav",
        preset="adis16405-calibrated",
        start=start,
        duration=start + 120,
        att_error_deg=(roll, pitch, yaw),
    )
    return run_study(setup, ("ekf", "ckf", "ackf", "ukf", "aukf"), seed=1)


@pytest.mark.parametrize("name", ["ekf", "ckf", "ackf", "ukf", "aukf"])
@pytest.mark.slow
def test_each_filter_converges(shu, name):
    res = shu[name]
    assert res.healthy
    r = res.rmse
    # Position near the RTK noise (0.05-0.1 m), velocity a few cm/s, attitude below a degree.
    assert r["position_m"] < 0.15 and r["velocity_mps"] < 0.10 and r["attitude_deg"] < 1.0, r


@pytest.mark.parametrize("name", ["ckf", "ackf", "ukf", "aukf"])
@pytest.mark.slow
def test_sigma_point_filters_are_consistent(shu, name):
    """Time-averaged NEES of the 9 navigation states within a factor 2 of its expectation 9 (a
    single run's time average is strongly correlated, so a chi-square band would be too tight)."""
    assert 4.5 < shu[name].nees9 < 18.0, shu[name].nees9


@pytest.mark.parametrize("att_std", [50.0])
@pytest.mark.slow
def test_large_heading_error_ackf_recovers_within_60s(att_std):
    """From the LHU 33 deg heading error, with an initial attitude sigma wide enough that the
    ACKF's points would wrap past 180 deg without limit_attitude_spread: attitude RMSE after
    30 s below 1 deg and |yaw| below 2 deg after 60 s."""
    start, (yaw, pitch, roll) = FLIGHT_CASES["lhu"]  # 33.2 deg yaw error
    assert abs(yaw) >= 30
    setup = StudySetup(
        scenario="uav",
        preset="adis16405-calibrated",
        start=start,
        duration=start + 90,
        att_error_deg=(roll, pitch, yaw),
        att_std_deg=att_std,
    )
    res = run_study(setup, ("ackf",), seed=2)["ackf"]
    k = np.searchsorted(res.t, 60.0)
    assert np.all(np.abs(np.degrees(res.err[k:, 8])) < 2.0)
    assert res.rmse["attitude_deg"] < 1.0 and res.rmse["position_m"] < 0.15, res.rmse


def test_limit_attitude_spread():
    """The largest attitude offset of an ACKF point is sqrt(39) sigma for a diagonal P0: a 50 deg
    sigma is scaled to 0.9 pi / sqrt(39); other blocks are untouched; the EKF keeps P0."""
    P0 = initial_cov(1.0, 0.5, np.radians(50.0), 1e-3, 1e-2, 1e-4, 1e-4)
    P1, s = limit_attitude_spread(make_filter("ackf"), P0)
    sig = np.sqrt(np.diag(np.asarray(P1)))
    np.testing.assert_allclose(sig[6:9], 0.9 * np.pi / np.sqrt(39.0), rtol=1e-12)
    assert s == pytest.approx(0.9 * np.pi / np.sqrt(39.0) / np.radians(50.0))
    np.testing.assert_array_equal(np.asarray(P1)[:6, :6], np.asarray(P0)[:6, :6])
    np.testing.assert_array_equal(np.asarray(P1)[9:, 9:], np.asarray(P0)[9:, 9:])
    # The plain CKF draws its points in 21 dims only: sqrt(21) sigma.
    P2, _ = limit_attitude_spread(make_filter("ckf"), P0)
    np.testing.assert_allclose(np.sqrt(np.diag(np.asarray(P2)))[6:9], 0.9 * np.pi / np.sqrt(21.0))
    P3, s3 = limit_attitude_spread(make_filter("ekf"), P0)
    assert s3 == 1.0 and P3 is not None and np.array_equal(np.asarray(P3), np.asarray(P0))
    P4, s4 = limit_attitude_spread(make_filter("ackf"), initial_cov(1, 1, np.radians(15.0), 1, 1, 1, 1))
    assert s4 == 1.0


@pytest.mark.slow
def test_ekf_and_ackf_agree_when_errors_are_tiny():
    # 61 s: the run is cut into the same 60 s chunks as the `shu` fixture's, so it reuses their
    # compiled EKF and ACKF programs
    setup = StudySetup(
        scenario="uav",
        preset="adis16405-calibrated",
        start=374.0,
        duration=435.0,
        pos_std=0.05,
        vel_std=0.02,
        att_std_deg=0.2,
    )
    res = run_study(setup, ("ekf", "ackf"), seed=3)
    d = res["ekf"].err - res["ackf"].err  # same truth: the difference of the estimates
    assert np.max(np.abs(d[:, 0:3])) < 0.02 and np.max(np.abs(np.degrees(d[:, 6:9]))) < 0.1


def test_fix_between_samples_is_applied_at_its_own_time():
    t = np.arange(1, 11) * 0.1
    dt = np.full(10, 0.1)
    steps = build_steps(
        t,
        np.ones((10, 3)),
        2 * np.ones((10, 3)),
        dt,
        np.array([0.25, 0.5]),
        np.zeros((2, 3)),
        np.full((2, 3), 0.1),
    )
    ts, has = np.asarray(steps.t), np.asarray(steps.has_z)
    np.testing.assert_allclose(ts[has], [0.25, 0.5])
    np.testing.assert_allclose(np.asarray(steps.us.dt).sum(), 1.0)
    np.testing.assert_allclose(np.asarray(steps.us.dtheta).sum(axis=0), 10.0)  # increments conserved
    assert int(np.asarray(steps.is_imu).sum()) == 10 and len(ts) == 11


@pytest.mark.slow
def test_large_turn_on_bias_needs_it_in_the_bias_model():
    """Full ADIS16405 turn-on biases (3 deg/s, 50 mg) on the circle: with the in-run-only
    Gauss-Markov sigma the EKF is overconfident; with the turn-on constant in the bias model's
    sigma it is consistent (NEES of the 9 navigation states near 9)."""
    base = StudySetup(duration=120.0, q_includes_turn_on=False)
    narrow = run_study(base, ("ekf",), seed=0)["ekf"].nees9
    wide = run_study(StudySetup(duration=120.0, q_includes_turn_on=True), ("ekf",), seed=0)["ekf"].nees9
    assert narrow > 30.0 and 4.5 < wide < 18.0, (narrow, wide)
