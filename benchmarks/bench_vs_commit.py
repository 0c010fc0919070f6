"""The Monte-Carlo engine of this checkout against the one of an earlier commit, in one process.

What is measured
    ``run_mc``'s compiled chunk function (``jaxnav.nav._mc._compiled``: IMU and RTK simulation
    from the seed, the 22-state filter at 50 Hz with 1 Hz RTK updates, the on-the-fly metrics;
    the circle study, no burn-in) for each filter of ``--filters``, built once from this
    checkout's ``jaxnav`` and once from ``--base``'s: that commit's ``jaxnav/`` is extracted by
    ``git archive`` into a temporary folder and imported under the name ``jaxnav_base`` (the
    package imports itself only relatively, so both live in one process). Both run the same
    seeds on the same devices; their calls are interleaved call by call (a changing machine load
    hits both alike). Per filter and version: lower + compile seconds, then microseconds per
    run-step over ``--repeats`` calls, median and minimum, the speed-up (base median over this
    checkout's), and the largest difference of the per-run metrics, absolute and, per metric,
    relative to that metric's largest magnitude (round-off where the change reorders arithmetic,
    zero where it does not change the program). This checkout's program is
    built first, so its lower + compile time includes the process's first tracing of the shared
    code (JAX's own caches): compare compile times with ``bench_compile.py``, one version per run.

Why
    A change to the filters or the INS model that is meant to be faster is measured against the
    code before it, in the configuration ``run_mc`` uses on CPU (8 runs per device), without
    keeping a switch for the old form in the library.

How to run
    python benchmarks/bench_vs_commit.py --base HEAD~1                 # ACKF, 32 runs, 4 devices
    python benchmarks/bench_vs_commit.py --base 156b0bb --filters ackf,aukf,ckf,ukf,ekf --repeats 9
    JSON goes to benchmarks/results/bench_vs_commit.json unless --out is given.
"""

from __future__ import annotations

import importlib
import statistics
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

import _ab

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results" / "bench_vs_commit.json"


def _extract_base(commit: str, into: Path) -> str:
    """``jaxnav/`` of ``commit`` as the package ``jaxnav_base`` under ``into``; returns the full
    commit hash."""
    full = subprocess.run(
        ["git", "-C", str(ROOT), "rev-parse", commit], check=True, capture_output=True, text=True
    ).stdout.strip()
    archive = into / "base.tar"
    subprocess.run(["git", "-C", str(ROOT), "archive", "-o", str(archive), full, "jaxnav"], check=True)
    with tarfile.open(archive) as tar:
        tar.extractall(into, filter="data")
    (into / "jaxnav").rename(into / "jaxnav_base")
    return full


def _build(pkgname: str, name: str, chunk: int, duration: float, devs):
    """``(compiled, args, run_steps, lower + compile s)`` of ``pkgname``'s chunk function."""
    mc = importlib.import_module(pkgname + ".nav._mc")
    setup, devs, seeds, truth, params, n_steps = _ab.mc_inputs(chunk, duration, devs, package=pkgname)
    args = (seeds, truth, params)
    t0 = time.perf_counter()
    fn, _, _ = mc._compiled.__wrapped__(name, setup, int(setup.imu_rate), devs)
    comp = fn.lower(*args).compile()
    return comp, args, chunk * n_steps, time.perf_counter() - t0


def main() -> None:
    args = _ab.cli(
        __doc__.split("\n")[0],
        "ackf",
        RESULTS,
        extra=lambda ap: ap.add_argument("--base", required=True, help="the commit to compare with"),
    )
    import jax
    from _machine import cpu_model, load_average, stamp, write_results

    tmp = tempfile.TemporaryDirectory()
    base = _extract_base(args.base, Path(tmp.name))
    sys.path.insert(0, tmp.name)
    import jaxnav_base  # noqa: F401

    import jaxnav  # noqa: F401  (float64)

    devs = tuple(jax.devices())
    print(
        f"{cpu_model()}, {len(devs)} CPU device(s), {args.chunk} runs x {args.duration:g} s; base "
        f"{base[:10]}; load average {load_average()}",
        flush=True,
    )
    rows = []
    for name in [s.strip() for s in args.filters.split(",") if s.strip()]:
        built = {
            v: _build(pkg, name, args.chunk, args.duration, devs)
            for v, pkg in (("this", "jaxnav"), ("base", "jaxnav_base"))
        }
        outs = {v: jax.block_until_ready(b[0](*b[1])) for v, b in built.items()}
        times = {v: [] for v in built}
        for _ in range(args.repeats):
            for v, (comp, a, _, _) in built.items():
                t0 = time.perf_counter()
                jax.block_until_ready(comp(*a))
                times[v].append(time.perf_counter() - t0)
        diff, rel = _ab.metric_differences(outs["this"], outs["base"])
        row = dict(
            filter=name,
            max_abs_metric_difference=diff,
            max_rel_metric_difference=max(rel.values()),
            rel_metric_difference=rel,
        )
        for v, (_, _, run_steps, build_s) in built.items():
            row[v] = dict(
                lower_compile_s=build_s,
                n=len(times[v]),
                median_us_per_run_step=1e6 * statistics.median(times[v]) / run_steps,
                min_us_per_run_step=1e6 * min(times[v]) / run_steps,
            )
        row["speed_up"] = row["base"]["median_us_per_run_step"] / row["this"]["median_us_per_run_step"]
        rows.append(row)
        print(
            f"  {name:5s} "
            + "  ".join(
                f"{v} {row[v]['median_us_per_run_step']:6.2f} us/run-step "
                f"(min {row[v]['min_us_per_run_step']:.2f}; "
                f"lower + compile {row[v]['lower_compile_s']:.1f} s)"
                for v in built
            )
            + f"  speed-up x{row['speed_up']:.3f}; max metric difference {diff:.1e} (relative "
            f"{row['max_rel_metric_difference']:.1e})",
            flush=True,
        )
    settings = vars(args) | {"out": str(args.out), "base_commit": base}
    write_results(
        args.out,
        dict(
            benchmark="bench_vs_commit",
            **stamp(),
            machine=cpu_model(),
            settings=settings,
            devices=[str(d) for d in devs],
            rows=rows,
        ),
    )
    tmp.cleanup()


if __name__ == "__main__":
    main()
