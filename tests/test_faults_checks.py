"""Sensor-fault and unit self-checks (issue 39, part 1) on short simulated flights, without
running the 22-state filter: the IMU-only checks on the problem of a corrupted file, the
yaw-rate check with the true attitude as the "solution", the joint NIS/rejection and NEES checks
on constructed statistics, and one pure-INS ``jaxnav run`` (exit 3 on data in the wrong units).
The end-to-end filter runs are in tests/test_faults_sensors.py (slow)."""

import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxnav import cli, ins, pipeline
from jaxnav import io as nio
from jaxnav.nav import chi2_interval
from jaxnav.pipeline import _checks, _run
from jaxnav.pipeline._problem import build_problem

G = 9.80665
ROLL90 = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])


def _sim(tmp_path_factory, scenario, duration, preset="adis16405-calibrated"):
    root = tmp_path_factory.mktemp(scenario)
    pipeline.simulate_to_files(scenario, root, seed=3, duration=duration, preset=preset)
    return root


@pytest.fixture(scope="module")
def rest(tmp_path_factory):
    """20 s of the simulated static scenario (the IMU at rest, GNSS fixes)."""
    return _sim(tmp_path_factory, "static", 20.0)


@pytest.fixture(scope="module")
def circle(tmp_path_factory):
    """30 s of the paper's inclined circle (always moving and turning: 160 deg of course)."""
    return _sim(tmp_path_factory, "circle", 30.0)


def _variant(root, name, dtheta=lambda x: x, dvel=lambda x: x):
    """A copy of the flight's IMU file with the increments transformed."""
    imu = nio.read_imu_text(root / "imu.txt")
    nio.write_imu_text(
        root / f"{name}.txt",
        nio.ImuData(t=imu.t, dtheta=dtheta(imu.dtheta.copy()), dvel=dvel(imu.dvel.copy())),
    )
    return root / f"{name}.txt"


def _problem(root, gnss=True, **changes):
    cfg = nio.load_config(root / "config.yaml").replace(filter="ekf", **changes)
    return build_problem(cfg, gnss=gnss)


def _zero_z(d):
    d[:, 2] = 0.0
    return d


FAULTS = {  # name: (IMU file transform, the check that must fail, words its message must hold)
    "accel_in_g": (dict(dvel=lambda d: d / G), "specific_force", ("accelerometer", "in g instead")),
    "gyro_in_deg": (dict(dtheta=np.degrees), "gyro_at_rest", ("gyro", "deg/s")),
    "mount_roll_90": (
        dict(dtheta=lambda d: d @ ROLL90.T, dvel=lambda d: d @ ROLL90.T),
        "tilt_at_rest",
        ("mounting", "imumount"),
    ),
}


def _by_name(checks):
    return {c.name: c for c in checks}


@pytest.mark.parametrize("gnss", [True, False], ids=["aided", "ins"])
def test_imu_checks_pass_on_the_clean_flight(rest, gnss):
    checks = _by_name(_checks.imu_checks(_problem(rest, gnss=gnss)))
    assert set(checks) == {"specific_force", "gyro_at_rest", "tilt_at_rest"}
    assert all(c.ok for c in checks.values()), checks
    # the references: gravity at the start, the truth's level attitude
    lat, _, h = nio.load_config(rest / "config.yaml").initpos
    g = float(ins.gravity(jnp.asarray(np.radians(lat)), jnp.asarray(h)))
    assert abs(checks["specific_force"].value - g) < 0.02 * g
    roll, pitch = np.degrees(nio.read_nav(rest / "truth.nav").euler_rad[0, :2])
    assert checks["tilt_at_rest"].value == pytest.approx(max(abs(roll), abs(pitch)), abs=0.5)


@pytest.mark.parametrize("gnss", [True, False], ids=["aided", "ins"])
@pytest.mark.parametrize("fault", list(FAULTS))
def test_imu_checks_name_the_fault(rest, fault, gnss):
    edit, name, words = FAULTS[fault]
    problem = _problem(rest, gnss=gnss, imupath=_variant(rest, fault, **edit))
    checks = _by_name(_checks.imu_checks(problem))
    failed = [c.name for c in checks.values() if not c.ok]
    assert failed == [name], checks
    assert all(w in checks[name].message for w in words), checks[name].message
    assert str(problem.si.imupath) in checks[name].message or name != "specific_force"
    if name == "tilt_at_rest":  # the IMU turned by 90 deg about x: a 90 deg roll, +- the truth's
        assert checks[name].value == pytest.approx(90.0, abs=3.0)


def test_specific_force_is_the_gravity_at_rest_in_the_files_units(rest):
    """Accelerometer in g: the check's value is g / 9.80665 of the clean one (units are a
    factor, exactly)."""
    clean = _by_name(_checks.imu_checks(_problem(rest)))["specific_force"].value
    in_g = _by_name(
        _checks.imu_checks(_problem(rest, imupath=_variant(rest, "accel_in_g", **FAULTS["accel_in_g"][0])))
    )["specific_force"].value
    assert in_g == pytest.approx(clean / G, rel=1e-9)


def _true_solution(root, problem):
    """A "solution" that is the truth at the window's times (attitude from truth.nav)."""
    truth = nio.read_nav(root / "truth.nav")
    idx = np.searchsorted(truth.t, problem.window.t - 1e-6)
    q = np.asarray(jax.vmap(ins.quat_from_euler)(jnp.asarray(truth.euler_rad[idx])))
    mean = np.zeros((len(idx), 22))
    mean[:, :3] = np.column_stack([truth.lat_rad[idx], truth.lon_rad[idx], truth.h[idx]])
    mean[:, 3:6] = truth.vel_ned[idx]
    mean[:, 6:10] = q
    e = np.zeros(0)
    return _run.NavSolution(
        t=problem.window.t,
        mean=mean,
        sigma=None,
        cov_nav=None,
        fix_t=e,
        fix_nis=e,
        fix_rejected=np.zeros(0, bool),
    )


@pytest.mark.parametrize(
    "fault, gain, words",
    [
        ("clean", (0.95, 1.05), ()),
        ("z_gyro_dead", (-0.3, 0.3), ("z gyro", "stuck or dead")),
        ("z_gyro_stuck", (-0.3, 0.3), ("z gyro", "stuck or dead")),
        ("gyro_in_deg", (0.95 * 57.3, 1.05 * 57.3), ("deg/s",)),
        ("z_gyro_flipped", (-1.3, -0.7), ("sign",)),
    ],
)
def test_yaw_rate_against_the_gnss_course(circle, fault, gain, words):
    """The gain of the gyro heading change over the GNSS course change (the fixes' positions
    differenced): 1 on clean data, about 0 with the z gyro dead (0) or stuck (at 0.01 rad/s,
    a tenth of the turn rate), 57.3 with the gyro in degrees, -1 with the z axis flipped. (Stuck
    at the value of a constant turn it would be right, and pass.)"""
    edits = {
        "clean": lambda d: d,
        "z_gyro_dead": _zero_z,
        "z_gyro_stuck": lambda d: np.column_stack([d[:, :2], np.full(len(d), 0.01 * 0.02)]),
        "gyro_in_deg": np.degrees,
        "z_gyro_flipped": lambda d: d * np.array([1.0, 1.0, -1.0]),
    }
    problem = _problem(circle, imupath=_variant(circle, fault, dtheta=edits[fault]))
    checks = _by_name(
        _checks.sensor_checks(
            problem,
            _true_solution(circle, problem),
            nis_factor=_run.NIS_FACTOR,
            max_rejected=_run.MAX_REJECTED,
            min_fixes=10,
        )
    )
    yaw = checks["yaw_rate"]
    assert gain[0] <= yaw.value <= gain[1], yaw
    assert yaw.ok == (fault == "clean")
    assert all(w in yaw.message for w in words), yaw.message


def _with_fixes(problem, nis, rejected):
    """A "solution" with the given per-fix NIS and gate decisions (the rest unused)."""
    t = problem.window.t[:: max(1, len(problem.window.t) // len(nis))][: len(nis)]
    return _run.NavSolution(
        t=problem.window.t,
        mean=np.zeros((len(problem.window.t), 22)),
        sigma=None,
        cov_nav=None,
        fix_t=t,
        fix_nis=np.asarray(nis, float),
        fix_rejected=np.asarray(rejected, bool),
    )


def test_nis_and_rejections_each_just_under_their_limits_fail_together(circle):
    """The stuck-gyro case of issue 39: 8.3% rejected (limit 10%) and a mean NIS of 16.8 over
    the applied fixes (limit 5 x the 95% band's top, 17.3 for its 55 fixes): each check passes,
    the joint one does not; a clean NIS with the same rejections, or the same NIS without
    rejections, passes."""
    problem = _problem(circle)
    n, n_rej = 60, 5  # 5 / 60 = 8.3 %
    hi = chi2_interval(3, n - n_rej)[1] * _run.NIS_FACTOR
    nis_bad = np.full(n, 16.8 / 17.3 * hi)

    def run(nis, n_rejected):
        rej = np.zeros(n, bool)
        rej[:n_rejected] = True
        sol = _with_fixes(problem, np.where(rej, 100.0, nis), rej)
        return _by_name(_run.self_checks(problem, sol))

    both = run(nis_bad, n_rej)
    assert both["nis"].ok and both["rejected_fixes"].ok
    assert not both["nis_and_rejections"].ok
    assert "sensor fault" in both["nis_and_rejections"].message
    assert run(np.full(n, 3.0), n_rej)["nis_and_rejections"].ok
    assert run(nis_bad, 0)["nis_and_rejections"].ok


def test_nees_against_the_truth():
    """NEES 1022 (the flipped lever arm of issue 39) fails, naming the lever arm; 9 passes."""
    rmse = dict(position_m=1.14, velocity_mps=0.05, attitude_deg=0.3)
    bad = _checks.truth_checks(
        _run.TruthComparison(err=np.zeros((1, 9)), rmse_after_30s=rmse, nees9_mean_after_30s=1022.0)
    )
    assert [c.ok for c in bad] == [False] and "lever arm" in bad[0].message
    good = _checks.truth_checks(
        _run.TruthComparison(err=np.zeros((1, 9)), rmse_after_30s=rmse, nees9_mean_after_30s=9.0)
    )
    assert [c.ok for c in good] == [True]


def test_pure_ins_with_the_accelerometer_in_g_exits_3(rest, capsys):
    """Today: exit 0, no warning, a vertical error of kilometres. Now: exit 3, the failed check
    in summary.json and on stderr."""
    imu = _variant(rest, "accel_in_g", **FAULTS["accel_in_g"][0])
    cfg = nio.load_config(rest / "config.yaml").replace(imupath=imu, outputpath=rest / "ins_g")
    nio.write_config(rest / "ins_g.yaml", cfg)
    assert cli.main(["run", str(rest / "ins_g.yaml"), "--no-gnss"]) == 3
    err = capsys.readouterr().err
    assert "WARNING" in err and "specific_force" in err and "in g instead of m/s^2" in err
    summary = json.loads((rest / "ins_g" / "summary.json").read_text())
    assert summary["mode"] == "ins" and summary["failed_checks"] == ["specific_force"]


def test_a_failed_filter_names_the_imu_fault(rest, monkeypatch):
    """When the filter fails numerically (exit 4), the IMU-only checks say why."""

    def boom(*args, **kwargs):
        raise FloatingPointError("the ekf filter failed at t = 1.000 s")

    monkeypatch.setattr(_run, "solve", boom)
    imu = _variant(rest, "gyro_in_deg", **FAULTS["gyro_in_deg"][0])
    cfg = nio.load_config(rest / "config.yaml").replace(imupath=imu, outputpath=rest / "fpe", filter="ekf")
    with pytest.raises(FloatingPointError, match="failed at t = 1.000 s.*deg/s"):
        pipeline.run_config(cfg, plots=False)
