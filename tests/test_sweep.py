"""Parameter sweeps without recompiling (jaxnav.nav.run_sweep, jaxnav mc --sweep)."""

import json

import numpy as np
import pytest

import jaxnav  # noqa: F401
from jaxnav.cli import main
from jaxnav.nav import StudySetup, run_mc, run_study, run_sweep, with_params

SETUP = StudySetup(duration=40.0, preset="adis16405-calibrated")  # as the CLI test: one compile


@pytest.fixture(scope="module")
def sweep():
    return run_sweep(
        SETUP, {"yaw_error_deg": [0.0, 10.0], "rtk_scale": [1.0, 3.0]}, ("ekf",), runs=2, progress=False
    )


@pytest.mark.slow
def test_grid_order_and_one_compile(sweep):
    np.testing.assert_array_equal(sweep.grid, [[0, 1], [0, 3], [10, 1], [10, 3]])
    assert sweep.keys == ("yaw_error_deg", "rtk_scale")
    assert sweep.info["compiles"] == {"ekf": 1}
    assert [r.setup.att_error_deg[2] for r in sweep.results] == [0, 0, 10, 10]
    assert [r.setup.rtk_scale for r in sweep.results] == [1, 3, 1, 3]


@pytest.mark.slow
def test_a_point_is_the_study_of_its_setup(sweep):
    """Point 3 (yaw error 10 deg, RTK sigma x3) equals run_mc of that setup, which reuses the
    compiled program, and the single-run path run_study for each seed."""
    point = sweep.results[3]
    alone = run_mc(with_params(SETUP, yaw_error_deg=10.0, rtk_scale=3.0), ("ekf",), runs=2, progress=False)
    for k, v in point.per_filter["ekf"].arrays().items():
        np.testing.assert_allclose(
            np.asarray(alone.per_filter["ekf"].arrays()[k]), np.asarray(v), rtol=1e-10, atol=1e-12, err_msg=k
        )
    one = run_study(point.setup, ("ekf",), seed=1)["ekf"]
    np.testing.assert_allclose(point.rmse("ekf")["yaw_deg"][1], one.rmse["yaw_deg"], rtol=1e-6)
    np.testing.assert_allclose(point.rmse("ekf")["position_m"][1], one.rmse["position_m"], rtol=1e-6)


@pytest.mark.slow
def test_parameters_reach_the_simulation_and_the_filter(sweep):
    """Tripling the RTK sigma (simulated noise and the filter's R together) keeps the NIS near 3
    and raises the position error; the initial yaw error shows in the first record."""
    s = sweep.summaries()
    assert len(s) == 4  # the loop below checks every point of the 2 x 2 grid
    for row in s:
        assert 1.5 < row["ekf"]["nis3"]["mean"] < 5.0
    assert s[1]["ekf"]["position_m"]["mean"] > 1.5 * s[0]["ekf"]["position_m"]["mean"]
    yaw0 = [abs(np.degrees(r.per_filter["ekf"].err[:, 0, 8])).mean() for r in sweep.results]
    assert yaw0[2] > 5.0 > yaw0[0]


def test_bad_sweeps_are_refused():
    with pytest.raises(ValueError, match="unknown sweep parameter 'gnss_rate'"):
        run_sweep(SETUP, {"gnss_rate": [1.0, 2.0]}, ("ekf",), runs=1)
    with pytest.raises(ValueError, match="att_std_deg must be > 0"):
        run_sweep(SETUP, {"att_std_deg": [5.0, 0.0]}, ("ekf",), runs=1)
    with pytest.raises(ValueError, match="give sweep="):
        run_sweep(SETUP, {}, ("ekf",), runs=1)


def test_cli_sweep_writes_points_and_plots(tmp_path, capsys):
    out = tmp_path / "sw"
    rc = main(
        [
            "mc",
            "circle",
            "--filters",
            "ekf",
            "--runs",
            "2",
            "--duration",
            "40",
            "--imu",
            "adis16405-calibrated",
            "--out",
            str(out),
            "--sweep",
            "imu_noise_scale=0.5,2",
        ]
    )
    assert rc == 0
    meta = json.loads((out / "sweep.json").read_text())
    assert meta["keys"] == ["imu_noise_scale"] and meta["grid"] == [[0.5], [2.0]]
    assert meta["info"]["compiles"] == {"ekf": 1}
    assert (out / "point_001" / "mc.json").exists() and (out / "sweep_position.png").exists()
    assert "imu_noise_scale = 2:" in capsys.readouterr().out


@pytest.mark.parametrize(
    "arg, message",
    [("yaw=1,2", "KEY one of"), ("yaw_error_deg=a,b", "numbers"), ("yaw_error_deg=", "no values")],
)
def test_cli_sweep_errors(tmp_path, capsys, arg, message):
    rc = main(["mc", "circle", "--filters", "ekf", "--runs", "2", "--out", str(tmp_path), "--sweep", arg])
    assert rc == 1
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err
