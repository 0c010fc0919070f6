"""``jaxnav reproduce``: the printed tables are the studies' numbers, the files are written."""

import json
import re

import numpy as np
import pytest

from jaxnav import nav
from jaxnav.cli import main


def _row(text, name):
    line = next(ln for ln in text.splitlines() if ln.startswith(name + " "))
    return [float(v) for v in re.findall(r"-?\d+\.\d+", line)]


@pytest.mark.slow
def test_reproduce_table1_prints_the_engine_numbers(tmp_path, capsys):
    out = tmp_path / "t1"
    assert (
        main(
            ["reproduce", "table1", "--runs", "2", "--duration", "40", "--filters", "ekf", "--out", str(out)]
        )
        == 0
    )
    text = capsys.readouterr().out
    res = nav.run_mc(nav.StudySetup(duration=40.0), ("ekf",), runs=2)
    s = nav.summarise_mc(res)["ekf"]
    vals = _row(text, "EKF")  # first row: mean +- ci [paper] per column
    paper = nav.PAPER_TABLE1["ekf"]
    for i, key in enumerate(("position_m", "velocity_mps", "attitude_deg")):
        assert vals[3 * i] == pytest.approx(s["mean_abs"][key]["mean"], abs=1e-4)
        assert vals[3 * i + 1] == pytest.approx(s["mean_abs"][key]["ci95"], abs=1e-4)
        assert vals[3 * i + 2] == pytest.approx(paper[i], abs=1e-4)
    assert "SIMULATED" in text
    meta = json.loads((out / "mc.json").read_text())
    assert meta["seeds"] == [0, 1] and meta["setup"]["duration"] == 40.0
    assert (out / "mc_errors.png").stat().st_size > 0


@pytest.mark.slow
def test_reproduce_flight_prints_rmse_after_30s(tmp_path, capsys):
    out = tmp_path / "fl"
    assert (
        main(
            [
                "reproduce",
                "flight",
                "--case",
                "shu",
                "--filters",
                "ekf",
                "--duration",
                "45",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    text = capsys.readouterr().out
    ref = nav.reproduce_flight("shu", filters=("ekf",), duration=45.0).results["ekf"]
    vals = _row(text, "EKF")  # roll [p], pitch [p], yaw [p], position [p], velocity [p]
    after = ref.t >= 30.0
    rms = np.degrees(np.sqrt(np.mean(ref.err[after, 6:9] ** 2, axis=0)))
    expected = [*rms, ref.rmse["position_m"], ref.rmse["velocity_mps"]]
    paper = nav.PAPER_TABLES_FLIGHT["shu"]["ekf"]
    for i, value in enumerate(expected):
        assert vals[2 * i] == pytest.approx(value, abs=1e-4)
        assert vals[2 * i + 1] == pytest.approx(paper[i], abs=1e-4)
    assert json.loads((out / "flight_shu.json").read_text())["meta"]["case"] == "shu"
    assert (out / "flight_shu_position.png").exists()


def test_reproduce_rejects_unknown_filters(capsys):
    assert main(["reproduce", "table1", "--filters", "ekf,xkf"]) == 1
    assert "--filters" in capsys.readouterr().err


@pytest.mark.slow
def test_reproduce_flight_runs_prints_mean_and_interval(tmp_path, capsys):
    """``--runs``: the Monte-Carlo table; seed 0's row of it is the single-run study's RMSE."""
    out = tmp_path / "flmc"
    assert (
        main(
            [
                "reproduce",
                "flight",
                "--case",
                "shu",
                "--filters",
                "ekf",
                "--duration",
                "45",
                "--runs",
                "2",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    text = capsys.readouterr().out
    rep = nav.reproduce_flight_mc("shu", runs=2, filters=("ekf",), duration=45.0)
    vals = _row(text, "EKF")  # mean, ci, [paper] per column
    paper = nav.PAPER_TABLES_FLIGHT["shu"]["ekf"]
    for i, key in enumerate(nav.FLIGHT_COLUMNS):
        assert vals[3 * i] == pytest.approx(rep.table["ekf"][key]["mean"], abs=1e-4)
        assert vals[3 * i + 1] == pytest.approx(rep.table["ekf"][key]["ci95"], abs=1e-4)
        assert vals[3 * i + 2] == pytest.approx(paper[i], abs=1e-4)
    one = nav.reproduce_flight("shu", filters=("ekf",), duration=45.0).results["ekf"]
    after = one.t >= 30.0
    rms = np.degrees(np.sqrt(np.mean(one.err[after, 6:9] ** 2, axis=0)))
    np.testing.assert_allclose(rep.result.rmse_components("ekf")[0, 6:9], rms, rtol=1e-6)
    assert json.loads((out / "mc.json").read_text())["seeds"] == [0, 1]
