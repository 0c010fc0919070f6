"""Start-up cost of the Monte-Carlo engine: tracing and XLA compilation of ``run_mc``'s chunk
function per filter, under several sets of XLA:CPU compile options, and what each trades
between compile and run time.

What is measured
    For each filter of ``--filters``: ``run_mc``'s chunk function (``jaxnav.nav._mc._compiled``,
    a fresh jit, the persistent compilation cache off) for ``--chunk`` runs on ``--devices`` CPU
    devices: the seconds of ``lower`` (tracing, vmap, lowering to StableHLO) and of ``compile``
    (XLA) for each of ``--variants``, every option given explicitly so that a variant means the
    same on every version of the engine:

    * ``elemental``: ``xla_cpu_use_fusion_emitters=False``, XLA:CPU's elemental emitters (what
      jaxnav's ``run_mc`` uses on CPU: ``jaxnav.nav._mc.CPU_COMPILE_OPTIONS``);
    * ``fusion``: ``xla_cpu_use_fusion_emitters=True``, XLA's default;
    * a suffix ``-O1`` (e.g. ``fusion-O1``): ``xla_backend_optimization_level=1`` (LLVM's level;
      2 is XLA's default).

    Then each compiled program's microseconds per run-step over ``--repeats`` calls,
    interleaved call by call (a changing load hits all alike): median and minimum, and the
    largest difference of the metrics from the first variant. The first variant compiled pays
    nothing extra (``lower`` is shared); compile time hardly depends on the duration of the
    runs, ``--duration`` only sets the length of the timed calls.

    The script uses only what every version of the engine has, so the same file measures an
    older checkout: ``PYTHONPATH=/path/to/old/checkout python benchmarks/bench_compile.py``.

How to run
    python benchmarks/bench_compile.py                       # five filters, elemental and fusion
    python benchmarks/bench_compile.py --filters ackf --variants elemental --repeats 0
    JSON goes to benchmarks/results/bench_compile.json unless --out is given.
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import jax
import numpy as np

RESULTS = Path(__file__).resolve().parent / "results" / "bench_compile.json"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--filters", default="ekf,ckf,ackf,ukf,aukf")
    ap.add_argument("--chunk", type=int, default=32, help="runs per call (run_mc: 8 per CPU device)")
    ap.add_argument("--devices", type=int, default=4, help="forced CPU devices")
    ap.add_argument("--duration", type=float, default=20.0, help="seconds of the circle per timed run")
    ap.add_argument(
        "--variants",
        default="elemental,fusion",
        help="compile-option sets: elemental, fusion, each optionally with -O1",
    )
    ap.add_argument("--repeats", type=int, default=7, help="timed calls per variant (0: compile only)")
    ap.add_argument("--out", type=Path, default=RESULTS)
    args = ap.parse_args()
    jax.config.update("jax_num_cpu_devices", args.devices)
    jax.config.update("jax_enable_compilation_cache", False)
    from _ab import interleaved, mc_inputs
    from _machine import cpu_model, load_average, stamp, write_results

    import jaxnav
    from jaxnav.nav import _mc

    levels = [v.strip() for v in args.variants.split(",") if v.strip()]
    for v in levels:
        if (
            v.split("-")[0] not in ("elemental", "fusion")
            or v.count("-") > 1
            or ("-" in v and v.split("-")[1] != "O1")
        ):
            ap.error(f"--variants: unknown variant {v!r} (elemental, fusion, elemental-O1, fusion-O1)")
    setup, devs, seeds, truth, params, n_steps = mc_inputs(args.chunk, args.duration)
    run_steps = args.chunk * n_steps
    load_start = load_average()
    print(
        f"{cpu_model()}, {len(devs)} CPU device(s), {args.chunk} runs x {n_steps} steps; jaxnav from "
        f"{Path(jaxnav.__file__).parent}; load average {load_start}",
        flush=True,
    )
    rows = []
    for name in [s.strip() for s in args.filters.split(",") if s.strip()]:
        fn, _, _ = _mc._compiled.__wrapped__(name, setup, int(setup.imu_rate), devs)
        t0 = time.perf_counter()
        low = fn.lower(seeds, truth, params)
        row = dict(filter=name, lower_s=time.perf_counter() - t0, variants={})
        comp = {}
        for lev in levels:
            t0 = time.perf_counter()
            comp[lev] = low.compile(compiler_options=_options(lev))
            row["variants"][lev] = dict(compile_s=time.perf_counter() - t0)
        outs = {lev: jax.block_until_ready(c(seeds, truth, params)) for lev, c in comp.items()}
        times = interleaved(comp, (seeds, truth, params), args.repeats)
        first = levels[0]
        for lev in levels:
            r = row["variants"][lev]
            if times[lev]:
                r["median_us_per_run_step"] = 1e6 * statistics.median(times[lev]) / run_steps
                r["min_us_per_run_step"] = 1e6 * min(times[lev]) / run_steps
            r["max_abs_metric_difference"] = max(
                float(np.max(np.abs(np.asarray(outs[first][k], float) - np.asarray(outs[lev][k], float))))
                for k in outs[first]
            )
        rows.append(row)
        parts = []
        for lev in levels:
            r = row["variants"][lev]
            run = (
                f", {r['median_us_per_run_step']:.2f} us/run-step (min {r['min_us_per_run_step']:.2f})"
                if "median_us_per_run_step" in r
                else ""
            )
            parts.append(
                f"{lev}: compile {r['compile_s']:.1f} s{run}, metric diff "
                f"{r['max_abs_metric_difference']:.1e}"
            )
        print(f"  {name:5s} lower {row['lower_s']:.1f} s; " + "; ".join(parts), flush=True)
    settings = vars(args) | {"out": str(args.out), "jaxnav": str(Path(jaxnav.__file__).parent)}
    write_results(
        args.out,
        dict(
            benchmark="bench_compile",
            **stamp(),
            machine=cpu_model(),
            settings=settings,
            devices=[str(d) for d in devs],
            steps_per_run=n_steps,
            load_average_start=load_start,
            rows=rows,
        ),
    )


def _options(variant: str) -> dict:
    """The XLA compile options of a ``--variants`` entry (every one explicit)."""
    base, _, level = variant.partition("-")
    return {
        "xla_cpu_use_fusion_emitters": base == "fusion",
        "xla_backend_optimization_level": 1 if level == "O1" else 2,
    }


if __name__ == "__main__":
    main()
