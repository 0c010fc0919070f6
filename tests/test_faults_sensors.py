"""Sensor faults end to end (issue 39, part 1; slow: each runs the 22-state filter through
``jaxnav run``): the simulated aided UAV flight with a dead or stuck z gyro, the accelerometer
in g, the lever arm's sign flipped, the IMU rolled by 90 deg, the gyro in degrees; and the
clean runs on which no check may fire: the same flight, the paper's inclined circle, and the
shipped real drive (with its mounting rolled by 90 deg as a fault)."""

import json
import shutil

import numpy as np
import pytest

from jaxnav import cli, pipeline
from jaxnav import io as nio

from .test_realdata import EXAMPLE

pytestmark = pytest.mark.slow

ROLL90 = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])


@pytest.fixture(scope="module")
def flight(tmp_path_factory):
    """150 s of the simulated UAV: 25 s at rest, a straight run, then turns from 70 s."""
    root = tmp_path_factory.mktemp("uav150")
    pipeline.simulate_to_files("uav", root, seed=3, duration=150.0)
    return root


def _run(root, name, capsys, *, truth=True, dtheta=None, dvel=None, **changes):
    """``jaxnav run`` of the flight with a corrupted IMU file and/or config changes; returns
    (exit status, stderr, summary)."""
    if dtheta is not None or dvel is not None:
        imu = nio.read_imu_text(root / "imu.txt")
        nio.write_imu_text(
            root / f"{name}.txt",
            nio.ImuData(
                t=imu.t,
                dtheta=imu.dtheta if dtheta is None else dtheta(imu.dtheta.copy()),
                dvel=imu.dvel if dvel is None else dvel(imu.dvel.copy()),
            ),
        )
        changes["imupath"] = root / f"{name}.txt"
    cfg = nio.load_config(root / "config.yaml").replace(outputpath=root / name, filter="ekf", **changes)
    nio.write_config(root / f"{name}.yaml", cfg)
    args = ["run", str(root / f"{name}.yaml")] + (["--truth", str(root / "truth.nav")] if truth else [])
    status = cli.main(args)
    err = capsys.readouterr().err
    path = root / name / "summary.json"
    return status, err, json.loads(path.read_text()) if path.exists() else None


def test_clean_flight_passes_every_check(flight, capsys):
    status, err, summary = _run(flight, "clean", capsys)
    assert status == 0, err
    assert summary["failed_checks"] == []
    assert {
        "specific_force",
        "gyro_at_rest",
        "tilt_at_rest",
        "yaw_rate",
        "nis_and_rejections",
        "nees",
    } <= set(summary["checks"])
    assert summary["checks"]["yaw_rate"]["value"] == pytest.approx(1.0, abs=0.05)


def _zero_z(d):
    d[:, 2] = 0.0
    return d


def _stuck_z(d):
    d[:, 2] = d[0, 2]  # its value at rest
    return d


@pytest.mark.parametrize("edit", [_zero_z, _stuck_z], ids=["dead", "stuck"])
def test_dead_or_stuck_z_gyro_fails(flight, capsys, edit):
    """Today: exit 0 and no failed check, yaw error 35 deg."""
    status, err, summary = _run(flight, f"z_{edit.__name__}", capsys, dtheta=edit)
    assert status == 3, err
    assert "yaw_rate" in summary["failed_checks"]
    assert "z gyro" in summary["checks"]["yaw_rate"]["message"] and "stuck or dead" in err


def test_accelerometer_in_g_fails_naming_the_units(flight, capsys):
    """Aided, the filter may finish (exit 3, the check failed) or diverge first (exit 4, nothing
    written: docs/guide/faults-checks.md); either way the message names the units."""
    status, err, summary = _run(flight, "acc_g", capsys, dvel=lambda d: d / 9.80665)
    assert status in (3, 4), err
    assert "in g instead of m/s^2" in err
    if status == 3:
        assert "specific_force" in summary["failed_checks"]
    else:
        assert "filter failed" in err and summary is None


def test_lever_arm_sign_flipped_fails_against_the_truth(flight, capsys):
    """Today: exit 0 with NEES 1025 in summary.json (position RMSE 1.13 m against 0.09 m)."""
    lever = nio.load_config(flight / "config.yaml").antlever
    status, err, summary = _run(flight, "lever", capsys, antlever=tuple(-v for v in lever))
    assert status == 3, err
    assert summary["failed_checks"] == ["nees"] and "lever arm" in err


def test_imu_rolled_by_90_deg_fails_in_summary(flight, capsys):
    status, err, summary = _run(
        flight, "roll90", capsys, dtheta=lambda d: d @ ROLL90.T, dvel=lambda d: d @ ROLL90.T
    )
    assert status == 3, err
    assert "tilt_at_rest" in summary["failed_checks"] and "imumount" in err


def test_gyro_in_degrees_names_the_units(flight, capsys):
    """The filter may fail numerically (exit 4, nothing written) or finish far off (exit 3, the
    checks failed): which one depends on round-off in the diverging run (``initbastd`` written
    as 1971.1122551973033 or ...035 mGal flips it). Either way the message names the units."""
    status, err, summary = _run(flight, "gyro_deg", capsys, dtheta=np.degrees)
    assert status in (3, 4), err
    assert "deg/s" in err
    if status == 3:
        assert "gyro_at_rest" in summary["failed_checks"]
        assert "deg/s" in summary["checks"]["gyro_at_rest"]["message"]
    else:
        assert "filter failed" in err and "The IMU data's own checks say why" in err
        assert summary is None


def test_paper_circle_passes_every_check(tmp_path, capsys):
    """The paper's Sec. 4 scenario (400 s inclined circle, ADIS16405 with its turn-on biases,
    the config's ACKF), clean: no check fires."""
    pipeline.simulate_to_files("circle", tmp_path, seed=0, preset="adis16405", duration=400.0)
    status = cli.main(["run", str(tmp_path / "config.yaml"), "--truth", str(tmp_path / "truth.nav")])
    err = capsys.readouterr().err
    assert status == 0, err
    summary = json.loads((tmp_path / "output" / "summary.json").read_text())
    assert summary["failed_checks"] == [] and "yaw_rate" in summary["checks"]


@pytest.fixture(scope="module")
def drive(tmp_path_factory):
    root = tmp_path_factory.mktemp("drive")
    for name in ("config.yaml", "gnss_1934_sf.pos", "imu_1934.csv", "imu_1934.csv.tag"):
        shutil.copy(EXAMPLE / name, root / name)
    return root


def _drive(root, name, capsys, **changes):
    cfg = nio.load_config(root / "config.yaml").replace(outputpath=root / name, **changes)
    nio.write_config(root / f"{name}.yaml", cfg)
    status = cli.main(["run", str(root / f"{name}.yaml")])
    err = capsys.readouterr().err
    return status, err, json.loads((root / name / "summary.json").read_text())


def test_real_drive_passes_every_check(drive, capsys):
    status, err, summary = _drive(drive, "clean", capsys)
    assert status == 0, err
    assert summary["failed_checks"] == []
    assert {"specific_force", "gyro_at_rest", "tilt_at_rest", "yaw_rate", "nis_and_rejections"} <= set(
        summary["checks"]
    )


def test_real_drive_mounting_rolled_by_90_deg_fails(drive, capsys):
    """imumount roll +90 deg: today a warning on stderr only, exit 0."""
    r, p, y = nio.load_config(drive / "config.yaml").imumount
    status, err, summary = _drive(drive, "mount", capsys, imumount=(r + 90.0, p, y))
    assert status == 3, err
    assert "tilt_at_rest" in summary["failed_checks"]
    assert "imumount" in summary["checks"]["tilt_at_rest"]["message"]
