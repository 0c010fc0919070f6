"""Noise-learning benchmark: cost and memory of the loss gradient, and identifiability.

What is measured (simulated inclined circle, 400 s, 50 Hz IMU = 20,000 filter steps, 1 Hz RTK,
IMU preset ``adis16405-calibrated``, the true noise in the model):

* ``gradient``: wall time of the negative innovation log-likelihood (forward) and of
  ``eqx.filter_value_and_grad`` of it with respect to all 25 noise parameters (log-stds of
  gnssstd, arw, vrw, gbstd, abstd, gsstd, asstd per axis and corrtime), median of repeats
  after compilation; their ratio; the compiled program's temporary memory
  (``jax.jit(...).lower(...).compile().memory_analysis().temp_size_in_bytes``) and the peak RSS
  of a fresh process that runs it, for the checkpointed chunked scan (chunks of 200 steps) and
  for a plain scan (no checkpointing). Each case runs in its own subprocess.
* ``identifiability``: for each parameter group (all three axes scaled together), the profile
  of the loss over a scale factor ``s`` of the true value (the others at the truth): the
  maximum-likelihood factor (a parabola through the grid minimum in log s) and its
  standard error from the curvature, ``1 / sqrt(d^2 L / d(log s)^2)`` (Fisher information of
  log s). A factor near 1 with a small error is identifiable from position-only fixes.
* ``adam``: the Adam optimiser (``tune_ins(method="adam")``) from a start 4x too large for
  gnssstd (and, separately, vrw): learned / true after N steps.
* ``tune``: ``jaxnav tune`` on the rtklibexplorer drive example as the README runs it
  (``--params arw,vrw,gbstd,abstd``, defaults: EKF, 100 s window, L-BFGS on batched forward
  differences), in a fresh subprocess: wall time (compilation and file reading included),
  iterations, evaluations, loss and NIS before and after, the learned values with their 95%
  intervals.

How to run
    .venv/bin/python benchmarks/bench_learn.py            # everything (~30 min on 2 busy CPUs)
    .venv/bin/python benchmarks/bench_learn.py --quick    # 60 s run, smoke test
    .venv/bin/python benchmarks/bench_learn.py --only gradient|identifiability|adam|tune
JSON goes to benchmarks/results/bench_learn.json (merged per section; ``measured`` gives each
section's machine and date).
"""

from __future__ import annotations

import argparse
import datetime
import importlib
import json
import os
import platform
import resource
import statistics
import subprocess
import sys
import time
from pathlib import Path

import equinox as eqx
import jax
import jax.numpy as jnp
import jax.random as jr
import numpy as np

from jaxnav import ins, learn, nav
from jaxnav.nav import make_filter

RESULTS = Path(__file__).parent / "results" / "bench_learn.json"
LEVER = (0.2, -0.1, -0.5)
RTK_STD = (0.05, 0.05, 0.10)


def machine() -> dict:
    cpu = "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return dict(
        cpu=cpu,
        cores=os.cpu_count(),
        platform=platform.platform(),
        python=platform.python_version(),
        jax=jax.__version__,
        backend=jax.default_backend(),
        load_avg_1min=os.getloadavg()[0],
    )


def problem(duration: float, seed: int = 0, imu_rate: float = 50.0, pkg: str = "jaxnav"):
    """``(spec, steps, (noise model, learn.Sequence))`` of the learning problem: the circle with
    the true noise. ``pkg`` names the package that builds it (``bench_grad_vs_commit.py`` passes an
    earlier commit's copy, imported under another name)."""
    ins_ = importlib.import_module(pkg + ".ins")
    nav_ = importlib.import_module(pkg + ".nav")
    learn_ = importlib.import_module(pkg + ".learn")
    traj = ins_.scenario("circle")
    spec = ins_.imu_preset("adis16405-calibrated")
    truth = ins_.simulate_truth(traj, imu_rate, duration=duration)
    ds = ins_.simulate_dataset(
        jr.key(seed),
        traj,
        spec,
        imu_rate=imu_rate,
        gnss_rate=1.0,
        lever_arm=LEVER,
        rtk_std=RTK_STD,
        truth=truth,
    )
    t = np.asarray(truth.t)
    steps = nav_.build_steps(
        t[1:],
        np.asarray(ds.imu.dtheta),
        np.asarray(ds.imu.dvel),
        np.diff(t),
        np.asarray(ds.rtk.t),
        np.asarray(ds.rtk.pos),
        np.asarray(ds.rtk.std),
        ref=np.asarray(truth.pos[0]),
    )
    x0 = jnp.concatenate([truth.pos[0], truth.vel[0], truth.quat[0], jnp.zeros(12)])
    P0 = nav_.initial_cov(1.0, 0.5, np.radians(15.0), *spec.total_std())
    data = (nav_.InsNoiseModel(LEVER, steps.ref), learn_.Sequence(x0, P0, steps.zs, steps.us, steps.has_z))
    return spec, steps, data


def _median_time(fn, *args, repeats=3):
    jax.block_until_ready(fn(*args))  # compile + warm-up
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(fn(*args))
        ts.append(time.perf_counter() - t0)
    return statistics.median(ts)


def gradient_case(filter_name: str, chunk: int | None, duration: float, repeats: int) -> dict:
    """One case, in this process (called in a subprocess by :func:`gradient`)."""
    spec, steps, data = problem(duration)
    params = nav.ins_params(spec, RTK_STD)
    filt = make_filter(filter_name)

    def loss(p, d):
        return learn.negative_log_likelihood(p, d[0], filt, d[1], chunk_size=chunk)

    fwd = jax.jit(loss)
    vg = jax.jit(lambda p, d: eqx.filter_value_and_grad(loss)(p, d))
    mem = {}
    for name, fn in (("forward", fwd), ("value_and_grad", vg)):
        ma = fn.lower(params, data).compile().memory_analysis()
        mem[name] = None if ma is None else int(ma.temp_size_in_bytes)
    out = dict(
        filter=filter_name, chunk=chunk, steps=int(steps.t.shape[0]), duration_s=duration, temp_bytes=mem
    )
    if chunk is None and mem["value_and_grad"] and mem["value_and_grad"] > 12e9:
        out["skipped_run"] = "temporary memory above 12 GB"
        return out
    out["forward_s"] = _median_time(fwd, params, data, repeats=repeats)
    out["value_and_grad_s"] = _median_time(vg, params, data, repeats=repeats)
    out["ratio"] = out["value_and_grad_s"] / out["forward_s"]
    out["peak_rss_bytes"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    return out


def gradient(duration: float, repeats: int, filters=("ackf",)) -> list:
    rows = []
    for f in filters:
        for chunk in (200, None):
            cmd = [
                sys.executable,
                __file__,
                "--case",
                f"{f}:{chunk}",
                "--duration",
                str(duration),
                "--repeats",
                str(repeats),
            ]
            res = subprocess.run(cmd, capture_output=True, text=True)
            if res.returncode != 0:
                rows.append(dict(filter=f, chunk=chunk, error=res.stderr[-2000:]))
            else:
                rows.append(json.loads(res.stdout.strip().splitlines()[-1]))
            print(json.dumps(rows[-1]), flush=True)
    return rows


def profile_interval(factors, profile, level: float = 1.92) -> list:
    """The factors where the profile is within ``level`` of its minimum (1.92: the 95% profile-
    likelihood interval of one parameter), by linear interpolation in log(factor) on the grid;
    coarse for sharp profiles (use ``se_log`` there), the grid's ends when the profile is flat."""
    x, p = np.log(np.asarray(factors)), np.asarray(profile)
    fine = np.linspace(x[0], x[-1], 4001)
    inside = fine[np.interp(fine, x, p) <= np.nanmin(p) + level]
    return [float(np.exp(inside.min())), float(np.exp(inside.max()))]


GROUPS = ("gnssstd", "arw", "vrw", "gbstd", "abstd", "gsstd", "asstd", "corrtime")


def identifiability(duration: float, filter_name: str = "ackf", seeds=(0,)) -> dict:
    """Profile likelihood of each group's scale factor (others at the truth)."""
    factors = np.exp(np.linspace(np.log(1 / 4), np.log(4), 9))  # steps of sqrt(2)
    filt = make_filter(filter_name)
    loss = jax.jit(lambda p, d: learn.negative_log_likelihood(p, d[0], filt, d[1]))
    out = {g: [] for g in GROUPS}
    for seed in seeds:
        spec, _, data = problem(duration, seed=seed)
        truth = nav.ins_params(spec, RTK_STD)
        for g in GROUPS:
            vals = []
            for s in factors:
                p = dict(truth)
                p[g] = learn.Positive(raw=truth[g].raw + np.log(s))
                vals.append(float(loss(p, data)))
            vals = np.asarray(vals)
            x = np.log(factors)
            i = int(np.clip(np.nanargmin(vals), 1, len(x) - 2))
            a, b, _ = np.polyfit(x[i - 1 : i + 2], vals[i - 1 : i + 2], 2)
            at_edge = int(np.nanargmin(vals)) in (0, len(x) - 1)
            ml = float(np.exp(-b / (2 * a))) if a > 0 else float("nan")
            se = float(1 / np.sqrt(2 * a)) if a > 0 else float("inf")
            prof = [float(v - np.nanmin(vals)) for v in vals]
            out[g].append(
                dict(
                    seed=seed,
                    ml_factor=ml,
                    se_log=se,
                    at_grid_edge=at_edge,
                    interval95=profile_interval(factors, prof),
                    loss_range=float(np.nanmax(vals) - np.nanmin(vals)),
                    profile=prof,
                )
            )
            print(g, seed, f"ML factor {ml:.3f}  se(log) {se:.3f}  edge {at_edge}", flush=True)
    return dict(filter=filter_name, duration_s=duration, factors=[float(f) for f in factors], groups=out)


def adam(
    duration: float, filter_name: str = "ackf", steps: int = 40, lr: float = 0.2, groups=("gnssstd", "vrw")
) -> dict:
    """Adam from a start 4x too large, one group at a time (tune_ins, as `jaxnav tune`)."""
    spec, nav_steps, data = problem(duration, seed=0)
    seq = data[1]
    rows = {}
    for g in groups:
        vals = learn.constrain(nav.ins_params(spec, RTK_STD))
        start = {k: (4.0 * v if k == g else v) for k, v in vals.items()}
        s_spec = ins.ImuErrorSpec(
            arw=start["arw"],
            vrw=start["vrw"],
            gb_std=start["gbstd"],
            ab_std=start["abstd"],
            gs_std=start["gsstd"],
            as_std=start["asstd"],
            corr_time=start["corrtime"],
        )
        t0 = time.perf_counter()
        res = nav.tune_ins(
            nav_steps,
            seq.m0,
            seq.P0,
            LEVER,
            s_spec,
            start["gnssstd"],
            (g,),
            make_filter(filter_name),
            n_steps=steps,
            learning_rate=lr,
            progress=False,
        )
        ratio = np.asarray(res.values[g]) / np.asarray(vals[g])
        rows[g] = dict(
            learned_over_true=np.atleast_1d(ratio).tolist(),
            steps=steps,
            lr=lr,
            loss_initial=float(res.loss_history[0]),
            loss_final=float(res.loss_history[-1]),
            wall_s=time.perf_counter() - t0,
            rejected=res.rejected,
        )
        print(g, json.dumps(rows[g]), flush=True)
    return dict(filter=filter_name, duration_s=duration, runs=rows)


def tune_drive() -> dict:
    """``jaxnav tune`` on the drive example in a fresh process (module docstring)."""
    import tempfile

    root = Path(__file__).resolve().parents[1]
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "tuned.yaml"
        cmd = [
            sys.executable,
            "-m",
            "jaxnav",
            "tune",
            str(root / "examples" / "rtklibexplorer_drive" / "config.yaml"),
            "--params",
            "arw,vrw,gbstd,abstd",
            "--out",
            str(out),
        ]
        t0 = time.perf_counter()
        subprocess.run(
            cmd, check=True, stdout=subprocess.DEVNULL, cwd=root, env=dict(os.environ, PYTHONPATH=str(root))
        )
        wall = time.perf_counter() - t0
        report = json.loads(out.with_suffix(".json").read_text())
    keep = (
        "filter",
        "method",
        "window_s",
        "filter_steps",
        "updates",
        "iterations",
        "evaluations",
        "points_per_evaluation",
        "converged",
        "compiles",
        "loss_initial",
        "loss_final",
        "nis_mean_initial",
        "nis_mean_final",
        "initial",
        "learned",
        "seconds",
    )
    row = {k: report[k] for k in keep}
    row["wall_s"] = wall
    row["ci95"] = {k: v["ci95"] for k, v in report["uncertainty"]["per_param"].items()}
    row["uncertainty_note"] = report["uncertainty"]["note"]
    print(
        "tune",
        json.dumps(dict(wall_s=wall, iterations=row["iterations"], evaluations=row["evaluations"])),
        flush=True,
    )
    return row


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--only", choices=("gradient", "identifiability", "adam", "tune"))
    ap.add_argument("--case")
    ap.add_argument("--duration", type=float, default=400.0)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--filters", default="ackf", help="gradient section: e.g. ackf,ekf")
    ap.add_argument("--seeds", type=int, default=1, help="identifiability: seeds (default 1)")
    ap.add_argument("--out", type=Path, default=RESULTS)
    args = ap.parse_args()
    if args.case:
        f, chunk = args.case.split(":")
        print(
            json.dumps(gradient_case(f, None if chunk == "None" else int(chunk), args.duration, args.repeats))
        )
        return
    duration = 60.0 if args.quick else args.duration
    results = json.loads(args.out.read_text()) if args.out.exists() else {}
    results["machine"] = machine()
    results["date"] = datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds")

    def put(name, value):
        # Sections are merged into the file one run at a time: each keeps the machine and date
        # of the run that measured it (the top-level pair is the latest run's).
        results[name] = value
        results.setdefault("measured", {})[name] = {"machine": results["machine"], "date": results["date"]}

    if args.only in (None, "gradient"):
        put(
            "gradient",
            gradient(duration, 2 if args.quick else args.repeats, filters=tuple(args.filters.split(","))),
        )
    if args.only in (None, "identifiability"):
        put("identifiability", identifiability(duration, seeds=tuple(range(args.seeds))))
    if args.only in (None, "adam"):
        put("adam", adam(min(duration, 200.0), steps=5 if args.quick else 30))
    if args.only in (None, "tune") and not args.quick:
        put("tune", tune_drive())
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(results, indent=1) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
