"""Never a silent wrong answer: each fault of a realistic user on a short simulated flight, what
the user sees, the exit status and the outputs."""

import json

import numpy as np
import pytest

from jaxnav import cli, pipeline
from jaxnav import io as nio

DURATION = 60.0


@pytest.fixture(scope="module")
def flight(tmp_path_factory):
    """A simulated UAV flight (KF-GINS files, 50 Hz IMU, 1 Hz fixes) and its clean EKF run."""
    root = tmp_path_factory.mktemp("flight")
    pipeline.simulate_to_files("uav", root, seed=3, duration=DURATION)
    clean = pipeline.run_config(_cfg(root, root / "clean"), truth_path=root / "truth.nav", plots=False)
    return root, clean


def _cfg(root, out, **changes):
    cfg = nio.load_config(root / "config.yaml").replace(outputpath=out, filter="ekf")
    return cfg.replace(**changes)


def _write_config(root, name, **changes):
    path = root / f"{name}.yaml"
    nio.write_config(path, _cfg(root, root / name, **changes))
    return path


def _edit_imu(root, name, keep):
    imu = nio.read_imu_text(root / "imu.txt")
    nio.write_imu_text(root / f"{name}.txt", imu.select(keep(imu.t)))
    return root / f"{name}.txt"


def test_short_imu_hole_is_bridged_and_reported(flight, capsys):
    """0.9 s of IMU samples missing, with a fix inside: bridged, a warning naming the time and
    length, the gap in summary.json, and the position still within 0.3 m RMS of the truth."""
    root, clean = flight
    t0 = float(nio.read_imu_text(root / "imu.txt").t[0])
    a = t0 + 40.5  # the fix at t0 + 41 s lies inside (a, a + 0.9]
    imu = _edit_imu(root, "imu_hole", lambda t: ~((t > a) & (t <= a + 0.9)))
    cfg = _write_config(root, "hole", imupath=imu)
    status = cli.main(["run", str(cfg), "--truth", str(root / "truth.nav")])
    err = capsys.readouterr().err
    assert status == 0, err
    assert "bridged a gap" in err and f"between t = {a:.3f}" in err
    summary = json.loads((root / "hole" / "summary.json").read_text())
    (gap,) = summary["imu_gaps"]
    assert gap["bridged"] and gap["missing_s"] == pytest.approx(0.9, abs=1e-6)
    assert summary["rmse_after_30s"]["position_m"] <= 0.3
    assert clean.truth.rmse_after_30s["position_m"] < 0.3


def test_long_imu_gap_is_refused_naming_line_and_time(flight, capsys):
    root, _ = flight
    t0 = float(nio.read_imu_text(root / "imu.txt").t[0])
    imu = _edit_imu(root, "imu_drop", lambda t: ~((t > t0 + 20) & (t <= t0 + 25)))
    cfg = _write_config(root, "drop", imupath=imu)
    assert cli.main(["run", str(cfg)]) == 1
    err = capsys.readouterr().err
    assert "imu_drop.txt line" in err and "5.000 s without IMU data" in err and "imugapmax" in err
    assert "Traceback" not in err and not (root / "drop").exists()


def test_outliers_are_rejected_and_listed(flight, capsys):
    """10 m outliers in 2% of the fixes: the gate rejects them, summary.json lists their times,
    the position RMSE stays within 1.5x the clean run's."""
    root, clean = flight
    g = nio.read_gnss_text(root / "gnss.txt")
    bad = np.zeros(len(g), bool)
    bad[[13, 37]] = True  # 2 of 61 fixes
    lat = g.lat_rad + bad * 10.0 / 6.4e6
    nio.write_gnss_text(
        root / "gnss_out.txt", nio.GnssData(t=g.t, lat_rad=lat, lon_rad=g.lon_rad, h=g.h, std_ned=g.std_ned)
    )
    cfg = _write_config(root, "outliers", gnsspath=root / "gnss_out.txt")
    assert cli.main(["run", str(cfg), "--truth", str(root / "truth.nav")]) == 0
    summary = json.loads((root / "outliers" / "summary.json").read_text())
    np.testing.assert_allclose(summary["rejected_fixes"]["t"], g.t[bad])
    assert summary["rmse_after_30s"]["position_m"] <= 1.5 * clean.truth.rmse_after_30s["position_m"]
    assert "2 of" in capsys.readouterr().err


def test_no_fix_used_fails_loudly(flight, capsys):
    """Every GNSS epoch inside a (simulated) outage: the outputs are written, summary.json names
    the failed check, a WARNING block says why, exit status 3. (GNSS and IMU spans that do not
    overlap at all are an input error: tests/test_faults_inputs.py.)"""
    root, _ = flight
    t0 = float(nio.read_gnss_text(root / "gnss.txt").t[0])
    cfg = _write_config(
        root,
        "nofix",
        isuseoutage=True,
        outagetime=t0 - 1.0,
        outagelen=DURATION + 10.0,
        outageperiod=10 * DURATION,
    )
    assert cli.main(["run", str(cfg)]) == 3
    err = capsys.readouterr().err
    assert "WARNING" in err and "no GNSS fix was used" in err
    summary = json.loads((root / "nofix" / "summary.json").read_text())
    assert summary["failed_checks"] == ["fixes_used"] and summary["fixes_used"] == 0
    assert (root / "nofix" / "navresult.nav").exists()


def test_gyro_in_degrees_fails_loudly(flight, capsys):
    root, _ = flight
    imu = nio.read_imu_text(root / "imu.txt")
    nio.write_imu_text(
        root / "imu_deg.txt", nio.ImuData(t=imu.t, dtheta=np.degrees(imu.dtheta), dvel=imu.dvel)
    )
    cfg = _write_config(root, "deg", imupath=root / "imu_deg.txt")
    assert cli.main(["run", str(cfg)]) == 3
    err = capsys.readouterr().err
    assert "WARNING" in err and ("gyro in deg" in err or "rejected by the gate" in err)


def test_bad_paths_are_refused_before_computing(flight, capsys, monkeypatch):
    """An output path that is a file, a config path that is a folder, a missing --truth: a
    clear message, exit 1, no traceback, and nothing computed."""
    root, _ = flight
    monkeypatch.setattr(
        pipeline._run, "build_problem", lambda *a, **k: pytest.fail("computed before checking the paths")
    )
    (root / "a_file").write_text("x")
    cfg = _write_config(root, "pathfile")
    text = (root / "pathfile.yaml").read_text().replace('outputpath: "pathfile"', 'outputpath: "a_file"')
    (root / "pathfile.yaml").write_text(text)
    assert cli.main(["run", str(cfg)]) == 1
    assert "a_file is a file, not a folder" in capsys.readouterr().err
    assert cli.main(["run", str(root)]) == 1
    assert "is a folder; expected a YAML configuration file" in capsys.readouterr().err
    cfg = _write_config(root, "notruth")
    assert cli.main(["run", str(cfg), "--truth", str(root / "missing.nav")]) == 1
    err = capsys.readouterr().err
    assert "--truth" in err and "does not exist" in err and "Traceback" not in err


def test_outputs_are_all_or_nothing(flight, tmp_path):
    """A writer failing half way leaves the earlier output set untouched; a pure-INS run into
    the folder of an aided run removes the files it does not produce."""
    root, clean = flight
    out = root / "clean"
    before = {p.name: p.read_bytes() for p in out.iterdir()}

    def boom(path):
        raise OSError(28, "No space left on device", str(path))

    writers = {"navresult.nav": lambda p: p.write_text("new"), "std.txt": boom}
    with pytest.raises(OSError):
        pipeline.write_output_set(out, writers)
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    # An output name that is a folder is refused before anything is written.
    (tmp_path / "std.txt").mkdir()
    with pytest.raises(ValueError, match="std.txt is a folder"):
        pipeline.run_config(_cfg(root, tmp_path), plots=False)
    # A read-only output file (one the user protected) is refused before computing, exit 1.
    (out / "std.txt").chmod(0o444)
    cfg_path = root / "ro.yaml"
    nio.write_config(cfg_path, _cfg(root, out))
    assert cli.main(["run", str(cfg_path)]) == 1
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    (out / "std.txt").chmod(0o644)
    # --no-gnss into the aided folder: only its own files remain, listed in summary.json.
    report = pipeline.run_config(_cfg(root, out), gnss=False)
    assert sorted(p.name for p in out.iterdir()) == ["navresult.nav", "summary.json"]
    assert json.loads((out / "summary.json").read_text())["outputs"] == list(report.outputs)


def test_zero_initial_std_is_a_schema_error(flight, tmp_path):
    root, _ = flight
    text = (root / "config.yaml").read_text()
    start = text.index("initposstd:")
    end = text.index("\n", start)
    (tmp_path / "c.yaml").write_text(text[:start] + "initposstd: [0, 0, 0]" + text[end:])
    with pytest.raises(ValueError, match=r"key 'initposstd' must be a list of 3 positive numbers"):
        nio.load_config(tmp_path / "c.yaml")


def test_memory_does_not_keep_covariances(flight):
    """navigate keeps per IMU step 43 floats (state and sigmas), not the 21 x 21 covariance."""
    root, _ = flight
    prob = pipeline.build_problem(_cfg(root, root / "mem"))
    sol = pipeline.solve(prob)
    assert sol.cov_nav is None and sol.sigma.shape == (len(sol.t), 21)
    assert sol.mean.nbytes + sol.sigma.nbytes == len(sol.t) * 43 * 8


def test_bridged_samples_restore_a_constant_rate_exactly(tmp_path):
    """Constant rates with 0.5 s of samples missing: the bridge restores the missing samples'
    times and increments (linear interpolation is exact for constant and linear rates) and marks
    them with the gap noise factor; a longer gap than imugapmax is refused."""
    rate = np.array([0.01, -0.02, 0.03])
    acc = np.array([0.1, 0.0, -9.8])
    t = 100.0 + 0.02 * np.arange(1, 501)
    full = nio.ImuData(t=t, dtheta=np.tile(rate * 0.02, (500, 1)), dvel=np.tile(acc * 0.02, (500, 1)))
    hole = (t > 104.0) & (t <= 104.5)
    nio.write_imu_text(tmp_path / "imu.txt", full.select(~hole))
    si = _gap_config(tmp_path, imugapmax=1.0).si()
    imu = pipeline.read_imu(si)
    w = pipeline.imu_window(imu, si)
    np.testing.assert_allclose(w.t, t, atol=1e-9)
    np.testing.assert_allclose(w.dtheta, full.dtheta, atol=1e-15)
    np.testing.assert_allclose(w.dvel, full.dvel, atol=1e-14)
    np.testing.assert_array_equal(w.noise_scale[hole], 10.0)
    np.testing.assert_array_equal(w.noise_scale[~hole], 1.0)
    (gap,) = w.gaps
    assert gap.line == int(np.flatnonzero(~hole & (t > 104.0))[0] - hole.sum() + 1)
    with pytest.raises(
        ValueError,
        match=r"imu.txt line \d+: 0.500 s without IMU data between t = "
        r"104.000 and 104.520 s",
    ):
        pipeline.imu_window(imu, _gap_config(tmp_path, imugapmax=0.4).si())


def _gap_config(tmp_path, **changes):
    return nio.NavConfig(
        imupath=tmp_path / "imu.txt",
        outputpath=tmp_path / "out",
        imudatarate=50.0,
        starttime=100.0,
        initpos=(30.0, 114.0, 20.0),
        initvel=(0.0, 0.0, 0.0),
        initatt=(0.0, 0.0, 0.0),
        initposstd=(1.0, 1.0, 1.0),
        initvelstd=(0.1, 0.1, 0.1),
        initattstd=(1.0, 1.0, 1.0),
        imunoise=nio.ImuNoise(
            arw=(0.1,) * 3,
            vrw=(0.1,) * 3,
            gbstd=(10.0,) * 3,
            abstd=(100.0,) * 3,
            gsstd=(100.0,) * 3,
            asstd=(100.0,) * 3,
            corrtime=1.0,
        ),
        antlever=(0.0, 0.0, 0.0),
        **changes,
    )


@pytest.mark.slow
def test_heading_stays_consistent_at_a_long_standstill(tmp_path):
    """The simulated UAV lands at 700 s and stands still (heading unobservable with position
    fixes): over 300 s of standing the yaw error stays within 3 sigma in >= 95% of the epochs,
    because the config's Gauss-Markov bias sigmas include the turn-on spread (with the in-run
    sigma alone the z-gyro bias estimate decays towards zero and the yaw error leaves its band).
    NEES of the 9 navigation states, flight and standstill separately: near 9 in both."""
    pipeline.simulate_to_files("uav", tmp_path, seed=0, duration=1000.0)
    cfg = nio.load_config(tmp_path / "config.yaml").replace(filter="ekf", outputpath=tmp_path / "o")
    rep = pipeline.run_config(cfg, truth_path=tmp_path / "truth.nav", plots=False)
    t = rep.solution.t - rep.solution.t[0]
    yaw_sigma = rep.solution.sigma[:, 8]
    stand = t > 720.0
    ratio = np.abs(rep.truth.err[:, 8]) / yaw_sigma
    assert np.mean(ratio[stand] <= 3.0) >= 0.95
    nees = np.einsum(
        "si,si->s", rep.truth.err, np.linalg.solve(rep.solution.cov_nav, rep.truth.err[..., None])[..., 0]
    )
    fly = (t > 30.0) & (t < 690.0)
    assert 3.0 < nees[fly].mean() < 20.0 and 3.0 < nees[stand].mean() < 20.0, (
        nees[fly].mean(),
        nees[stand].mean(),
    )
