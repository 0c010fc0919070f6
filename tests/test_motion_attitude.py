"""Motion files at any attitude, ramps completed inside the file, and the windowed evaluation.

* A tumbling file (pitch, roll and yaw each through 600 deg, as gnss-ins-sim's magnetometer
  calibration demo) is generated in both semantics; pure INS on its ideal IMU (the strapdown
  mechanization, started from the truth) closes on the truth.
* The Euler output at pitch +-90 deg: roll 0 and the whole rotation in the yaw, checked against
  the rotation matrix itself.
* ``0to100``-style files: the final rate command completes inside the file.
* The windowed channel evaluation equals the full sum over all segments (the definition)."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxnav import ins

HEADER0 = (
    "ini lat (deg),ini lon (deg),ini alt (m),ini vx_body (m/s),ini vy_body (m/s),"
    "ini vz_body (m/s),ini yaw (deg),ini pitch (deg),ini roll (deg)"
)
HEADER1 = (
    "command type,yaw (deg),pitch (deg),roll (deg),vx_body (m/s),vy_body (m/s),"
    "vz_body (m/s),command duration (s),GPS visibility"
)

TUMBLE = [
    (1, 0, 0, 0, 0, 0, 0, 2, 0),
    (1, 0, 0, 60, 1, 0, 0, 10, 0),  # roll through 600 deg while accelerating
    (1, 0, 0, 0, 0, 0, 0, 2, 0),
    (1, 0, 60, 0, 0, 0, 0, 10, 0),  # pitch through +-90 deg, 600 deg in all
    (1, 0, 0, 0, 0, 0, 0, 2, 0),
    (1, 60, 0, 0, -1, 0, 0, 10, 0),
    (1, 0, 0, 0, 0, 0, 0, 2, 0),
]


def write(path, initial, commands):
    lines = [HEADER0, ",".join(str(v) for v in initial), HEADER1]
    lines += [",".join(str(v) for v in c) for c in commands]
    path.write_text("\n".join(lines) + "\n")
    return path


def _pure_ins(traj, rate):
    truth = ins.simulate_truth(traj, rate)
    pitch = np.asarray(truth.euler)[:, 1]
    assert np.max(np.abs(pitch)) > math.radians(89.9)  # it passes the singularity
    assert np.all(np.isfinite(np.asarray(truth.euler)))
    nav0 = ins.NavState(truth.pos[0], truth.vel[0], truth.quat[0])
    out = ins.mechanize(nav0, truth.dtheta, truth.dvel, jnp.diff(truth.t))
    dp = np.asarray(jax.jit(jax.vmap(ins.ned_offset))(out.pos, truth.pos[1:]))
    dv = np.asarray(out.vel - truth.vel[1:])
    dots = np.abs(np.sum(np.asarray(out.quat) * np.asarray(truth.quat[1:]), axis=1))
    return (
        np.max(np.linalg.norm(dp, axis=1)),
        np.max(np.abs(dv)),
        np.max(2 * np.arccos(np.clip(dots, 0, 1))),
    )


def test_pure_ins_closes_on_a_tumbling_file(tmp_path):
    """The strapdown on the ideal IMU follows the truth through 600 deg of roll, pitch and
    yaw; what is left is the mechanization's own second-order algorithm error (it falls by 4
    when the rate doubles), and the attitude stays on the truth's."""
    path = write(tmp_path / "tumble.csv", (32, 120, 0, 0, 0, 0, 0, 0, 0), TUMBLE)
    traj = ins.load_motion_def(path)
    p100, v100, a100 = _pure_ins(traj, 100.0)
    p200, v200, a200 = _pure_ins(traj, 200.0)
    assert 3.5 < p100 / p200 < 4.5 and 3.5 < v100 / v200 < 4.5, (p100, p200, v100, v200)
    assert p100 < 0.1 and max(a100, a200) < 1e-6
    # gnss-ins-sim semantics: the same commands, the same closure
    gis = ins.load_motion_def(path, semantics="gnss-ins-sim", imu_rate=100.0)
    p, v, a = _pure_ins(gis, 100.0)
    assert p < 0.1 and v < 0.01 and a < 1e-6, (p, v, a)


@pytest.mark.parametrize("pitch", [90.0, -90.0])
def test_euler_output_at_the_singularity(pitch):
    for roll, yaw in [(30.0, 10.0), (-120.0, 75.0)]:
        C = ins.dcm_from_euler(jnp.radians(jnp.array([roll, pitch, yaw])))
        e = np.asarray(ins.euler_output(C))
        assert e[0] == 0.0 and abs(abs(math.degrees(e[1])) - 90.0) < 1e-6
        # the output describes the same rotation
        np.testing.assert_allclose(np.asarray(ins.dcm_from_euler(jnp.asarray(e))), np.asarray(C), atol=1e-7)
    # away from it, Groves Eq. 2.23 as before
    C = ins.dcm_from_euler(jnp.radians(jnp.array([30.0, 60.0, 10.0])))
    np.testing.assert_allclose(np.asarray(ins.euler_output(C)), np.asarray(ins.euler_from_dcm(C)))


def test_final_rate_completes_inside_the_file(tmp_path):
    """``0to100``: 10 m/s^2 for 10 s after a standstill ends at 100 m/s with zero acceleration
    (the ramp-out lies inside the file); the flag restores the cut at the last duration."""
    path = write(
        tmp_path / "0to100.csv",
        (32, 120, 0, 0, 0, 0, 0, 0, 0),
        [(1, 0, 0, 0, 0, 0, 0, 5, 1), (1, 0, 0, 0, 10, 0, 0, 10, 1)],
    )
    traj = ins.load_motion_def(path)
    assert traj.duration == pytest.approx(16.0)
    v, a = jax.jit(lambda tr, t: jax.jvp(tr.vel_ned, (t,), (jnp.ones_like(t),)))(
        traj, jnp.asarray(traj.duration)
    )
    assert float(jnp.linalg.norm(v)) == pytest.approx(100.0, abs=1e-9)
    assert float(jnp.linalg.norm(a)) < 1e-9
    cut = ins.load_motion_def(path, complete_final_ramp=False)
    assert cut.duration == pytest.approx(15.0)
    v_cut = jax.jit(lambda tr, t: tr.vel_ned(t))(cut, jnp.asarray(15.0))
    assert float(jnp.linalg.norm(v_cut)) == pytest.approx(95.0, abs=1e-9)


def _full_sum(traj, t):
    """The definition: c(t) = c0 + sum over every segment of Delta_i g_i(t)."""
    r = traj.ramp
    S = ins._trajectory.smoothstep_integral
    rate_g = (S(t, traj.t_start, r) - S(t, traj.t_start + traj.length, r)) / traj.length
    g = jnp.where(traj.is_rate, rate_g, ins._trajectory.smoothstep(t, traj.t_start, traj.length))
    return traj.c0 + g @ traj.delta


def test_windowed_channels_equal_the_full_sum(tmp_path):
    rng = np.random.default_rng(3)
    cmds = []
    for _ in range(40):
        kind = int(rng.integers(1, 6))
        d = float(rng.choice([0.3, 0.5, 1.0, 2.5, 7.0]))  # some shorter than the ramp
        cmds.append(
            (
                kind,
                round(rng.uniform(-5, 5), 2),
                round(rng.uniform(-2, 2), 2),
                0,
                round(rng.uniform(-1, 1), 2),
                0,
                0,
                d,
                1,
            )
        )
    traj = ins.load_motion_def(write(tmp_path / "w.csv", (32, 120, 0, 0, 0, 0, 0, 0, 0), cmds))
    assert traj.window >= 2
    t = jnp.linspace(0.0, traj.duration + 2.0, 4001)

    @jax.jit
    def both(tr, t):
        def f(s):
            return tr.channels(s), _full_sum(tr, s)

        return jax.vmap(f)(t), jax.vmap(jax.jacfwd(f))(t)

    (win, full), (dwin, dfull) = both(traj, t)
    np.testing.assert_allclose(np.asarray(win), np.asarray(full), atol=1e-9)
    np.testing.assert_allclose(np.asarray(dwin), np.asarray(dfull), atol=1e-9)
