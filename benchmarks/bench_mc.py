"""Monte-Carlo throughput of the navigation filters (``jaxnav.nav.run_mc``'s compiled engine).

What is measured
    * ``sweep``: for each filter (EKF, CKF, ACKF, UKF, AUKF) and batch size B (1 ... 1024), the
      compiled, vmapped Monte-Carlo function of ``run_mc`` (``jaxnav.nav._mc._compiled``: IMU and
      RTK simulation from the seed, the 22-state filter at 50 Hz with 1 Hz RTK updates, the on-the-fly
      metrics) on a short stretch of the inclined circle; microseconds per run-step and run-steps
      per second (median of >= ``--repeats`` timed calls after one warm-up call, more for short
      calls), trace (``lower``) and XLA compile times separately. Large batches run fewer steps
      (``--run-steps``: about that many run-steps per call, ``--duration`` at most, 2 s at least),
      so that the sweep stays within minutes.
    * ``flops``: the filter's floating-point operations per run-step, from XLA's cost analysis
      (``compiled.cost_analysis()['flops']``) of ONE vmapped predict and one predict + update (not
      of the whole scan: XLA counts a while-loop body once, whatever its trip count, so the whole
      function's count is useless here; it is recorded as ``xla_flops_whole_fn_raw`` to show
      this). Two corrections, both computed, not assumed: the LAPACK Cholesky and triangular
      solves (custom calls, counted as 0 by XLA) are added as n^3/3 and n^2 k flops; with the
      paper's iterative quaternion mean (``InsSpace(quat_mean="iterative")``), its loop is
      counted ``quat_iterations`` times (from the costs with 0 and 1 iterations, which XLA
      compiles without a loop); the default Newton mean has no loop. Per run-step = predict + (RTK rate / IMU
      rate) x update. Transcendentals (sin, cos, sqrt, atan2, ...) are not in XLA's 'flops';
      they are reported separately. The IMU/RTK
      simulation and the metrics are not counted, so the rate is a lower bound of the arithmetic
      the machine does.
    * ``matmul``: the machine's dense float64 matmul rate in the same run (1024 x 1024 ``@``, JAX
      and NumPy, median of repeats, 2 n^3 flops); the filter's rate is reported as a fraction of
      the larger of the two.
    * ``scaling``: the same batch on 1 vs 2 CPU devices (a subprocess with
      ``XLA_FLAGS=--xla_force_host_platform_device_count=2``: the runs are sharded over a 2-device
      mesh, as ``run_mc`` does); ratio = time on 1 device / time on 2 devices.
    * ``study`` (``--study``): ``run_mc(StudySetup(), ("ackf",), runs=N)``, the 1000-run x 400 s
      inclined-circle ACKF study, end to end in a fresh process (truth simulation, trace, compile
      and all chunks), on the device count that ``jaxnav mc --runs N`` takes
      (``--study-devices cli``, the default: ``jaxnav.cli._cpu_devices_for``), a given count, or
      (``auto``) the one that the scaling part found faster. With ``--study-runs
      N`` < 1000 it also runs the same study again (warm: no compile) and EXTRAPOLATES to 1000 runs
      as fixed + (1000 / N) x warm; such numbers are labelled ``extrapolated``. The target on this
      2-core CPU: under 4 minutes (issue #15).

How to run
    .venv/bin/python benchmarks/bench_mc.py --quick            # smoke test (~2-3 min, compiles)
    .venv/bin/python benchmarks/bench_mc.py                    # sweep + flops + matmul + scaling
    .venv/bin/python benchmarks/bench_mc.py --filters ackf --batches 1,16,64
    .venv/bin/python benchmarks/bench_mc.py --no-sweep --study # the 1000-run study only (long)
    .venv/bin/python benchmarks/bench_mc.py --no-sweep --study --study-runs 8   # extrapolated
    JSON goes to benchmarks/results/bench_mc.json (--quick: the temp dir, unless --out); sections
    not re-measured in a run are kept from the existing file (each carries its date and load average).
    ``python benchmarks/report.py benchmarks/results/bench_mc.json`` prints the README table.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import platform
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
from _machine import cpu_model, load_average, stamp  # benchmarks/_machine.py (scripts run from this folder)

import jaxnav  # enables float64 (before any array is made)
from jaxnav.nav import StudySetup, _mc, run_mc

FILTERS = ("ekf", "ckf", "ackf", "ukf", "aukf")
BATCHES = (1, 4, 16, 64, 256, 1024)
STUDY_RUNS = 1000
TARGET_S = 240.0  # issue #15: 4 minutes on this 2-core CPU (it was 10 minutes)
RESULTS = Path(__file__).resolve().parent / "results" / "bench_mc.json"


def _study_devices(text):
    """``--study-devices``: ``auto``, ``cli`` or a positive device count."""
    if text in ("auto", "cli"):
        return text
    if not text.isdigit() or int(text) < 1:
        raise argparse.ArgumentTypeError(f"expected auto, cli or a positive integer; got {text!r}")
    return int(text)


def timed(fn, repeats, min_time_s):
    """Median wall time [s] of ``fn()`` after one warm-up call: at least ``repeats`` calls, more
    for short calls (``min_time_s`` timed in all, at most 200 calls). Returns (median, times)."""
    fn()
    t0 = time.perf_counter()
    fn()
    first = time.perf_counter() - t0
    n = max(repeats - 1, min(199, math.ceil(min_time_s / max(first, 1e-9)) - 1))
    times = [first]
    for _ in range(n):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), times


def short_setup(batch, args):
    """The sweep's setup for batch ``batch``: about ``args.run_steps`` run-steps per call,
    between 2 s and ``args.duration`` of the circle."""
    steps = max(100, min(int(round(args.duration * 50)), args.run_steps // batch))
    return StudySetup(duration=steps / 50.0, burn_in=0.0)


def compiled_mc(name, setup, batch, devices):
    """AOT-compile ``run_mc``'s function for ``batch`` runs of ``name``: (call, info)."""
    from jax.sharding import Mesh, NamedSharding, PartitionSpec

    prob = _mc._problem(setup)
    block = int(round(setup.imu_rate))  # record_every = 1 s, run_mc's default
    fn, _, n_updates = _mc._compiled(name, setup, block, tuple(devices))
    mesh = Mesh(np.array(devices), ("runs",))
    seeds = jax.device_put(jnp.arange(batch, dtype=jnp.int64), NamedSharding(mesh, PartitionSpec("runs")))
    truth = jax.device_put(prob.truth, NamedSharding(mesh, PartitionSpec()))
    params = jax.device_put(_mc.params_array(setup), NamedSharding(mesh, PartitionSpec()))
    t0 = time.perf_counter()
    lowered = fn.lower(seeds, truth, params)
    t1 = time.perf_counter()
    comp = lowered.compile()
    t2 = time.perf_counter()
    ca = comp.cost_analysis()
    ca = ca[0] if isinstance(ca, list) else ca
    n_steps = int(prob.truth.t.shape[0]) - 1 - prob.k0
    info = dict(
        lower_s=t1 - t0,
        compile_s=t2 - t1,
        steps=n_steps,
        n_updates=n_updates,
        xla_flops_whole_fn_raw=float(ca.get("flops", float("nan"))),
    )

    def call():
        jax.block_until_ready(comp(seeds, truth, params))

    return call, info


# ---- flops per run-step from XLA's cost analysis of one vmapped step --------------------------
def _cost(fn, *xs):
    comp = jax.jit(fn).lower(*xs).compile()
    ca = comp.cost_analysis()
    ca = ca[0] if isinstance(ca, list) else ca
    txt = comp.as_text()
    lapack = 0.0  # XLA counts custom calls as 0 flops: Cholesky n^3/3, triangular solve n^2 k
    for line in txt.splitlines():
        target = re.search(r'custom_call_target="(lapack_d(potrf|trsm)[^"]*)"', line)
        if not target:
            continue
        shapes = [[int(d) for d in g.split(",")] for g in re.findall(r"f64\[([\d,]+)\]", line)]
        a = shapes[0] if target.group(2) == "potrf" else shapes[1]  # (..., n, n)
        n, batch = a[-1], math.prod(a[:-2])
        lapack += batch * (n**3 / 3.0 if target.group(2) == "potrf" else n**2 * math.prod(shapes[0][-2:]) / n)
    targets = set(re.findall(r'custom_call_target="([^"]+)"', txt))
    others = sorted(t for t in targets if not re.match(r"lapack_d(potrf|trsm)", t))
    return dict(
        flops=float(ca.get("flops", 0.0)),
        transcendentals=float(ca.get("transcendentals", 0.0)),
        lapack_flops=lapack,
        lapack_calls=sorted(targets - set(others)),
        while_loops=len(re.findall(r"\bwhile\(", txt)),
        uncounted_custom_calls=others,
    )


def step_flops(name, batch=8):
    """Flops and transcendentals per run-step of filter ``name`` (see the module docstring)."""
    import equinox as eqx

    from jaxnav.filters import make_filter
    from jaxnav.ins import InsSpace, imu_samples

    setup = StudySetup(duration=4.0, burn_in=0.0)
    prob = _mc._problem(setup)
    filt = make_filter(name)
    space = prob.model.space
    # The paper's iterative quaternion mean is a loop (XLA counts its body once); the default
    # Newton mean has none, and there is nothing to correct.
    iterative = space.quat_mean == "iterative"
    iters = space.quat_iterations if iterative else 1
    u1 = imu_samples(jnp.full((1, 3), 1e-4), jnp.array([[0.0, 0.0, -0.196]]), jnp.full(1, 0.02))
    us = jax.tree_util.tree_map(lambda a: jnp.repeat(a, batch, axis=0), u1)
    ms = jnp.repeat(prob.x0[None], batch, axis=0)
    Ps = jnp.repeat(prob.P0[None], batch, axis=0)
    zs = jnp.zeros((batch, 3))
    parts = {}
    for k in (0, 1, iters) if iterative else (1,):
        model = eqx.tree_at(
            lambda mo: mo.space,
            prob.model,
            InsSpace(position_mean=space.position_mean, quat_mean=space.quat_mean, quat_iterations=k),
        )

        def pred(m, P, u, model=model):
            return filt.predict(model, m, P, u)[:2]

        def full(m, P, u, z, model=model):
            mp, Pp, cache, _ = filt.predict(model, m, P, u)
            obs = model.observations[0]  # the RTK position fix (Eqs. 7-8)
            return filt.update(model, obs, mp, Pp, cache, z, obs.R)[:2]

        parts[k] = dict(
            predict=_cost(jax.vmap(pred), ms, Ps, us), predict_update=_cost(jax.vmap(full), ms, Ps, us, zs)
        )
    out = dict(
        batch=batch,
        quat_mean=space.quat_mean,
        quat_iterations=iters if iterative else None,
        loops_removed=all(
            parts[k][w]["while_loops"] == 0
            for k in ((0, 1) if iterative else (1,))
            for w in ("predict", "predict_update")
        ),
    )
    for what in ("predict", "predict_update"):
        cn = parts[iters][what]
        c0, c1 = (parts[0][what], parts[1][what]) if iterative else (cn, cn)  # no loop: body 0
        body = c1["flops"] - c0["flops"]
        out[what] = dict(
            xla_flops_raw=cn["flops"] / batch,
            flops=(c0["flops"] + iters * body + cn["lapack_flops"]) / batch,
            lapack_flops=cn["lapack_flops"] / batch,
            lapack_calls=cn["lapack_calls"],
            quat_loop_body_flops=body / batch,
            transcendentals=(c0["transcendentals"] + iters * (c1["transcendentals"] - c0["transcendentals"]))
            / batch,
            while_loops=cn["while_loops"],
            uncounted_custom_calls=cn["uncounted_custom_calls"],
        )
    frac = setup.gnss_rate / setup.imu_rate
    upd = {k: out["predict_update"][k] - out["predict"][k] for k in ("flops", "transcendentals")}
    out["update"] = upd
    out["updates_per_step"] = frac
    out["flops_per_run_step"] = out["predict"]["flops"] + frac * upd["flops"]
    out["transcendentals_per_run_step"] = out["predict"]["transcendentals"] + frac * upd["transcendentals"]
    return out


# ---- dense matmul reference -------------------------------------------------------------------
def matmul_rate(n=1024, repeats=7):
    rng = np.random.default_rng(0)
    A, B = rng.standard_normal((n, n)), rng.standard_normal((n, n))
    flops = 2.0 * n**3
    ja, jb = jnp.asarray(A), jnp.asarray(B)
    f = jax.jit(lambda a, b: a @ b)
    t_jax, _ = timed(lambda: f(ja, jb).block_until_ready(), repeats, 1.0)
    t_np, _ = timed(lambda: A @ B, repeats, 1.0)
    return dict(
        n=n,
        dtype="float64",
        jax_gflops=flops / t_jax / 1e9,
        numpy_gflops=flops / t_np / 1e9,
        peak_gflops=max(flops / t_jax, flops / t_np) / 1e9,
        **stamp(),
    )


# ---- parts ------------------------------------------------------------------------------------
def sweep(args, flops, peak):
    rows = []
    devices = jax.devices()[:1]
    for name in args.filters:
        for batch in args.batches:
            setup = short_setup(batch, args)
            call, info = compiled_mc(name, setup, batch, devices)
            med, times = timed(call, args.repeats, args.min_time_s)
            run_steps = batch * info["steps"]
            us = 1e6 * med / run_steps
            row = dict(
                filter=name,
                batch=batch,
                duration_s=setup.duration,
                **info,
                run_steps_per_call=run_steps,
                median_s=med,
                n_timed=len(times),
                us_per_run_step=us,
                run_steps_per_s=run_steps / med,
            )
            f = flops.get(name)
            if f:
                row["gflops"] = f["flops_per_run_step"] / us / 1e3
                row["fraction_of_matmul"] = row["gflops"] / peak if peak else None
            rows.append(row)
            print(
                f"  {name:5s} B={batch:5d} {setup.duration:5.1f} s  lower {info['lower_s']:5.1f} s  "
                f"compile {info['compile_s']:5.1f} s  {us:9.2f} us/run-step  "
                f"{run_steps / med:10.0f} run-steps/s"
                + (
                    f"  {row['gflops']:.3f} GFLOP/s ({100 * row['fraction_of_matmul']:.2f}% of matmul)"
                    if f and peak
                    else ""
                ),
                flush=True,
            )
    return rows


def worker_env(n_devices):
    env = dict(os.environ)
    flags = env.get("XLA_FLAGS", "")
    flags = re.sub(r"--xla_force_host_platform_device_count=\d+", "", flags).strip()
    if n_devices > 1:
        flags = f"{flags} --xla_force_host_platform_device_count={n_devices}".strip()
    env["XLA_FLAGS"] = flags
    return env


def run_worker(argv, n_devices, timeout=None):
    cmd = [sys.executable, str(Path(__file__).resolve()), *argv]
    out = subprocess.run(cmd, env=worker_env(n_devices), capture_output=True, text=True, timeout=timeout)
    sys.stderr.write(out.stderr[-2000:] if out.returncode else "")
    lines = [ln for ln in out.stdout.splitlines() if ln.startswith("RESULT ")]
    if out.returncode or not lines:
        raise RuntimeError(
            f"worker {argv} failed (rc {out.returncode}):\n{out.stdout[-2000:]}\n{out.stderr[-3000:]}"
        )
    return json.loads(lines[-1][len("RESULT ") :])


def worker_scaling(args):
    """In a process with 2 forced CPU devices: the same batch on 1 and on 2 devices."""
    devs = jax.devices()
    if len(devs) < 2:
        raise RuntimeError(f"scaling worker needs 2 devices; got {devs}")
    setup = short_setup(args.scaling_batch, args)
    out = {}
    for name in args.filters:
        res = {}
        for nd in (1, 2):
            call, info = compiled_mc(name, setup, args.scaling_batch, devs[:nd])
            med, _ = timed(call, args.repeats, args.min_time_s)
            res[f"{nd}_device"] = dict(
                median_s=med,
                compile_s=info["compile_s"],
                us_per_run_step=1e6 * med / (args.scaling_batch * info["steps"]),
            )
        res["ratio_1_over_2"] = res["1_device"]["median_s"] / res["2_device"]["median_s"]
        out[name] = res
    return dict(batch=args.scaling_batch, duration_s=setup.duration, filters=out)


def worker_study(args):
    """``run_mc`` of the 400 s circle, ACKF, ``args.study_runs`` runs, end to end (this process
    is fresh: the truth simulation, trace and compile are included); then, if fewer than 1000
    runs, the same again (warm) for the extrapolation."""
    setup = StudySetup()
    t0 = time.perf_counter()
    res = run_mc(setup, ("ackf",), runs=args.study_runs, chunk=args.study_chunk, progress=False)
    cold = time.perf_counter() - t0
    out = dict(
        runs=args.study_runs,
        chunk=res.info["chunk"],
        devices=res.info["devices"],
        steps_per_run=res.info["steps_per_run"],
        run_steps=res.info["run_steps"],
        end_to_end_s=cold,
        run_mc_wall_s=res.info["wall_s"],
        diverged=int((~res.per_filter["ackf"].healthy).sum()),
    )
    if args.study_runs < STUDY_RUNS:
        t0 = time.perf_counter()
        run_mc(setup, ("ackf",), runs=args.study_runs, chunk=args.study_chunk, progress=False)
        warm = time.perf_counter() - t0
        fixed = max(cold - warm, 0.0)
        out |= dict(
            warm_s=warm,
            fixed_s=fixed,
            extrapolated=True,
            extrapolated_1000_s=fixed + warm * STUDY_RUNS / args.study_runs,
            us_per_run_step_warm=1e6 * warm / res.info["run_steps"],
        )
    else:
        out |= dict(extrapolated=False, us_per_run_step_end_to_end=1e6 * cold / res.info["run_steps"])
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="smoke test: ackf, B 1 and 16, 2 s runs")
    ap.add_argument("--filters", default=",".join(FILTERS))
    ap.add_argument("--batches", default=",".join(map(str, BATCHES)))
    ap.add_argument("--duration", type=float, default=10.0, help="longest sweep run [s of the circle]")
    ap.add_argument("--run-steps", type=int, default=25600, help="about this many run-steps per call")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--min-time-s", type=float, default=1.0)
    ap.add_argument("--no-sweep", action="store_true", help="skip the sweep, flops and scaling")
    ap.add_argument("--no-scaling", action="store_true")
    ap.add_argument("--scaling-batch", type=int, default=64)
    ap.add_argument("--study", action="store_true", help="time the 400 s circle ACKF study")
    ap.add_argument("--study-runs", type=int, default=STUDY_RUNS)
    ap.add_argument("--study-chunk", type=int, default=None, help="runs per chunk (run_mc's default)")
    ap.add_argument(
        "--study-devices",
        default="cli",
        type=_study_devices,
        help="forced CPU devices for the study: a count, 'cli' (default: what `jaxnav "
        "mc --runs STUDY_RUNS` takes, jaxnav.cli._cpu_devices_for) or 'auto' (2 if "
        "the scaling run says so, else 1)",
    )
    ap.add_argument(
        "--out",
        type=Path,
        default=None,
        help=f"JSON path (default {RESULTS.name} in results/; with --quick, in the temp dir)",
    )
    ap.add_argument("--worker", choices=("scaling", "study"), help=argparse.SUPPRESS)
    args = ap.parse_args()
    args.filters = tuple(s.strip() for s in args.filters.split(",") if s.strip())
    args.batches = tuple(int(s) for s in args.batches.split(",") if s.strip())
    if args.quick:
        args.filters = ("ackf",)
        args.batches, args.duration, args.repeats, args.min_time_s = (1, 16), 2.0, 3, 0.2
        args.scaling_batch = 16
    if args.out is None:
        args.out = Path(tempfile.gettempdir()) / "bench_mc_quick.json" if args.quick else RESULTS
    if args.worker:
        res = worker_scaling(args) if args.worker == "scaling" else worker_study(args)
        print("RESULT " + json.dumps(res))
        return

    old = json.loads(args.out.read_text()) if args.out.exists() else {}
    out = dict(old, benchmark="bench_mc", **stamp())
    out["machine"] = dict(
        cpu_model=cpu_model(),
        cpu_count=os.cpu_count(),
        platform=platform.platform(),
        python=platform.python_version(),
        jax=jax.__version__,
        jaxnav=jaxnav.__version__,
        devices=[str(d) for d in jax.devices()],
    )
    print(
        f"{out['machine']['cpu_model']}, {os.cpu_count()} cores, JAX {jax.__version__}; "
        f"load average {out['load_average']}",
        flush=True,
    )
    t_start = time.perf_counter()

    mm = matmul_rate(repeats=3 if args.quick else 7)
    out["matmul"] = mm
    print(
        f"dense f64 matmul 1024: JAX {mm['jax_gflops']:.1f} GFLOP/s, NumPy {mm['numpy_gflops']:.1f} GFLOP/s",
        flush=True,
    )

    if not args.no_sweep:
        flops = {}
        for name in args.filters:
            flops[name] = step_flops(name)
            f = flops[name]
            print(
                f"  {name:5s} {f['flops_per_run_step'] / 1e3:8.1f} kflop/run-step (predict "
                f"{f['predict']['flops'] / 1e3:.1f} k, of which LAPACK "
                f"{f['predict']['lapack_flops'] / 1e3:.1f} k; update {f['update']['flops'] / 1e3:.1f} k "
                f"every {1 / f['updates_per_step']:.0f} steps); "
                f"{f['transcendentals_per_run_step']:.0f} transcendentals",
                flush=True,
            )
        out["flops"] = dict(flops, **stamp())
        out["sweep"] = dict(
            settings=dict(
                filters=args.filters,
                batches=args.batches,
                duration=args.duration,
                run_steps=args.run_steps,
                repeats=args.repeats,
                min_time_s=args.min_time_s,
                quick=args.quick,
            ),
            rows=sweep(args, flops, mm["peak_gflops"]),
            **stamp(),
        )
        if not args.no_scaling:
            argv = [
                "--worker",
                "scaling",
                "--filters",
                ",".join(args.filters),
                "--duration",
                str(args.duration),
                "--run-steps",
                str(args.run_steps),
                "--repeats",
                str(args.repeats),
                "--min-time-s",
                str(args.min_time_s),
                "--scaling-batch",
                str(args.scaling_batch),
            ]
            sc = run_worker(argv, 2)
            out["scaling"] = dict(sc, **stamp())
            for name, r in sc["filters"].items():
                print(
                    f"  scaling {name:5s} B={sc['batch']}: 1 device "
                    f"{r['1_device']['us_per_run_step']:.2f}, 2 devices "
                    f"{r['2_device']['us_per_run_step']:.2f} us/run-step; "
                    f"ratio {r['ratio_1_over_2']:.2f}",
                    flush=True,
                )

    if args.study:
        nd = args.study_devices if isinstance(args.study_devices, int) else None
        if args.study_devices == "cli":
            from jaxnav.cli import _cpu_devices_for

            nd = _cpu_devices_for(len(os.sched_getaffinity(0)), args.study_runs)
        elif nd is None:
            r = out.get("scaling", {}).get("filters", {}).get("ackf")
            nd = 2 if r and r["ratio_1_over_2"] > 1.0 else 1
        argv = ["--worker", "study", "--study-runs", str(args.study_runs)]
        if args.study_chunk:
            argv += ["--study-chunk", str(args.study_chunk)]
        load0 = load_average()
        st = run_worker(argv, nd)
        out["study"] = dict(st, n_devices=nd, target_s=TARGET_S, load_average_start=load0, **stamp())
        t = st["extrapolated_1000_s"] if st["extrapolated"] else st["end_to_end_s"]
        out["study"]["meets_target"] = t < TARGET_S
        label = f"EXTRAPOLATED from {st['runs']} runs" if st["extrapolated"] else "measured"
        print(
            f"study: ACKF, 400 s circle, {st['runs']} runs on {nd} device(s), chunk {st['chunk']}: "
            f"{st['end_to_end_s']:.1f} s end to end; 1000 runs: {t:.0f} s ({label}); target "
            f"{TARGET_S:.0f} s: {'met' if t < TARGET_S else 'NOT met'}",
            flush=True,
        )

    out["elapsed_s"] = time.perf_counter() - t_start
    out["load_average_end"] = load_average()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(out, indent=1, default=lambda o: dataclasses.asdict(o)))
    print(f"total {out['elapsed_s']:.1f} s; wrote {args.out}")


if __name__ == "__main__":
    main()
