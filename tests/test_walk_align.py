"""Alignment on a log whose static start is not all at rest (issue 38, part 1): the IMU rest
test, the tilt carried to the start, the static noise on a short window, the messages, and the
self-checks of the alignment against the filter (NumPy references, closed forms)."""

from __future__ import annotations

import math
import types

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from jaxnav.nav._align import (
    _static_noise,
    align_static_heading,
    carry_tilt,
    format_below,
    imu_rest,
)

G = 9.80
LAT = math.radians(40.0)
OMEGA_IE = 7.292115e-5


def _static_log(
    T=12.0,
    dt=0.01,
    roll=2.0,
    pitch=-1.0,
    yaw=30.0,
    bias=(1e-3, -2e-3, 3e-3),
    sg=2e-4,
    sa=5e-3,
    handle=(3.0, 9.0),
    rate_deg=15.0,
    seed=0,
):
    """A log at rest with white noise (rate std ``sg`` rad/s, specific force ``sa`` m/s^2 per
    sample), handled in place during ``handle`` (the body turns about x and y, back and forth,
    up to ``rate_deg`` deg/s, ending where it started)."""
    rng = np.random.default_rng(seed)
    n = int(round(T / dt))
    t = np.arange(1, n + 1) * dt
    C = Rotation.from_euler("ZYX", [math.radians(yaw), math.radians(pitch), math.radians(roll)])
    w_e = C.inv().apply(OMEGA_IE * np.array([math.cos(LAT), 0.0, -math.sin(LAT)]))
    a, b = handle
    on = (t > a) & (t <= b)
    ph = 2 * math.pi * (t - a) / (b - a)
    turn = np.zeros((n, 3))
    turn[on, 0] = math.radians(rate_deg) * np.sin(2 * ph[on])
    turn[on, 1] = math.radians(rate_deg) * np.sin(ph[on])
    # the body's attitude through the handling, and the specific force it senses
    att = [C]
    for k in range(1, n):
        att.append(att[-1] * Rotation.from_rotvec(turn[k] * dt))
    f = np.stack([r.inv().apply([0.0, 0.0, -G]) for r in att])
    dth = (turn + w_e + np.asarray(bias)) * dt + rng.normal(0, sg, (n, 3)) * dt
    dv = f * dt + rng.normal(0, sa, (n, 3)) * dt
    return t, dth, dv, np.full(n, dt), C, w_e


def _gnss(t_move=12.5, yaw=30.0, T=20.0):
    tg = np.arange(0, T, 0.25)
    speed = np.clip(tg - t_move, 0, None) * 2.0
    y = math.radians(yaw)
    return tg, np.column_stack([speed * math.cos(y), speed * math.sin(y), np.zeros_like(tg)])


def test_rest_test_finds_the_rest_before_the_handling_and_names_it():
    t, dth, dv, dt, _, _ = _static_log()
    rest = imu_rest(t, dth, dv, dt, min_span=2.0)
    # rest 0-3 s, handling 3-9 s, rest 9-12 s: the last rest lasting 2 s is 9-12 s
    assert rest.start == pytest.approx(9.0, abs=0.26)
    assert rest.end == pytest.approx(12.0, abs=0.26)
    assert rest.longest[1] - rest.longest[0] == pytest.approx(3.0, abs=0.3)
    a, b, rate = max(rest.moving, key=lambda m: m[1] - m[0])
    assert a == pytest.approx(3.0, abs=0.26) and b == pytest.approx(9.0, abs=0.26)
    assert math.degrees(rate) == pytest.approx(15.0, rel=0.1)
    # the noise floor is a low percentile of the block spreads of the sensor's noise (2e-4
    # rad/s, 5e-3 m/s^2 per sample): a little below it, never above
    assert np.all(rest.gyro_noise > 0.7 * 2e-4) and np.all(rest.gyro_noise < 2e-4)
    assert np.all(rest.accel_noise > 0.7 * 5e-3) and np.all(rest.accel_noise < 5e-3)


def test_alignment_levels_on_the_rest_only_and_carries_the_tilt():
    """The GNSS says static until 12.5 s; the IMU was turned at 3-9 s. Levelled on the rest
    (7-11.75 s: the GNSS moves from 12.75 s, the margin cuts 1 s), roll, pitch and bias are the
    truth's; on the whole window
    (rest test off) the tilt is off by the attitudes the handling went through."""
    t, dth, dv, dt, C, w_e = _static_log(handle=(3.0, 7.0))
    tg, vel = _gnss()
    al = align_static_heading(t, dth, dv, dt, tg, vel, LAT, min_static=2.0)
    assert al.static_start >= 7.0 - 1e-9 and al.static_end <= 11.75 + 1e-9
    assert math.degrees(al.level_roll) == pytest.approx(2.0, abs=0.02)
    assert math.degrees(al.level_pitch) == pytest.approx(-1.0, abs=0.02)
    # bias: the static mean less the Earth rate at the levelled attitude; the sample noise of
    # the mean over >= 2 s is 2e-4 / sqrt(200) = 1.4e-5 rad/s
    np.testing.assert_allclose(al.gyro_bias, [1e-3, -2e-3, 3e-3], atol=6e-5)
    assert al.notes and "3.00-7.00 s" in al.notes[0]
    assert "platform" in al.notes[0] and "vehicle" not in al.notes[0]
    off = align_static_heading(t, dth, dv, dt, tg, vel, LAT, rest_test=False)
    err = lambda a: math.degrees(
        math.hypot(
            a.level_roll - math.radians(2.0),  # noqa: E731
            a.level_pitch + math.radians(1.0),
        )
    )
    assert err(off) > 0.5 and err(al) < 0.02


def test_refused_window_names_times_and_rates_and_formats_below_the_limit():
    t, dth, dv, dt, _, _ = _static_log(handle=(1.95, 12.0))
    tg, vel = _gnss()
    with pytest.raises(ValueError) as e:
        align_static_heading(t, dth, dv, dt, tg, vel, LAT, min_static=2.0)
    msg = str(e.value)
    assert "refused" in msg and "deg/s" in msg and "needs at least 2.0 s" in msg
    assert "(2.0 s)" not in msg and "vehicle" not in msg
    # the GNSS-only path: 1.95 s of data must not read "2.0 s"
    tg = np.round(np.arange(0, 20, 0.05), 9)
    vel = np.column_stack([np.where(tg >= 1.95 - 1e-9, 2.0, 0.0), np.zeros((len(tg), 2))])
    with pytest.raises(ValueError, match=r"only 1\.9 s of IMU data before the platform moves"):
        align_static_heading(t, dth, dv, dt, tg, vel, LAT, min_static=2.0, margin=0.0)


@pytest.mark.parametrize("x,limit", [(1.95, 2.0), (1.999, 2.0), (4.99999, 5.0), (0.5, 2.0), (2.9, 3.0)])
def test_format_below_never_reads_as_the_limit(x, limit):
    s = format_below(x, limit)
    assert float(s) < limit and float(s) <= x
    assert abs(float(s) - x) < 0.1


def test_static_noise_on_a_short_window_is_unbiased_and_says_why_when_too_short():
    """3 s at 100 Hz (a tenth-of-the-window block): over 300 windows the mean estimate is the
    density within the std estimator's bias (c4(9 dof) = 0.97) and its sampling error."""
    rng = np.random.default_rng(7)
    dt, n = 0.01, 300
    t = np.arange(1, n + 1) * dt
    q = np.array([1e-3, 2e-3, 5e-4])
    est = []
    for _ in range(300):
        dth = rng.standard_normal((n, 3)) * q * np.sqrt(dt)
        arw, vrw, why = _static_noise(t, dth, dth, np.full(n, dt), with_reason=True)
        assert why is None
        est.append(arw / q)
    ratio = np.mean(est, axis=0)
    assert np.all(ratio > 0.93) and np.all(ratio < 1.02)
    arw, vrw, why = _static_noise(t[:12], dth[:12], dth[:12], np.full(12, dt), with_reason=True)
    assert arw is None and vrw is None and "too short" in why


def test_carry_tilt_matches_the_composed_rotation():
    """Carrying roll/pitch through body increments equals the tilt of the composed rotation
    (Rodrigues, NumPy), and a turn about the vertical leaves the tilt alone."""
    roll, pitch = math.radians(3.0), math.radians(-2.0)
    rng = np.random.default_rng(1)
    inc = rng.normal(0, 0.01, (200, 3))
    dt = np.full(200, 0.01)

    def rod(v):
        a = np.linalg.norm(v)
        k = v / a
        K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
        return np.eye(3) + math.sin(a) * K + (1 - math.cos(a)) * K @ K

    cr, sr, cp, sp = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch)
    C = np.array([[cp, sp * sr, sp * cr], [0, cr, -sr], [-sp, cp * sr, cp * cr]])
    for v in inc:
        C = C @ rod(v)
    r_ref, p_ref = math.atan2(C[2, 1], C[2, 2]), -math.asin(C[2, 0])
    r, p = carry_tilt(roll, pitch, inc, dt, np.zeros(3))
    assert r == pytest.approx(r_ref, abs=1e-10) and p == pytest.approx(p_ref, abs=1e-10)
    # level body turning about its z axis (the vertical): the tilt stays zero
    r, p = carry_tilt(0.0, 0.0, np.tile([0, 0, 0.02], (100, 1)), np.full(100, 0.01), np.zeros(3))
    assert abs(r) < 1e-12 and abs(p) < 1e-12
    # a constant rate equal to `rate` is removed (the bias)
    r, p = carry_tilt(
        roll, pitch, np.tile([1e-4, 0, 0], (100, 1)), np.full(100, 0.01), np.array([1e-2, 0, 0])
    )
    assert r == pytest.approx(roll, abs=1e-12) and p == pytest.approx(pitch, abs=1e-12)


def _check_inputs(b_align, b_filter, s0, s_f, t_end=100.0, gbstd=1e-5, T=3600.0):
    from jaxnav.ins import STATE, TANGENT

    P0 = np.zeros((21, 21))
    P0[TANGENT.gyro_bias, TANGENT.gyro_bias] = np.diag(np.full(3, s0**2))
    problem = types.SimpleNamespace(
        si=types.SimpleNamespace(corrtime=T, gbstd=np.full(3, gbstd)),
        init=types.SimpleNamespace(gyro_bias=np.asarray(b_align, float)),
        P0=P0,
        alignment=types.SimpleNamespace(static_start=0.0, static_end=5.0),
    )
    mean = np.zeros((2, 22))
    mean[-1, STATE.gyro_bias] = b_filter
    sigma = np.zeros((2, 21))
    sigma[-1, TANGENT.gyro_bias] = s_f
    return problem, types.SimpleNamespace(t=np.array([0.0, t_end]), mean=mean, sigma=sigma)


def test_gyro_bias_check_fails_beyond_three_combined_sigma():
    from jaxnav.pipeline._align_checks import _bias_check

    s0, s_f = 1e-3, 2e-4
    b = np.array([1e-3, -2e-3, 5e-4])
    decay = math.exp(-100.0 / 3600.0)
    s_prior = math.sqrt(s0**2 * decay**2 + 1e-10 * (1 - decay**2))
    lim = 3 * math.sqrt(s_prior**2 + s_f**2)
    ok = _bias_check(*_check_inputs(b, b * decay + [0.9 * lim, 0, 0], s0, s_f))
    assert ok.ok
    bad = _bias_check(*_check_inputs(b, b * decay + [0, -1.1 * lim, 0], s0, s_f))
    assert not bad.ok and "not at rest" in bad.message and "deg/h" in bad.message
