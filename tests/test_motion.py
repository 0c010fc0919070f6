"""User trajectories: motion-definition CSV and KF-GINS .nav truth (jaxnav.ins._motion).

The motion definition is checked against an independent NumPy integration of the README's
definition (quintic profiles, body velocity rotated by the ZYX Euler angles, WGS-84 position
rates integrated by RK4), and its IMU increments against the strapdown mechanization."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxnav  # noqa: F401
from jaxnav import ins, io
from jaxnav.cli import main
from jaxnav.nav import StudySetup, run_mc

HEADER0 = (
    "ini lat (deg),ini lon (deg),ini alt (m),ini vx_body (m/s),ini vy_body (m/s),"
    "ini vz_body (m/s),ini yaw (deg),ini pitch (deg),ini roll (deg)"
)
HEADER1 = (
    "command type,yaw (deg),pitch (deg),roll (deg),vx_body (m/s),vy_body (m/s),"
    "vz_body (m/s),command duration (s),GPS visibility"
)
INITIAL = (30.5, 114.3, 20.0, 0.0, 0.0, 0.0, 45.0, 0.0, 0.0)
# straight from rest, a right turn at constant rate, a climb, a GNSS-blind straight, a banked turn
COMMANDS = [
    (1, 0, 0, 0, 0, 0, 0, 5, 1),
    (2, 45, 0, 0, 8, 0, 0, 6, 1),
    (1, 9, 0, 0, 0, 0, 0, 10, 1),
    (5, 0, 4, 0, 8, 0, 0, 4, 1),
    (1, 0, 0, 0, 0.1, 0, 0, 6, 1),
    (3, 0, -4, 0, 0, 0, 0, 4, 1),
    (1, 0, 0, 0, 0, 0, 0, 8, 0),
    (4, 200, 0, 10, -2, 0.5, 0, 7, 1),
]


def write_motion(path, initial=INITIAL, commands=COMMANDS, headers=True):
    lines = [HEADER0] if headers else []
    lines.append(",".join(str(v) for v in initial))
    if headers:
        lines.append(HEADER1)
    lines += [",".join(str(v) for v in c) for c in commands]
    path.write_text("\n".join(lines) + "\n")
    return path


# ---- an independent reading of the README's definition -----------------------------------------
def _s(x):
    x = np.clip(x, 0.0, 1.0)
    return x**3 * (10 - 15 * x + 6 * x**2)


def _S(t, a, r):
    """int_{-inf}^t s((u - a) / r) du."""
    x = np.clip((t - a) / r, 0.0, None)
    ramp = r * (x**4 * (2.5 - 3 * x + x**2))
    return np.where(x >= 1.0, r * (x - 0.5), ramp)


def reference_channels(t, initial=INITIAL, commands=COMMANDS, ramp=1.0):
    """(yaw, pitch, roll [rad], vx, vy, vz [m/s]) at the times ``t`` (NumPy)."""
    c_end = np.r_[np.radians(initial[6:9]), initial[3:6]]
    out = np.tile(c_end, (len(t), 1))
    t0 = 0.0
    for kind, *cmd, d, _vis in commands:
        cmd = np.r_[np.radians(cmd[:3]), cmd[3:]]
        if kind == 1:
            delta = cmd * d
            g = (_S(t, t0, ramp) - _S(t, t0 + d, ramp)) / d
        else:
            att = cmd[:3] - c_end[:3] if kind in (2, 4) else cmd[:3]
            vel = cmd[3:] - c_end[3:] if kind in (2, 5) else cmd[3:]
            delta = np.r_[att, vel]
            g = _s((t - t0) / d)
        out += g[:, None] * delta[None, :]
        c_end = c_end + delta
        t0 += d
    return out


def _dcm(yaw, pitch, roll):
    cy, sy, cp, sp, cr, sr = (
        math.cos(yaw),
        math.sin(yaw),
        math.cos(pitch),
        math.sin(pitch),
        math.cos(roll),
        math.sin(roll),
    )
    Rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    Ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    Rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    return Rz @ Ry @ Rx


def reference_vel(t, **kw):
    ch = reference_channels(np.atleast_1d(t), **kw)
    return np.stack([_dcm(*c[:3]) @ c[3:] for c in ch])


def reference_positions(times, h=0.01, **kw):
    """RK4 of d(lat, lon, h)/dt from the WGS-84 radii, at ``times`` (multiples of ``h``)."""
    a, e2 = 6378137.0, 6.69437999014e-3
    n = int(round(max(times) / h))
    v_half = reference_vel(np.arange(2 * n + 1) * (h / 2), **kw)  # velocities at the RK4 nodes

    def rate(v, p):
        s2 = math.sin(p[0]) ** 2
        M = a * (1 - e2) / (1 - e2 * s2) ** 1.5
        N = a / math.sqrt(1 - e2 * s2)
        return np.array([v[0] / (M + p[2]), v[1] / ((N + p[2]) * math.cos(p[0])), -v[2]])

    p = np.array([math.radians(INITIAL[0]), math.radians(INITIAL[1]), INITIAL[2]])
    out, want = [], {int(round(t / h)): i for i, t in enumerate(times)}
    for k in range(n + 1):
        if k in want:
            out.append(p.copy())
        if k == n:
            break
        v0, vm, v1 = v_half[2 * k], v_half[2 * k + 1], v_half[2 * k + 2]
        k1 = rate(v0, p)
        k2 = rate(vm, p + h / 2 * k1)
        k3 = rate(vm, p + h / 2 * k2)
        k4 = rate(v1, p + h * k3)
        p = p + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return np.array(out)


@pytest.fixture(scope="module")
def motion_file(tmp_path_factory):
    return write_motion(tmp_path_factory.mktemp("motion") / "drive.csv")


@pytest.fixture(scope="module")
def motion_truth(motion_file):
    traj = ins.scenario(str(motion_file))
    return traj, ins.simulate_truth(traj, 50.0)


def test_channels_velocity_and_attitude_match_the_definition(motion_truth):
    traj, truth = motion_truth
    assert traj.duration == sum(c[7] for c in COMMANDS)
    t = np.asarray(truth.t)
    ref = reference_channels(t)
    C = np.stack([_dcm(*c[:3]) for c in ref])
    C_jax = np.asarray(jax.vmap(ins.dcm_from_quat)(truth.quat))
    np.testing.assert_allclose(C_jax, C, atol=1e-12)
    vel = np.einsum("tij,tj->ti", C, ref[:, 3:])
    np.testing.assert_allclose(np.asarray(truth.vel), vel, atol=1e-12)
    # the commands' end states: 45 deg then +90 (10 s at 9 deg/s) then the absolute 200 deg
    yaw = np.degrees(ref[:, 0])
    assert abs(yaw[t.searchsorted(30.0)] - 135.0) < 1e-9
    assert abs(yaw[-1] - 200.0) < 1e-9 and abs(np.degrees(ref[-1, 2]) - 10.0) < 1e-9


def test_positions_match_an_independent_integration(motion_truth):
    _, truth = motion_truth
    times = [10.0, 25.0, 40.0, 50.0]
    ref = reference_positions(times)
    t = np.asarray(truth.t)
    for target, p_ref in zip(times, ref):
        p = np.asarray(truth.pos)[int(round(target * 50))]
        d = np.asarray(ins.ned_offset(jnp.asarray(p_ref), jnp.asarray(p)))
        assert np.linalg.norm(d) < 1e-6, (target, d)
    assert t[-1] == pytest.approx(50.0)


def test_increments_drive_the_mechanization_along_the_truth(motion_truth):
    """The exact increments fed to the strapdown mechanization reproduce the trajectory
    (algorithmic error only, millimetres over the whole drive)."""
    _, truth = motion_truth
    nav0 = ins.NavState(truth.pos[0], truth.vel[0], truth.quat[0])
    out = ins.mechanize(nav0, truth.dtheta, truth.dvel, jnp.diff(truth.t))
    dp = np.asarray(ins.ned_offset(out.pos[-1], truth.pos[-1]))
    assert np.linalg.norm(dp) < 0.01, dp
    assert np.linalg.norm(np.asarray(out.vel[-1] - truth.vel[-1])) < 1e-3


@pytest.mark.slow
def test_gnss_visibility_hides_fixes(motion_file, tmp_path):
    out = tmp_path / "sim"
    assert main(["simulate", str(motion_file), "--out", str(out)]) == 0
    gnss = io.read_gnss_text(out / "gnss.txt")
    t = gnss.t - gnss.t[0] + 1.0  # first fix at 1 s
    blind = (t >= 35.0) & (t < 43.0)  # segment 7
    assert not blind.any()
    assert len(gnss) == 50 - 8
    nav = io.read_nav(out / "truth.nav")
    assert len(nav) == 50 * 50 + 1


@pytest.mark.slow
def test_mc_on_a_motion_definition_uses_only_visible_fixes(motion_file):
    res = run_mc(
        StudySetup(scenario=str(motion_file), preset="adis16405-calibrated", burn_in=10.0), ("ekf",), runs=2
    )
    assert res.per_filter["ekf"].n_updates == 50 - 8
    assert res.per_filter["ekf"].healthy.all()
    rm = res.rmse("ekf")["position_m"]
    assert np.all(rm < 1.0), rm


@pytest.mark.slow
def test_nav_truth_round_trip(tmp_path):
    """A KF-GINS truth of the circle, interpolated back: the same increments and positions."""
    assert main(["simulate", "circle", "--out", str(tmp_path), "--duration", "20"]) == 0
    traj = ins.scenario(str(tmp_path / "truth.nav"))
    assert isinstance(traj, ins.NavTrajectory) and traj.duration == pytest.approx(20.0)
    truth = ins.simulate_truth(traj, 50.0)
    circle = ins.simulate_truth(ins.scenario("circle"), 50.0, duration=20.0)
    # cubic interpolation of 50 Hz records: the increments agree far below sensor noise
    np.testing.assert_allclose(np.asarray(truth.dtheta), np.asarray(circle.dtheta), atol=1e-8)
    np.testing.assert_allclose(np.asarray(truth.dvel), np.asarray(circle.dvel), atol=1e-7)
    assert traj.max_position_gap(truth) < 1e-3


@pytest.mark.parametrize(
    "edit, message",
    [
        (lambda c: c[:2] + [(6, 0, 0, 0, 0, 0, 0, 5, 1)], "line 6, column 1 (command type)"),
        (lambda c: c[:1] + [(1, 0, 0, 0, 0, 0, 0, -5, 1)], "line 5, column 8 (command duration (s))"),
        (lambda c: c[:1] + [(1, 0, 0, 0, 0, 0, 0, 5, 2)], "line 5, column 9 (GPS visibility)"),
        (lambda c: c[:1] + [(1, 0, 0, 0, 0, 0, 5)], "line 5: expected 9 comma-separated fields"),
        (lambda c: c[:1] + [(1, "x", 0, 0, 0, 0, 0, 5, 1)], "line 5, column 2 (yaw (deg))"),
    ],
)
def test_errors_name_the_line_and_field(tmp_path, edit, message):
    path = write_motion(tmp_path / "bad.csv", commands=edit(list(COMMANDS)))
    with pytest.raises(ValueError, match=message.replace("(", r"\(").replace(")", r"\)")):
        ins.load_motion_def(path)


def test_cli_reports_a_bad_file_without_traceback(tmp_path, capsys):
    path = write_motion(tmp_path / "bad.csv", commands=[(1, 0, 0, 0, 0, 0, 0, 0, 1)])
    assert main(["simulate", str(path), "--out", str(tmp_path / "o")]) == 1
    err = capsys.readouterr().err
    assert "bad.csv line 4" in err and "Traceback" not in err
    assert not (tmp_path / "o").exists()


def test_headers_are_optional(tmp_path):
    a = ins.load_motion_def(write_motion(tmp_path / "a.csv"))
    b = ins.load_motion_def(write_motion(tmp_path / "b.csv", headers=False))
    np.testing.assert_array_equal(np.asarray(a.delta), np.asarray(b.delta))
