"""``jaxnav mc circle --filters ackf --runs 256`` end to end against an independent NumPy ACKF
predict, in one run (issue #15: the CLI's time per run-step at least 60x below NumPy's).

What is measured
    * ``numpy``: one ACKF predict of the 22-state INS model in plain NumPy
      (``benchmarks/numpy_ackf.py``, i.e. ``tests/reference/np_ins_ackf.py``: vectorised over the
      78 cubature points, all 78 through the full process function, ECEF position mean,
      3-iteration quaternion mean; checked against jaxnav's ACKF predict to round-off by
      ``tests/test_numpy_ackf_reference.py``). Inputs: the circle study's model (the CLI's
      preset and bias model), its initial state and attitude-limited covariance, the first IMU
      samples of the circle. Median of ``--numpy-calls`` (>= 50) calls after 5 warm-up calls;
      microseconds per predict, which is the time of one run-step of one run (the NumPy side
      does no measurement update, so the figure is a lower bound of a NumPy run-step and the
      ratio below errs in NumPy's favour). One process, one predict at a time (NumPy's BLAS
      and its thread variables are recorded; the 78 x 21 products are below OpenBLAS's size
      threshold for threads),
      whereas the CLI spreads its runs over every core: a NumPy Monte Carlo run as one process
      per core would divide its time per run-step by up to the core count.
    * ``cli``: ``python -m jaxnav mc circle --filters ackf --runs R --out TMP`` (``python -m
      jaxnav`` is the ``jaxnav`` entry point of pyproject.toml, ``jaxnav.cli:main``, with this
      interpreter) in a fresh process, wall clock from start to exit: interpreter start,
      imports, truth simulation, trace and compile, every chunk, and writing mc.npz, mc.json and
      the PNGs. ``--repeats`` processes, median. Microseconds per run-step = wall / (runs x
      steps), steps per run from the output's ``mc.json`` (``info.steps_per_run``). The
      children's CPU seconds (user + system) are recorded too.
      ``--cache off``: ``JAXNAV_CACHE_DIR=off`` (no persistent compile cache; the CLI keeps one
      in ``~/.cache/jaxnav/jax-cache`` by default).
      ``--cache on``: ``JAXNAV_CACHE_DIR`` = a fresh temp folder per repeat, started twice:
      ``first_start`` (empty cache: compiles and writes it) and ``second_start`` (loads the
      compiled programs), reported separately. ``JAX_COMPILATION_CACHE_DIR`` is removed from the
      children's environment (it would override ``JAXNAV_CACHE_DIR``).
    * ``ratio`` = numpy us per predict / CLI us per run-step, per CLI measurement, against the
      target 60.
    Recorded: CPU model, core count, date and load average (at the start and before each
    part), NumPy, JAX and jaxnav versions, JAX's device list in this process and the devices the
    CLI ran on (from mc.json), the CLI's printed summary line.

How to run
    .venv/bin/python benchmarks/bench_mc_cli.py                    # 256 runs, 1 start, cache off
    .venv/bin/python benchmarks/bench_mc_cli.py --repeats 3 --cache on
    .venv/bin/python benchmarks/bench_mc_cli.py --runs 8 --out /tmp/bench_mc_cli_smoke.json  # smoke
    JSON goes to benchmarks/results/bench_mc_cli.json (``--out`` to override). The 256-run
    measurement takes minutes; run it on an otherwise idle machine (the load average is
    recorded because a busy machine slows both sides unequally).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from _machine import cpu_model, load_average, stamp  # benchmarks/_machine.py (scripts run from this folder)
from numpy_ackf import ImuStep, NumpyAckf, time_predict

RESULTS = Path(__file__).resolve().parent / "results" / "bench_mc_cli.json"
TARGET_RATIO = 60.0
SCENARIO = "circle"
FILTER = "ackf"


def numpy_blas():
    """NumPy's BLAS (name, version) and the thread-count variables that it reads."""
    try:
        blas = np.show_config(mode="dicts")["Build Dependencies"]["blas"]
        info = dict(name=blas.get("name"), version=blas.get("version"))
    except Exception:  # noqa: BLE001 (the layout of show_config differs between NumPy versions)
        info = {}
    env = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")
    return dict(info, threads_env={k: os.environ[k] for k in env if k in os.environ})


# ---- the NumPy side ---------------------------------------------------------------------------
def numpy_inputs():
    """``(npf, m, P, u)``: the circle study's model, x0, attitude-limited P0 and the second IMU
    sample (the first with a distinct predecessor), as NumPy arrays. jaxnav builds them (the
    same as the CLI's); the timed predict is NumPy only."""
    import jax.numpy as jnp

    from jaxnav.filters import make_filter
    from jaxnav.ins import imu_samples
    from jaxnav.nav import SCENARIO_DEFAULTS, StudySetup, study_problem
    from jaxnav.nav._problem import limit_attitude_spread

    preset, _ = SCENARIO_DEFAULTS[SCENARIO]
    prob = study_problem(StudySetup(scenario=SCENARIO, preset=preset, duration=1.0, burn_in=0.0))
    P0, _ = limit_attitude_spread(make_filter(FILTER), prob.P0)
    tr = prob.truth
    us = imu_samples(tr.dtheta[:3], tr.dvel[:3], jnp.diff(tr.t)[:3])
    k = 1
    u = ImuStep(
        dtheta_prev=np.asarray(us.dtheta_prev[k]),
        dvel_prev=np.asarray(us.dvel_prev[k]),
        dtheta=np.asarray(us.dtheta[k]),
        dvel=np.asarray(us.dvel[k]),
        dt=float(us.dt[k]),
    )
    npf = NumpyAckf(np.asarray(prob.model.Q), np.asarray(prob.model.f.corr_time))
    return npf, np.asarray(prob.x0), np.asarray(P0), u, preset


# ---- the CLI side -----------------------------------------------------------------------------
def cli_command(runs, out_dir, duration=None):
    cmd = [
        sys.executable,
        "-m",
        "jaxnav",
        "mc",
        SCENARIO,
        "--filters",
        FILTER,
        "--runs",
        str(runs),
        "--out",
        str(out_dir),
    ]
    if duration is not None:
        cmd += ["--duration", str(duration)]
    return cmd


def _children_cpu_s():
    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    return ru.ru_utime + ru.ru_stime


def run_cli(runs, cache_dir, duration, timeout):
    """One ``jaxnav mc`` process: wall time from start to exit, and what its mc.json says."""
    env = dict(os.environ)
    env.pop("JAX_COMPILATION_CACHE_DIR", None)
    env["JAXNAV_CACHE_DIR"] = str(cache_dir) if cache_dir else "off"
    with tempfile.TemporaryDirectory(prefix="bench_mc_cli_out_") as out_dir:
        cmd = cli_command(runs, out_dir, duration)
        load0 = load_average()
        cpu0 = _children_cpu_s()
        t0 = time.perf_counter()
        proc = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=timeout)
        wall = time.perf_counter() - t0
        cpu = _children_cpu_s() - cpu0
        row = dict(
            wall_s=wall,
            cpu_s=cpu,
            rc=proc.returncode,
            load_average_before=load0,
            command=" ".join("TMP" if c == str(out_dir) else c for c in ["python", *cmd[1:]]),
        )
        if proc.returncode:
            row["stderr_tail"] = proc.stderr[-3000:]
            row["stdout_tail"] = proc.stdout[-2000:]
            return row
        meta = json.loads((Path(out_dir) / "mc.json").read_text())
    info = meta["info"]
    n_runs, steps = len(meta["seeds"]), int(info["steps_per_run"])
    lines = proc.stdout.splitlines()
    row |= dict(
        runs=n_runs,
        steps_per_run=steps,
        run_steps=n_runs * steps,
        us_per_run_step=1e6 * wall / (n_runs * steps),
        run_mc_wall_s=info.get("wall_s"),
        chunk=info.get("chunk"),
        devices=info.get("devices"),
        jaxnav=meta.get("jaxnav"),
        duration_s=meta["setup"].get("duration"),
        preset=meta["setup"].get("preset"),
        printed=lines[0] if lines else "",
    )
    return row


def summarise(rows, numpy_us):
    ok = [r for r in rows if r["rc"] == 0]
    if not ok:
        return dict(starts=rows, failed=True)
    wall = statistics.median(r["wall_s"] for r in ok)
    us = statistics.median(r["us_per_run_step"] for r in ok)
    ratio = numpy_us / us
    return dict(
        starts=rows,
        n=len(ok),
        failed=len(ok) < len(rows),
        median_wall_s=wall,
        median_cpu_s=statistics.median(r["cpu_s"] for r in ok),
        us_per_run_step=us,
        ratio_numpy_over_jaxnav=ratio,
        target_ratio=TARGET_RATIO,
        meets_target=ratio >= TARGET_RATIO,
    )


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--runs", type=int, default=256, help="Monte-Carlo runs of the CLI (default 256)")
    ap.add_argument("--repeats", type=int, default=1, help="CLI processes (per start kind), median")
    ap.add_argument(
        "--cache",
        choices=("off", "on"),
        default="off",
        help="persistent compile cache of the CLI (JAXNAV_CACHE_DIR); on: first and "
        "second start reported separately",
    )
    ap.add_argument(
        "--duration",
        type=float,
        default=None,
        help="--duration of the CLI [s] (default: the scenario's, 400 s; the issue's figure)",
    )
    ap.add_argument("--numpy-calls", type=int, default=200, help="timed NumPy predicts (>= 50)")
    ap.add_argument("--timeout", type=float, default=3600.0, help="per CLI process [s]")
    ap.add_argument("--out", type=Path, default=RESULTS, help=f"JSON path (default results/{RESULTS.name})")
    args = ap.parse_args()
    if args.numpy_calls < 50:
        ap.error("--numpy-calls must be >= 50")
    if args.runs < 1 or args.repeats < 1:
        ap.error("--runs and --repeats must be >= 1")

    import jax

    import jaxnav

    out = dict(benchmark="bench_mc_cli", **stamp())
    out["machine"] = dict(
        cpu_model=cpu_model(),
        cpu_count=os.cpu_count(),
        platform=platform.platform(),
        python=platform.python_version(),
        numpy=np.__version__,
        numpy_blas=numpy_blas(),
        jax=jax.__version__,
        jaxnav=jaxnav.__version__,
        devices=[str(d) for d in jax.devices()],
    )
    out["settings"] = dict(
        scenario=SCENARIO,
        filter=FILTER,
        runs=args.runs,
        repeats=args.repeats,
        cache=args.cache,
        duration=args.duration,
        numpy_calls=args.numpy_calls,
    )
    print(
        f"{out['machine']['cpu_model']}, {os.cpu_count()} cores, NumPy {np.__version__}, JAX "
        f"{jax.__version__}, devices {out['machine']['devices']}; load average {out['load_average']}",
        flush=True,
    )
    t_start = time.perf_counter()

    npf, m, P, u, preset = numpy_inputs()
    load0 = load_average()
    t = time_predict(npf, m, P, u, calls=args.numpy_calls)
    out["numpy"] = dict(t, preset=preset, load_average_before=load0, **stamp())
    print(
        f"NumPy ACKF predict (78 points): median {t['median_us']:.1f} us (min {t['min_us']:.1f}, "
        f"p90 {t['p90_us']:.1f}; {t['calls']} calls); load average {out['numpy']['load_average']}",
        flush=True,
    )

    def show(label, s):
        if s.get("failed") and "us_per_run_step" not in s:
            print(f"  {label}: FAILED (rc {[r['rc'] for r in s['starts']]})", flush=True)
            return
        r0 = next(r for r in s["starts"] if r["rc"] == 0)
        print(
            f"  {label}: {r0['runs']} runs x {r0['steps_per_run']} steps on {len(r0['devices'])} "
            f"device(s): median wall {s['median_wall_s']:.1f} s (CPU {s['median_cpu_s']:.1f} s) = "
            f"{s['us_per_run_step']:.3f} us/run-step; NumPy / jaxnav = {s['ratio_numpy_over_jaxnav']:.1f} "
            f"(target {TARGET_RATIO:.0f}: {'met' if s['meets_target'] else 'NOT met'})",
            flush=True,
        )

    numpy_us = t["median_us"]
    if args.cache == "off":
        rows = []
        for i in range(args.repeats):
            rows.append(run_cli(args.runs, None, args.duration, args.timeout))
            print(
                f"  start {i + 1}/{args.repeats}: {rows[-1]['wall_s']:.1f} s (rc {rows[-1]['rc']})",
                flush=True,
            )
        out["cli"] = dict(cache="off", no_cache=summarise(rows, numpy_us), **stamp())
        show("cache off", out["cli"]["no_cache"])
    else:
        first, second = [], []
        for i in range(args.repeats):
            with tempfile.TemporaryDirectory(prefix="bench_mc_cli_cache_") as cache:
                first.append(run_cli(args.runs, cache, args.duration, args.timeout))
                second.append(run_cli(args.runs, cache, args.duration, args.timeout))
            print(
                f"  repeat {i + 1}/{args.repeats}: first start {first[-1]['wall_s']:.1f} s (rc "
                f"{first[-1]['rc']}), second start {second[-1]['wall_s']:.1f} s (rc {second[-1]['rc']})",
                flush=True,
            )
        out["cli"] = dict(
            cache="on",
            first_start=summarise(first, numpy_us),
            second_start=summarise(second, numpy_us),
            **stamp(),
        )
        show("first start (empty cache)", out["cli"]["first_start"])
        show("second start (cache filled)", out["cli"]["second_start"])
    for part in ("no_cache", "first_start", "second_start"):
        for r in out["cli"].get(part, {}).get("starts", []):
            if r["rc"]:
                sys.stderr.write(f"jaxnav mc failed (rc {r['rc']}):\n{r.get('stderr_tail', '')}\n")

    out["elapsed_s"] = time.perf_counter() - t_start
    out["load_average_end"] = load_average()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(out, indent=1))
    print(f"total {out['elapsed_s']:.1f} s; wrote {args.out}")
    failed = any(out["cli"].get(p, {}).get("failed") for p in ("no_cache", "first_start", "second_start"))
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
