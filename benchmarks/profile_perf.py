"""Where the CPU time of ``run_mc``'s chunk function goes by library: the compiled kernels, XLA's
runtime, the dot library, the allocator, LAPACK; sampled with Linux ``perf``.

What is measured
    ``run_mc``'s compiled chunk function (``jaxnav.nav._mc._compiled``; the circle study, no
    burn-in) for ``--filter`` with ``--chunk`` runs on ``--devices`` CPU devices (the study's
    configuration by default: 25 devices of 8 runs), compiled and warmed up, then called in a
    loop while ``perf record -F 999`` samples the process for ``--seconds``. The samples are
    grouped by where they fall (:data:`GROUPS`, first match wins): XLA's generated kernels
    (``[JIT]``, which perf cannot name: the fused elementwise work, the strapdown, the means),
    the dot kernels and runtime of YNNPACK (XLA:CPU's batched products: the covariance), XLA's
    thunk runtime (the executor that launches each kernel and conditional, its thread pool),
    the C library's allocator and copies, OpenBLAS/LAPACK (the Cholesky factorisations),
    the maths library, Python, the kernel. The ablation (``ablate_mc_step.py``) says what each
    part of the filter costs; this says how much of the time is arithmetic at all.

Why
    The step runs at a few per cent of the machine's dense matmul rate; whether the rest is in
    the kernels (memory traffic, scalar remainders) or around them (launches, allocations)
    decides which kind of change can still pay.

How to run
    python benchmarks/profile_perf.py                           # ACKF, 25 devices x 8 runs, 15 s
    python benchmarks/profile_perf.py --filter ckf --seconds 30
    Needs ``perf`` on the PATH and permission to sample this process (``perf_event_paranoid``
    <= 2 for one's own processes); exits with a message otherwise. Sampling slows the process a
    little: compare the shares, not the us per run-step, with the other benchmarks.
    JSON goes to benchmarks/results/profile_perf.json unless --out is given.
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

RESULTS = Path(__file__).resolve().parent / "results" / "profile_perf.json"

#: (group, where the sample falls: a regular expression on perf's "shared object" and
#: "symbol" columns, joined by a tab); the first that matches takes the sample.
GROUPS = (
    ("jit_kernels", r"^\[JIT\]"),
    ("ynnpack_dot", r"\tynn::dot_"),
    ("ynnpack_other", r"\t(ynn|slinky)::"),
    (
        "allocator",
        r"^libc[.-].*\t(_int_malloc|_int_free|malloc|free|cfree|unlink_chunk|"
        r"malloc_consolidate|_int_realloc|realloc|calloc)",
    ),
    ("copies", r"^libc[.-].*\t__(memmove|memcpy|memset)"),
    ("xla_runtime", r"^libjax_common"),
    ("lapack_blas", r"(openblas|_lapack|cython_lapack|cython_blas|liblapack|libblas)"),
    ("libm", r"^libm[.-]"),
    ("python", r"^libpython|^python"),
    ("kernel", r"^\[kernel"),
    ("libc_other", r"^libc[.-]"),
)


def _child(args) -> None:
    """The profiled process: compile, warm up, then call the chunk function until killed."""
    import _ab
    import jax

    jax.config.update("jax_num_cpu_devices", args.devices)
    from jaxnav.nav import _mc

    setup, devs, seeds, truth, params, n_steps = _ab.mc_inputs(args.chunk, args.duration)
    fn, _, _ = _mc._compiled(args.filter, setup, int(setup.imu_rate), devs)
    jax.block_until_ready(fn(seeds, truth, params))
    print(f"ready {n_steps}", flush=True)
    while True:
        t0 = time.perf_counter()
        jax.block_until_ready(fn(seeds, truth, params))
        print(f"call {time.perf_counter() - t0:.6f}", flush=True)


def _groups(report: str) -> tuple[dict, list]:
    """Shares per group (per cent of the samples) and the largest symbols, from ``perf report
    -F sample,dso,sym -t TAB`` text (sample counts, so that the thousands of unnamed kernel
    addresses are not lost to rounding)."""
    counts = {g: 0 for g, _ in GROUPS} | {"unmatched": 0}
    rows = []
    for line in report.splitlines():
        parts = line.split("\t")  # samples, shared object, symbol
        if line.startswith("#") or len(parts) != 3 or not parts[0].strip().isdigit():
            continue
        n = int(parts[0])
        dso, sym = parts[1].strip(), re.sub(r"^\[[.k]\]\s*", "", parts[2].strip())
        group = next((g for g, pat in GROUPS if re.search(pat, f"{dso}\t{sym}")), "unmatched")
        counts[group] += n
        rows.append((n, dso, sym, group))
    total = max(sum(counts.values()), 1)
    top = [
        dict(percent=100 * n / total, dso=dso, symbol=sym[:120], group=g)
        for n, dso, sym, g in sorted(rows, key=lambda r: -r[0])[:25]
    ]
    return {g: 100 * c / total for g, c in counts.items()}, top


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--filter", default="ackf")
    ap.add_argument("--chunk", type=int, default=200, help="runs per call (8 per device in run_mc)")
    ap.add_argument("--devices", type=int, default=25, help="forced CPU devices")
    ap.add_argument("--duration", type=float, default=20.0, help="seconds of the circle per run")
    ap.add_argument("--seconds", type=float, default=15.0, help="how long perf samples")
    ap.add_argument("--out", type=Path, default=RESULTS)
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        return _child(args)
    perf = shutil.which("perf")
    if perf is None:
        raise SystemExit("profile_perf.py: `perf` is not on the PATH (Linux perf tools are needed).")
    from _machine import cpu_model, load_average, stamp, write_results

    cmd = [
        sys.executable,
        __file__,
        "--child",
        "--filter",
        args.filter,
        "--chunk",
        str(args.chunk),
        "--devices",
        str(args.devices),
        "--duration",
        str(args.duration),
    ]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True)
    calls, n_steps = [], None
    try:
        line = proc.stdout.readline()
        if not line.startswith("ready"):
            raise SystemExit(f"profile_perf.py: the profiled process did not start ({line!r}).")
        n_steps = int(line.split()[1])

        def collect():
            for ln in proc.stdout:
                if ln.startswith("call"):
                    calls.append(float(ln.split()[1]))

        threading.Thread(target=collect, daemon=True).start()
        load = load_average()
        with tempfile.TemporaryDirectory() as tmp:
            data = os.path.join(tmp, "perf.data")
            rec = subprocess.run(
                [
                    perf,
                    "record",
                    "-F",
                    "999",
                    "-p",
                    str(proc.pid),
                    "-o",
                    data,
                    "--",
                    "sleep",
                    str(args.seconds),
                ],
                capture_output=True,
                text=True,
            )
            if rec.returncode != 0 or not os.path.exists(data):
                raise SystemExit(
                    "profile_perf.py: `perf record` failed (permission? see "
                    f"/proc/sys/kernel/perf_event_paranoid):\n{rec.stderr[-1500:]}"
                )
            rep = subprocess.run(
                [
                    perf,
                    "report",
                    "-i",
                    data,
                    "--no-children",
                    "-F",
                    "sample,dso,sym",
                    "-g",
                    "none",
                    "-t",
                    "\t",
                ],
                capture_output=True,
                text=True,
                check=True,
            ).stdout
    finally:
        proc.kill()
        proc.wait()
    shares, top = _groups(rep)
    run_steps = args.chunk * n_steps
    us = [1e6 * c / run_steps for c in calls]
    print(
        f"{cpu_model()}, {args.devices} CPU devices, {args.chunk} runs x {n_steps} steps, "
        f"{args.filter}; load average {load}; {len(calls)} calls while sampled"
        + (f", median {sorted(us)[len(us) // 2]:.2f} us/run-step" if us else "")
    )
    for g, pct in sorted(shares.items(), key=lambda kv: -kv[1]):
        print(f"  {g:14s} {pct:5.1f}%")
    write_results(
        args.out,
        dict(
            benchmark="profile_perf",
            **stamp(),
            machine=cpu_model(),
            settings=vars(args) | {"out": str(args.out)},
            steps_per_run=n_steps,
            load_average_start=load,
            us_per_run_step_while_sampled=us,
            shares_percent=shares,
            top_symbols=top,
        ),
    )


if __name__ == "__main__":
    main()
