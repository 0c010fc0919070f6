"""`jaxnav simulate` and pure-INS `jaxnav run CONFIG --no-gnss` through the files."""

import numpy as np
import pytest

from jaxnav import cli, ins
from jaxnav import io as nio


@pytest.fixture(scope="module")
def uav_files(tmp_path_factory):
    out = tmp_path_factory.mktemp("uav")
    assert (
        cli.main(
            ["simulate", "uav", "--out", str(out), "--imu", "perfect", "--duration", "125", "--seed", "3"]
        )
        == 0
    )
    return out


def test_simulate_writes_kfgins_files(uav_files):
    imu = nio.read_imu_text(uav_files / "imu.txt")
    gnss = nio.read_gnss_text(uav_files / "gnss.txt")
    truth = nio.read_nav(uav_files / "truth.nav")
    cfg = nio.load_config(uav_files / "config.yaml")
    assert len(imu) == 125 * 50 and len(gnss) == 125 and len(truth) == 125 * 50 + 1
    np.testing.assert_allclose(np.diff(imu.t), 0.02, atol=1e-9)
    np.testing.assert_allclose(np.diff(gnss.t), 1.0, atol=1e-9)
    assert cfg.imupath == uav_files / "imu.txt" and cfg.starttime == truth.t[0]
    np.testing.assert_allclose(gnss.std_ned, np.tile([0.05, 0.05, 0.10], (125, 1)))
    np.testing.assert_allclose(cfg.initpos[:2], np.degrees([truth.lat_rad[0], truth.lon_rad[0]]))
    assert min(cfg.imunoise.arw) > 0 and min(cfg.initbgstd) > 0  # filter-ready floors


def test_pure_ins_from_config_120s(uav_files):
    assert cli.main(["run", str(uav_files / "config.yaml"), "--no-gnss"]) == 0
    nav = nio.read_nav(uav_files / "output" / "navresult.nav")
    truth = nio.read_nav(uav_files / "truth.nav")
    i = int(np.argmin(np.abs(nav.t - (truth.t[0] + 120.0))))
    j = int(np.argmin(np.abs(truth.t - nav.t[i])))
    assert abs(nav.t[i] - truth.t[j]) < 1e-6
    err = ins.ned_offset(
        np.array([nav.lat_rad[i], nav.lon_rad[i], nav.h[i]]),
        np.array([truth.lat_rad[j], truth.lon_rad[j], truth.h[j]]),
    )
    assert float(np.linalg.norm(err)) < 0.1


@pytest.mark.slow
def test_same_seed_same_files_and_different_seed_differs(tmp_path):
    for name, seed in (("a", 1), ("b", 1), ("c", 2)):
        cli.main(
            ["simulate", "static", "--out", str(tmp_path / name), "--duration", "5", "--seed", str(seed)]
        )
    a, b, c = ((tmp_path / n / "imu.txt").read_text() for n in "abc")
    assert a == b and a != c


def test_run_errors_are_clear(tmp_path, capsys):
    assert cli.main(["run", str(tmp_path / "missing.yaml")]) == 1
    assert "missing.yaml" in capsys.readouterr().err


def test_config_without_gnsspath_runs_pure_ins(uav_files, tmp_path):
    cfg = nio.load_config(uav_files / "config.yaml").replace(
        gnsspath=None, outputpath=tmp_path / "out", endtime=float(432000 + 10)
    )
    nio.write_config(tmp_path / "nognss.yaml", cfg)
    assert "gnsspath" not in (tmp_path / "nognss.yaml").read_text()
    assert cli.main(["run", str(tmp_path / "nognss.yaml")]) == 0
    nav = nio.read_nav(tmp_path / "out" / "navresult.nav")
    assert len(nav) == 500 and nav.t[-1] == pytest.approx(432010.0)
