"""The application layer: config -> problem -> solution -> files."""

import builtins
import json
from collections import Counter
from pathlib import Path

import numpy as np
import pytest

from jaxnav import io as nio
from jaxnav import pipeline
from jaxnav.ins import STATE

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "rtklibexplorer_drive"


def _count_opens(monkeypatch):
    opened = Counter()
    real_open = builtins.open

    def counting_open(file, *args, **kwargs):
        opened[Path(file).resolve() if isinstance(file, (str, Path)) else file] += 1
        return real_open(file, *args, **kwargs)

    monkeypatch.setattr(builtins, "open", counting_open)
    return opened


def test_run_reads_each_input_file_once(tmp_path, monkeypatch):
    """`run_config` on the raw real-data example with initalign: the IMU CSV, its TIMETAG file and
    the RTKLIB .pos are each opened exactly once (alignment, the IMU window, the fixes and the
    outputs all share the one read)."""
    cfg = nio.load_config(EXAMPLE / "config.yaml").replace(
        filter="ekf", endtime=243320.0, outputpath=tmp_path / "out"
    )
    opened = _count_opens(monkeypatch)
    report = pipeline.run_config(cfg, plots=False)
    inputs = [cfg.imupath, cfg.imutag, cfg.gnsspath]
    assert [opened[Path(p).resolve()] for p in inputs] == [1, 1, 1], dict(opened)
    assert report.problem.alignment is not None and report.solution.fixes_used > 0
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary == json.loads(json.dumps(report.summary()))
    assert summary["initial"]["aligned"] is True


def test_problem_holds_what_a_run_needs(tmp_path):
    """`build_problem`: initial state from the config (SI, once), the model's observation at the
    config's lever arm, the attitude-spread limit recorded, the fixes the filter will use."""
    from jaxnav.pipeline import simulate_to_files

    simulate_to_files("static", tmp_path, seed=1, duration=5.0)
    cfg = nio.load_config(tmp_path / "config.yaml").replace(initattstd=(40.0, 40.0, 40.0))
    prob = pipeline.build_problem(cfg, filter_name="ackf")
    si = cfg.si()
    np.testing.assert_allclose(np.asarray(prob.x0)[STATE.pos], si.initpos, rtol=1e-15)
    assert prob.filter_name == "ackf" and 0 < prob.att_scale < 1  # 40 deg > 25.9 deg for the ACKF
    np.testing.assert_allclose(
        np.sqrt(np.diag(np.asarray(prob.P0)))[6:9], prob.att_scale * np.radians(40.0), rtol=1e-12
    )
    assert len(prob.fixes) == int(np.asarray(prob.steps.has_z).sum()) == 5
    np.testing.assert_allclose(np.asarray(prob.model.observations[0].h.lever_arm), cfg.antlever)
    ins_only = pipeline.build_problem(cfg, gnss=False)
    assert not ins_only.aided and ins_only.gnss is None and ins_only.att_scale == 1.0


def test_evaluate_uses_the_filters_observation_model():
    """`antenna_errors` places the antenna with the filter's own RtkObservation: a solution that
    is the fix moved back by the rotated lever arm has zero error."""
    import jax.numpy as jnp

    from jaxnav import ins

    lever = np.array([0.4, -0.3, -1.2])
    euler = np.radians([[3.0, -2.0, 40.0], [1.0, 5.0, 200.0]])
    fix = np.array([[0.6, 2.0, 100.0], [0.6000001, 2.0000002, 101.0]])
    imu = np.array(
        [
            np.asarray(
                ins.ned_to_geodetic_offset(
                    -jnp.asarray(np.asarray(ins.dcm_from_euler(jnp.asarray(e))) @ lever), jnp.asarray(f)
                )
            )
            for e, f in zip(euler, fix)
        ]
    )
    nav = nio.NavData(
        week=np.zeros(2, int),
        t=np.array([1.0, 2.0]),
        lat_rad=imu[:, 0],
        lon_rad=imu[:, 1],
        h=imu[:, 2],
        vel_ned=np.zeros((2, 3)),
        euler_rad=euler,
    )
    err = pipeline.antenna_errors(nav, np.array([1.0, 2.0]), fix, lever)
    np.testing.assert_allclose(err, 0.0, atol=1e-6)
    moved = pipeline.antenna_errors(nav, np.array([1.0, 2.0]), fix, lever + [1.0, 0, 0])
    assert np.all(np.linalg.norm(moved, axis=1) > 0.99)


@pytest.mark.parametrize("name", ["ekf", "ckf", "ackf", "ukf", "aukf"])
def test_registry_names_constructors_and_display(name):
    from jaxnav import filters, io

    assert name in filters.REGISTRY and name in io.FILTERS
    assert filters.display_name(name) == name.upper()
    assert isinstance(filters.make_filter(name), filters.AbstractFilter)
