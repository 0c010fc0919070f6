"""The batched Monte-Carlo engine: vmap over seeds equals the one-run loop, chunking and
sharding do not change the answer, results reproduce from their seeds, and the statistics are
the textbook ones."""

import dataclasses
import json
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from jaxnav import nav, pipeline
from jaxnav.cli import main

# A short, well-conditioned study: the calibrated UAV flight from 304 s (40 s).
SETUP = nav.StudySetup(
    scenario="uav", preset="adis16405-calibrated", start=304.0, duration=344.0, burn_in=10.0
)


@pytest.fixture(scope="module")
def mc():
    return nav.run_mc(SETUP, ("ekf", "ackf"), runs=3, seed=5, chunk=3)


@pytest.mark.slow
def test_vmapped_runs_equal_the_one_run_loop(mc):
    """Run i of the engine is run_study(seed=seeds[i]): same data, same filter output.

    Tolerances: the EKF agrees to round-off carried through the run: the batched and the
    one-run programs are compiled separately (XLA may contract multiply-adds differently), and
    the differences measured were 1e-12 for seeds 5 and 6 and 1.6e-9 (relative RMSE) for seed 7,
    hence 1e-8. The sigma-point filters average positions in ECEF
    (Eq. 29), where one ulp is ~1e-9 m; a different summation order under vmap moves the mean
    by a few nm, which the next updates carry into the velocity at ~1e-8 m/s: hence 1e-6
    absolute (m, m/s, rad) and 1e-5 relative on the RMSE for them."""
    tol = {"ekf": dict(rtol=1e-8, atol=1e-8), "ackf": dict(rtol=1e-5, atol=1e-6)}
    for i, seed in enumerate(mc.seeds):
        ref = nav.run_study(SETUP, ("ekf", "ackf"), seed=int(seed))
        for name in ("ekf", "ackf"):
            r = ref[name]
            rm = mc.rmse(name)
            for key in ("position_m", "velocity_mps", "attitude_deg", "yaw_deg"):
                np.testing.assert_allclose(rm[key][i], r.rmse[key], rtol=tol[name]["rtol"])
            after = r.t >= SETUP.burn_in
            ma = mc.mean_abs(name)
            for key, sl, scale in (
                ("position_m", slice(0, 3), 1.0),
                ("velocity_mps", slice(3, 6), 1.0),
                ("attitude_deg", slice(6, 9), np.degrees(1.0)),
            ):
                ref_abs = scale * np.mean(np.linalg.norm(r.err[after, sl], axis=1))
                np.testing.assert_allclose(ma[key][i], ref_abs, rtol=tol[name]["rtol"])
            rec = np.isin(np.round(r.t * 50).astype(int), np.round(mc.t_record * 50).astype(int))
            np.testing.assert_allclose(mc.per_filter[name].err[i], r.err[rec], rtol=0, atol=tol[name]["atol"])
            np.testing.assert_allclose(mc.per_filter[name].sigma[i], r.sigma[rec], rtol=1e-7)
    assert mc.t_record[0] == pytest.approx(1.0) and mc.t_record[-1] == pytest.approx(40.0)


@pytest.mark.slow
def test_same_seeds_reproduce_exactly_and_chunks_do_not_matter(mc):
    again = nav.run_mc(SETUP, ("ekf", "ackf"), seeds=mc.seeds, chunk=3)
    one_by_one = nav.run_mc(SETUP, ("ekf",), seeds=mc.seeds, chunk=2)  # 3 seeds: a padded last chunk
    for name in ("ekf", "ackf"):
        for key, value in mc.per_filter[name].arrays().items():
            np.testing.assert_array_equal(again.per_filter[name].arrays()[key], value)
    for key, value in mc.per_filter["ekf"].arrays().items():
        np.testing.assert_allclose(one_by_one.per_filter["ekf"].arrays()[key], value, rtol=1e-9, atol=1e-10)


@pytest.mark.slow
def test_nees_recorded_is_the_quadratic_form():
    """The recorded NEES equals e^T P^-1 e with the full 9x9 block (checked against a run
    whose covariances are all kept)."""
    setup = SETUP  # the module's study: its EKF programs are compiled already
    res = nav.run_mc(setup, ("ekf",), seeds=[2], chunk=1)
    no_samples = dataclasses.replace(
        res, per_filter={"ekf": dataclasses.replace(res.per_filter["ekf"], n_after=np.zeros(1, int))}
    )
    assert np.isnan(no_samples.rmse("ekf")["position_m"]).all()  # nothing after the burn-in
    assert np.isnan(no_samples.mean_abs("ekf")["position_m"]).all()
    prob = nav.study_problem(setup)
    import jax.numpy as jnp
    import jax.random as jr

    from jaxnav import ins

    ds = ins.simulate_dataset(
        jr.key(2),
        ins.scenario("uav"),
        prob.spec,
        lever_arm=setup.lever_arm,
        rtk_std=setup.rtk_std,
        truth=prob.truth,
    )
    t = np.asarray(prob.truth.t)
    k0 = prob.k0
    keep = np.asarray(ds.rtk.t) > t[k0] + 1e-9
    steps = nav.build_steps(
        t[k0 + 1 :],
        np.asarray(ds.imu.dtheta)[k0:],
        np.asarray(ds.imu.dvel)[k0:],
        np.diff(t)[k0:],
        np.asarray(ds.rtk.t)[keep],
        np.asarray(ds.rtk.pos)[keep],
        np.asarray(ds.rtk.std)[keep],
        ref=np.asarray(prob.truth.pos[k0]),
    )
    out = nav.run_navigation(nav.make_filter("ekf"), prob.model, prob.x0, prob.P0, steps)
    truth_nav = np.concatenate(
        [np.asarray(prob.truth.pos), np.asarray(prob.truth.vel), np.asarray(prob.truth.quat)], axis=1
    )[k0 + 1 :]
    idx = np.arange(49, truth_nav.shape[0], 50)
    err = nav.nav_errors(np.asarray(out.mean)[idx], truth_nav[idx])
    P = np.asarray(out.cov)[idx][:, :9, :9]
    ref = np.einsum("si,si->s", err, np.linalg.solve(P, err[..., None])[..., 0])
    np.testing.assert_allclose(res.per_filter["ekf"].nees[0], ref, rtol=1e-6)
    assert jnp.isfinite(ref).all()


def test_summary_statistics_against_numpy():
    """summarise_mc on hand-made per-run metrics: means, 95% intervals, medians, divergences
    (a diverged run is counted and left out), NEES band fraction and NIS."""
    rng = np.random.default_rng(0)
    N, R = 7, 5
    sq = rng.uniform(0.1, 1.0, (N, 9)) * 100
    healthy = np.array([True, True, False, True, True, True, True])
    nees = rng.chisquare(9, (N, R))
    ab = rng.uniform(1.0, 5.0, (N, 3))
    per = nav.McRuns(
        sq_err_sum=sq,
        abs_err_sum=ab,
        n_after=np.full(N, 100),
        healthy=healthy,
        nis_sum=rng.uniform(50, 70, N),
        n_updates=20,
        err=np.zeros((N, R, 9)),
        sigma=np.ones((N, R, 9)),
        nees=nees,
    )
    res = nav.McResult(
        setup=nav.StudySetup(burn_in=2.0),
        seeds=np.arange(N),
        filters=("ekf",),
        t_record=np.arange(1.0, R + 1),
        per_filter={"ekf": per},
        info={},
    )
    row = nav.summarise_mc(res)["ekf"]
    pos = np.sqrt(sq[healthy, 0:3].sum(axis=1) / 100)
    assert row["position_m"]["mean"] == pytest.approx(pos.mean())
    assert row["position_m"]["ci95"] == pytest.approx(1.96 * pos.std(ddof=1) / np.sqrt(6))
    assert row["position_m"]["median"] == pytest.approx(np.median(pos))
    att = np.degrees(np.sqrt(sq[healthy, 6:9].sum(axis=1) / 100))
    assert row["attitude_deg"]["mean"] == pytest.approx(att.mean())
    assert row["diverged"] == 1 and row["runs"] == N
    assert row["mean_abs"]["velocity_mps"]["mean"] == pytest.approx(np.mean(ab[healthy, 1] / 100))
    assert row["mean_abs"]["attitude_deg"]["mean"] == pytest.approx(np.degrees(np.mean(ab[healthy, 2] / 100)))
    avg = nees[healthy].mean(axis=0)[1:]  # record times >= burn-in (2 s)
    assert row["nees9"]["mean"] == pytest.approx(avg.mean())
    lo, hi = nav.chi2_interval(9, 6)
    assert row["nees9"]["fraction_in_band"] == pytest.approx(np.mean((avg >= lo) & (avg <= hi)))
    assert row["nis3"]["mean"] == pytest.approx(per.nis_sum[healthy].sum() / (6 * 20))


@pytest.mark.slow
def test_save_load_round_trip_and_cli(tmp_path, mc, capsys):
    summary = pipeline.save_mc(mc, tmp_path / "a", plots=False)
    back = pipeline.load_mc(tmp_path / "a")
    assert back.setup == mc.setup and back.filters == mc.filters
    np.testing.assert_array_equal(back.seeds, mc.seeds)
    for name in mc.filters:
        for key, value in mc.per_filter[name].arrays().items():
            np.testing.assert_array_equal(back.per_filter[name].arrays()[key], value)
    meta = json.loads((tmp_path / "a" / "mc.json").read_text())
    assert meta["seeds"] == mc.seeds.tolist() and meta["setup"]["scenario"] == "uav"
    assert meta["summary"]["ekf"]["position_m"]["mean"] == pytest.approx(summary["ekf"]["position_m"]["mean"])
    out = tmp_path / "cli"
    assert (
        main(["mc", "static", "--filters", "ekf", "--runs", "2", "--duration", "12", "--out", str(out)]) == 1
    )  # not longer than the 30 s burn-in: no statistics
    assert "burn-in StudySetup.burn_in = 30 s" in capsys.readouterr().err
    assert (
        main(["mc", "static", "--filters", "ekf", "--runs", "2", "--duration", "32", "--out", str(out)]) == 0
    )
    assert {"mc.npz", "mc.json", "mc_errors.png", "mc_nees.png"} <= {p.name for p in out.iterdir()}
    assert "EKF" in capsys.readouterr().out
    assert main(["mc", "static", "--filters", "ekf,kalman", "--runs", "2", "--out", str(out)]) == 1
    assert "--filters" in capsys.readouterr().err


def test_bad_arguments_are_named():
    with pytest.raises(ValueError, match="unknown filter"):
        nav.run_mc(SETUP, ("ekf", "pf"), runs=2)
    with pytest.raises(ValueError, match="record_every"):
        nav.run_mc(SETUP, ("ekf",), runs=2, record_every=0.03)
    with pytest.raises(ValueError, match="seeds"):
        nav.run_mc(SETUP, ("ekf",), seeds=[-1, 2])
    with pytest.raises(ValueError, match="runs"):
        nav.run_mc(SETUP, ("ekf",), runs=0)


def test_choose_chunk():
    assert nav.choose_chunk(5, 20000, 1) == 5  # no more than the runs need
    assert nav.choose_chunk(10, 20000, 1) == 8  # 8 per CPU device
    assert nav.choose_chunk(5000, 20000, 4) == 32  # 8 per CPU device
    assert nav.choose_chunk(5000, 20000, 1, platform="gpu") == 234  # memory: 234 x 6.4 MB <= 1.5 GB
    assert nav.choose_chunk(5000, 1_000_000, 1) == 4  # memory-bound: 4 x 40 x 8 x 1e6 <= 1.5e9
    assert nav.choose_chunk(3, 100, 2) == 4  # rounded up to the devices


@pytest.mark.slow
def test_sharded_over_two_devices_equals_one_device(tmp_path):
    """Two (forced) CPU devices: the chunk is split over the mesh; the answer is unchanged. One
    run with the default devices and chunk uses one device (the other would run only padding)."""
    code = textwrap.dedent("""
        import jax, numpy as np
        from jaxnav import nav, pipeline
        assert len(jax.devices()) == 2, jax.devices()
        setup = nav.StudySetup(scenario="uav", preset="adis16405-calibrated", start=304.0,
                               duration=344.0, burn_in=10.0)
        two = nav.run_mc(setup, ("ekf",), seeds=[5, 6, 7], chunk=2)
        assert len(two.info["devices"]) == 2
        # the default devices and chunk: no device that would run only padding
        lone = nav.run_mc(setup, ("ekf",), seeds=[5])
        assert (len(lone.info["devices"]), lone.info["chunk"]) == (1, 1), lone.info
        np.testing.assert_allclose(lone.per_filter["ekf"].sq_err_sum, two.per_filter["ekf"].sq_err_sum[:1],
                                   rtol=1e-9)
        np.savez(OUT, **two.per_filter["ekf"].arrays())
        print("OK")
    """)
    path = tmp_path / "two.npz"
    code = f"OUT = {str(path)!r}\n" + code
    env = dict(os.environ, XLA_FLAGS="--xla_force_host_platform_device_count=2", JAX_ENABLE_X64="1")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-3000:]
    assert "OK" in out.stdout
    one = nav.run_mc(SETUP, ("ekf",), seeds=[5, 6, 7], chunk=2)  # this process: one device
    assert len(one.info["devices"]) == 1
    with np.load(path) as two:
        for k, v in one.per_filter["ekf"].arrays().items():
            np.testing.assert_allclose(two[k], v, rtol=1e-9, atol=1e-10, err_msg=k)


def test_mc_commands_split_the_cpu_into_devices_unless_told():
    """``jaxnav mc``/``reproduce`` split the CPU into devices before JAX starts (16 per core up
    to 32, at least 2 per core), and leave an explicit ``JAX_NUM_CPU_DEVICES`` alone."""
    from jaxnav.cli import _cpu_devices_for

    assert [_cpu_devices_for(c) for c in (1, 2, 3, 4, 16, 17, 64)] == [16, 32, 32, 32, 32, 34, 128]
    # With a run count: the count (2 per core up to that maximum) whose default chunks (8 runs
    # per device, no more than needed) pad the fewest runs, the largest on a tie; against a
    # brute-force count of the slots run_mc fills.
    from jaxnav.nav import choose_chunk

    def padded(runs, d):
        chunk = choose_chunk(runs, 400 * 50, d, budget_bytes=1e12)
        return -(-runs // chunk) * chunk - runs

    for cores, runs in ((2, 1000), (2, 256), (2, 100), (2, 64), (2, 3), (2, 1001), (4, 777)):
        d = _cpu_devices_for(cores, runs)
        span = range(2 * cores, _cpu_devices_for(cores) + 1)
        assert d in span
        assert padded(runs, d) == min(padded(runs, k) for k in span), (cores, runs)
        assert d == max(k for k in span if padded(runs, k) == padded(runs, d))
    assert (_cpu_devices_for(2, 1000), padded(1000, 25), padded(1000, 32)) == (25, 0, 24)
    assert _cpu_devices_for(2, 256) == 32
    code = (
        "import os, jax; from jaxnav.cli import _cpu_devices_for_mc; "
        "_cpu_devices_for_mc(); print(len(jax.devices('cpu')), len(os.sched_getaffinity(0)))"
    )
    env = {k: v for k, v in os.environ.items() if k not in ("XLA_FLAGS", "JAX_NUM_CPU_DEVICES")}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-3000:]
    n_dev, n_cores = map(int, out.stdout.split())
    assert n_dev == _cpu_devices_for(n_cores)
    out = subprocess.run(
        [sys.executable, "-c", code],
        env=dict(env, JAX_NUM_CPU_DEVICES="1"),
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert out.returncode == 0, out.stderr[-3000:]
    assert out.stdout.split()[0] == "1"


def test_cpu_compile_options_fall_back_to_xla_defaults(monkeypatch):
    """``run_mc``'s chunk function compiles with ``CPU_COMPILE_OPTIONS`` on CPU when this
    jaxlib's XLA accepts them (it does here); an XLA that does not know an option, or
    ``JAXNAV_XLA_DEFAULTS=1``, gives XLA's defaults instead of an error."""
    from jaxnav.nav import _mc

    probe = _mc.cpu_compile_options
    try:
        probe.cache_clear()
        assert probe() == _mc.CPU_COMPILE_OPTIONS
        probe.cache_clear()
        monkeypatch.setitem(_mc.CPU_COMPILE_OPTIONS, "xla_cpu_no_such_option", True)
        assert probe() == {}
        monkeypatch.delitem(_mc.CPU_COMPILE_OPTIONS, "xla_cpu_no_such_option")
        probe.cache_clear()
        monkeypatch.setenv("JAXNAV_XLA_DEFAULTS", "1")
        assert probe() == {}
    finally:
        monkeypatch.undo()
        probe.cache_clear()
    assert probe() == _mc.CPU_COMPILE_OPTIONS
