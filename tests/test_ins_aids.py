"""Aiding observations (GNSS velocity at a lever arm, ZUPT/ZARU, non-holonomic constraint) and the
standstill detector, against independent references: finite differences of the antenna's ECEF
position along a mechanized trajectory, a brute-force NumPy GLRT, and the real drive."""

import dataclasses
import json
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxnav import ins, pipeline
from jaxnav import io as nio
from jaxnav.ins import STATE

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "rtklibexplorer_drive"


def _state(euler=(0.1, -0.05, 2.0), vel=(8.0, -3.0, 0.2), bg=(1e-3, -2e-3, 5e-4), sg=(2e-3, -1e-3, 3e-3)):
    pos = np.array([np.radians(40.1), np.radians(-105.1), 1600.0])
    q = np.asarray(ins.quat_from_euler(jnp.asarray(euler)))
    return jnp.asarray(np.concatenate([pos, vel, q, bg, np.zeros(3), sg, np.zeros(3)]))


def _sample(omega_true, x, dt=0.02):
    """An ImuSample whose raw increment measures ``omega_true`` through the state's bias and
    scale factor (Eq. 1: raw = (1 + s) omega dt + b dt)."""
    bg, sg = np.asarray(x[STATE.gyro_bias]), np.asarray(x[STATE.gyro_scale])
    dth = ((1 + sg) * np.asarray(omega_true) + bg) * dt
    z = jnp.zeros(3)
    return ins.ImuSample(
        dtheta_prev=jnp.asarray(dth), dvel_prev=z, dtheta=jnp.asarray(dth), dvel=z, dt=jnp.asarray(dt)
    )


def test_body_rate_inverts_the_gyro_error_model():
    x = _state()
    w = np.array([0.3, -0.2, 0.5])
    np.testing.assert_allclose(ins.body_rate(x, _sample(w, x)), w, rtol=1e-12)
    zero = ins.ImuSample(
        dtheta_prev=jnp.zeros(3),
        dvel_prev=jnp.zeros(3),
        dtheta=jnp.ones(3),
        dvel=jnp.zeros(3),
        dt=jnp.asarray(0.0),
    )
    assert np.all(np.asarray(ins.body_rate(x, zero)) == 0.0)  # a padding step: no NaN
    g = jax.grad(lambda a: ins.body_rate(a, zero).sum())(x)
    assert np.all(np.isfinite(g))


def test_gnss_velocity_is_the_time_derivative_of_the_antenna_position():
    """h(x, u) against a central difference of the antenna's ECEF position ``r + C_b^e l`` with
    the attitude rotating at the body rate (and the Earth's), rotated to NED."""
    lever = np.array([0.4, -0.3, -1.2])
    x = _state()
    w_ib = np.array([0.2, -0.1, 0.6])  # rad/s, true body rate
    h = ins.GnssVelocityObservation(jnp.asarray(lever))(x, _sample(w_ib, x))
    pos, vel = np.asarray(x[STATE.pos]), np.asarray(x[STATE.vel])
    C_bn = np.asarray(ins.dcm_from_quat(x[STATE.quat]))
    C_ne = np.asarray(ins.dcm_ecef_from_ned(pos[0], pos[1]))
    v_e = C_ne @ vel
    w_ie_e = np.array([0.0, 0.0, ins.OMEGA_IE])

    def antenna(tau):
        # C_b^e(t) = exp(-[w_ie]t) C_b^e(0) exp([w_ib] t): Earth-fixed frame, inertial body rate.
        from scipy.spatial.transform import Rotation

        C_be = (
            Rotation.from_rotvec(-w_ie_e * tau).as_matrix()
            @ C_ne
            @ C_bn
            @ Rotation.from_rotvec(w_ib * tau).as_matrix()
        )
        return v_e * tau + C_be @ lever  # minus r0 (it cancels; keeps the difference exact)

    eps = 1e-4
    fd = C_ne.T @ (antenna(eps) - antenna(-eps)) / (2 * eps)
    np.testing.assert_allclose(np.asarray(h), fd, atol=1e-7)


def test_nhc_is_the_body_velocity_of_the_vehicle_point():
    """The NHC residual is the lateral and vertical velocity of the vehicle point in the
    vehicle frame: the GNSS-velocity observation at that point rotated into it; a car driving
    straight along its x axis gives zero."""
    lever = np.array([-1.0, 0.2, 1.5])
    mount = np.radians([1.0, -2.0, 3.0])
    C_vb = np.asarray(ins.dcm_from_euler(jnp.asarray(mount)))
    x = _state()
    u = _sample(np.array([0.05, 0.02, 0.4]), x)
    nhc = ins.NhcObservation(C_bv=jnp.asarray(C_vb.T), lever_arm=jnp.asarray(lever))
    C_bn = np.asarray(ins.dcm_from_quat(x[STATE.quat]))
    v_point = np.asarray(ins.GnssVelocityObservation(jnp.asarray(lever))(x, u))
    np.testing.assert_allclose(np.asarray(nhc(x, u)), (C_vb.T @ C_bn.T @ v_point)[1:], atol=1e-12)
    # Straight along the body x axis, no rotation, no lever: no lateral or vertical velocity.
    q = np.asarray(x[STATE.quat])
    v_straight = C_bn @ np.array([10.0, 0.0, 0.0])
    x2 = x.at[STATE.vel].set(jnp.asarray(v_straight))
    still = ins.ImuSample(
        dtheta_prev=jnp.zeros(3),
        dvel_prev=jnp.zeros(3),
        dtheta=(
            jnp.asarray(x[STATE.gyro_bias])
            + (1 + x[STATE.gyro_scale]) * (C_bn.T @ np.asarray(ins.omega_ie_n(x[0])))
        )
        * 0.02,
        dvel=jnp.zeros(3),
        dt=jnp.asarray(0.02),
    )
    plain = ins.NhcObservation(C_bv=jnp.eye(3), lever_arm=jnp.zeros(3))
    np.testing.assert_allclose(np.asarray(plain(x2, still)), 0.0, atol=1e-12)
    assert q.shape == (4,)


def test_zaru_predicts_the_gyro_output_at_rest():
    x = _state(vel=(0.0, 0.0, 0.0))
    C_bn = np.asarray(ins.dcm_from_quat(x[STATE.quat]))
    lat = float(x[0])
    w_b = C_bn.T @ (ins.OMEGA_IE * np.array([np.cos(lat), 0.0, -np.sin(lat)]))
    expect = (1 + np.asarray(x[STATE.gyro_scale])) * w_b + np.asarray(x[STATE.gyro_bias])
    np.testing.assert_allclose(np.asarray(ins.ZaruObservation()(x)), expect, rtol=1e-12)
    np.testing.assert_array_equal(np.asarray(ins.ZuptObservation()(x)), 0.0)


def test_glrt_statistic_matches_a_brute_force_window():
    rng = np.random.default_rng(1)
    n, W, g = 200, 7, 9.8
    f = rng.normal(0, 0.2, (n, 3)) + np.array([0.1, -0.2, -g])
    w = rng.normal(0, 0.01, (n, 3))
    got = ins.standstill_statistic(f, w, W, 0.1, 0.01, g)
    for k in range(n):
        lo = min(max(k - W // 2, 0), n - W)
        fk, wk = f[lo : lo + W], w[lo : lo + W]
        u = fk.mean(axis=0) / np.linalg.norm(fk.mean(axis=0))
        ref = np.mean(np.sum((fk - g * u) ** 2, axis=1) / 0.1**2 + np.sum(wk**2, axis=1) / 0.01**2)
        assert got[k] == pytest.approx(ref, rel=1e-9)


def test_detector_finds_a_standstill_and_trims_its_ends():
    """5 s moving (vibration and turning), 6 s at rest, 5 s moving at 100 Hz: the detector finds
    the rest, trimmed by twice its window at both ends, and nothing else."""
    rng = np.random.default_rng(2)
    dt = 0.01
    t = np.arange(1, 1601) * dt
    rest = (t > 5.0) & (t <= 11.0)
    f = np.where(rest[:, None], 0.03, 1.0) * rng.standard_normal((len(t), 3)) + [0, 0, -9.8]
    w = np.where(rest[:, None], 1e-3, 0.2) * rng.standard_normal((len(t), 3))
    still = ins.detect_standstill(
        t,
        w * dt,
        f * dt,
        np.full(len(t), dt),
        window_s=0.5,
        sigma_a=0.05,
        sigma_w=np.radians(0.2),
        threshold=15.0,
        g=9.8,
        min_duration=1.0,
    )
    runs = pipeline.standstill_intervals(t, still)
    assert len(runs) == 1
    a, b = runs[0]
    assert 5.0 + 1.0 <= a <= 5.0 + 1.4 and 11.0 - 1.4 <= b <= 11.0 - 1.0, runs


@pytest.mark.slow
def test_drive_aids_and_smoother(tmp_path, capsys):
    """The drive example (aids on) over its first 180 s with one 20 s outage, through
    ``jaxnav run --smooth``: every aid is applied, the NHC keeps the car on its road during the
    outage (a smaller end-of-outage error than without aids), the RTS smoother, which also uses
    the fixes after the outage, stays within 1 m throughout it, and the summary names the
    alignment, the aids and the standstills."""
    from jaxnav import cli

    base = nio.load_config(EXAMPLE / "config.yaml").replace(
        filter="ekf",
        endtime=243480.0,
        isuseoutage=True,
        outagetime=243400.0,
        outagelen=20.0,
        outageperiod=1000.0,
    )
    ends = {}
    for name, cfg in (("aids", base), ("none", base.replace(gnssvel=False, zupt=False, nhc=False))):
        cfg = cfg.replace(outputpath=tmp_path / name)
        if name == "aids":
            path = tmp_path / "aids.yaml"
            nio.write_config(path, cfg)
            assert cli.main(["run", str(path), "--smooth"]) == 0
            capsys.readouterr()
            cfg = nio.load_config(path)
            smoothed = pipeline.evaluate(cfg, tmp_path / name / "smoothed.nav").outage_windows[0]
            s = json.loads((tmp_path / name / "summary.json").read_text())
            assert {"smoothed.nav", "smoothed_std.txt", "smoothed_imuerror.txt"} <= set(s["outputs"])
            assert set(s["aids"]) == {"velocity", "zupt", "zaru", "nhc"}
            assert s["aids"]["nhc"]["updates"] > 100 and s["aids"]["velocity"]["updates"] > 100
            assert s["aids"]["zupt"]["updates"] > 0 and s["standstill"]
            assert s["alignment"]["heading_epoch_s"] > s["alignment"]["static_window_s"][1]
            for k in ("velocity", "nhc"):  # their std are set for consistency (config.yaml)
                v = s["aids"][k]
                assert v["nis_expected"] / 4 < v["nis_mean"] < 4 * v["nis_expected"], s["aids"]
        else:
            pipeline.run_config(cfg, plots=False, progress=False)
        ends[name] = pipeline.evaluate(cfg).outage_windows[0]["horizontal_end"]
    assert ends["aids"] < 0.5 * ends["none"], ends
    assert smoothed["horizontal_max"] < 1.0 and smoothed["horizontal_end"] < ends["aids"], smoothed


def test_gnssvel_without_velocities_is_a_clear_error():
    from jaxnav.nav import build_steps

    si = nio.load_config(EXAMPLE / "config.yaml").si()
    t = np.arange(1, 11) * 0.1
    z3 = np.zeros((10, 3))
    pos = np.tile([0.7, -1.8, 1600.0], (2, 1))
    fixes = pipeline.Fixes(t=np.array([0.5, 1.0]), pos=pos, std=np.full((2, 3), 0.02), n_outage=0)
    steps = build_steps(t, z3, z3, np.full(10, 0.1), fixes.t, fixes.pos, fixes.std)
    window = pipeline.ImuWindow(t=t, dtheta=z3, dvel=z3, dt=np.full(10, 0.1))
    with pytest.raises(ValueError, match="gnssvel is set but the file has no velocities"):
        pipeline.plan_aids(si, window, steps, fixes, np.zeros(3), 9.8)


def test_static_noise_recovers_a_known_white_noise_density():
    """Alignment's noise estimate on a static start: white rate noise of density q [unit/sqrt(s)]
    sampled at 100 Hz over 200 s gives back q within 15% (the 1 s Allan deviation)."""
    from jaxnav.nav._align import _static_noise

    rng = np.random.default_rng(4)
    dt, n = 0.01, 20000
    t = np.arange(1, n + 1) * dt
    q_g, q_a = np.array([1e-3, 2e-3, 5e-4]), np.array([0.01, 0.02, 0.005])
    dth = rng.standard_normal((n, 3)) * q_g * np.sqrt(dt)
    dv = rng.standard_normal((n, 3)) * q_a * np.sqrt(dt) + np.array([0, 0, -9.8]) * dt
    arw, vrw = _static_noise(t, dth, dv, np.full(n, dt))
    np.testing.assert_allclose(arw, q_g, rtol=0.15)
    np.testing.assert_allclose(vrw, q_a, rtol=0.15)
    # a short window is measured on shorter blocks (tests/test_walk_align.py); too few samples
    # for 5 blocks give nothing
    assert _static_noise(t[:12], dth[:12], dv[:12], np.full(12, dt)) == (None, None)


def test_kfgins_gnss_text_velocity_block_feeds_the_velocity_aid(tmp_path):
    """A 13-column KF-GINS GNSS text (velocity block and its std) gives the velocity aid its
    measurements and per-epoch std; `gnssvelstd` replaces the std."""
    from jaxnav.nav import build_steps

    n = 5
    vel = np.column_stack([np.arange(n), -np.arange(n), np.full(n, 0.1)]).astype(float)
    vstd = np.full((n, 3), 0.07)
    g = nio.GnssData(
        t=100.0 + np.arange(n),
        lat_rad=np.full(n, 0.7),
        lon_rad=np.full(n, -1.8),
        h=np.full(n, 1600.0),
        std_ned=np.full((n, 3), 0.02),
        vel_ned=vel,
        vel_std=vstd,
    )
    nio.write_gnss_text(tmp_path / "gnss.txt", g)
    si = (
        nio.load_config(EXAMPLE / "config.yaml")
        .replace(gnssformat="kfgins", gnssdecimate=None, gnssfloat=None, gnsspath=tmp_path / "gnss.txt")
        .si()
    )
    fixes = pipeline.fixes_used(pipeline.read_gnss(si), si)
    np.testing.assert_allclose(fixes.vel, vel)
    t = 99.0 + 0.5 * np.arange(1, 12)
    z3 = np.zeros((len(t), 3))
    steps = build_steps(t, z3, z3, np.full(len(t), 0.5), fixes.t, fixes.pos, fixes.std)
    window = pipeline.ImuWindow(t=t, dtheta=z3, dvel=z3, dt=np.full(len(t), 0.5))
    for override, want in ((None, 0.07), ((0.3, 0.3, 0.3), 0.3)):
        s2 = dataclasses.replace(
            si,
            gnssvel=True,
            zupt=False,
            nhc=False,
            gnssvelstd=None if override is None else np.array(override),
        )
        out, plan = pipeline.plan_aids(s2, window, steps, fixes, np.zeros(3), 9.8)
        (aid,) = out.aids
        k = np.flatnonzero(np.asarray(aid.has_z))
        np.testing.assert_allclose(np.asarray(aid.zs)[k], vel)
        np.testing.assert_allclose(np.sqrt(np.diagonal(np.asarray(aid.Rs)[k], axis1=1, axis2=2)), want)
        assert plan.counts == {"velocity": n} and plan.observations[0].uses_input
