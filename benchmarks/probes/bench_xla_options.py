"""XLA compile options on ``run_mc``'s chunk function: each variant against jaxnav's own options,
A/B in one process.

What is measured
    ``run_mc``'s compiled chunk function (``jaxnav.nav._mc._compiled``; the circle study, no
    burn-in) for each filter of ``--filters``, compiled once with the options jaxnav uses
    (``jaxnav.nav._mc.cpu_compile_options()`` on CPU: "base") and once per ``--variant
    NAME=KEY:VALUE[,KEY:VALUE...]`` with those options added. Per variant: lower and compile
    seconds, then microseconds per run-step over ``--repeats`` calls, interleaved call by call
    (``_ab.interleaved``), median and minimum, the ratio of base's median (minimum) to the
    variant's (above 1: the variant is faster), and the largest difference of the per-run
    metrics against base (zero where an option does not change the arithmetic).

Why
    XLA:CPU's scheduling, emitter and math options change the compiled program without a change
    to jaxnav; an option that measures faster could be added to ``CPU_COMPILE_OPTIONS``. An
    option this jaxlib does not know fails the compile with ``No such compile option``.

How to run
    python benchmarks/probes/bench_xla_options.py --devices 25 --chunk 200 --duration 4 --repeats 21 \\
        --variant nocon=xla_cpu_enable_concurrency_optimized_scheduler:false \\
        --variant fastrt=xla_cpu_opt_preset:CPU_OPT_PRESET_FAST_RUNTIME \\
        --variant mem=xla_cpu_scheduler_type:CPU_SCHEDULER_TYPE_MEMORY_OPTIMIZED
    JSON goes to benchmarks/results/bench_xla_options.json unless --out is given.
"""

from __future__ import annotations

import sys as _sys
from pathlib import Path as _Path

_sys.path.insert(0, str(_Path(__file__).resolve().parents[1]))  # benchmarks/: _ab.py, _machine.py

from pathlib import Path
from unittest import mock

import _ab

RESULTS = Path(__file__).resolve().parents[1] / "results" / "bench_xla_options.json"


def _value(text: str):
    """An option's value from the command line: booleans and numbers as such, else the text."""
    low = text.lower()
    if low in ("true", "false"):
        return low == "true"
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text


def parse_variant(spec: str) -> tuple[str, dict]:
    """``NAME=KEY:VALUE[,KEY:VALUE...]`` -> ``(NAME, {KEY: VALUE})``."""
    name, sep, rest = spec.partition("=")
    opts = {}
    for item in rest.split(",") if sep else ():
        key, colon, val = item.partition(":")
        if not colon or not key:
            raise SystemExit(f"--variant {spec!r}: expected NAME=KEY:VALUE[,KEY:VALUE...]")
        opts[key.strip()] = _value(val.strip())
    if not name or not opts:
        raise SystemExit(f"--variant {spec!r}: expected NAME=KEY:VALUE[,KEY:VALUE...]")
    return name, opts


def main() -> None:
    def extra(ap):
        ap.add_argument(
            "--variant",
            action="append",
            default=[],
            metavar="NAME=KEY:VALUE,...",
            help="compile options added to jaxnav's (repeat for several variants)",
        )

    args = _ab.cli(__doc__.split("\n")[0], "ackf", RESULTS, extra=extra)
    if not args.variant:
        raise SystemExit("give at least one --variant NAME=KEY:VALUE")
    import jaxnav  # noqa: F401  (float64)
    from jaxnav.nav import _mc

    base = dict(_mc.cpu_compile_options())
    specs = dict(parse_variant(v) for v in args.variant)

    def with_options(extra_opts):
        return lambda: mock.patch.object(_mc, "cpu_compile_options", lambda: base | extra_opts)

    def on_row(row, line):
        print(line, flush=True)
        b = row["base"]
        for v, opts in specs.items():
            r = row[v]
            r["options"] = opts
            r["ratio_base_over_variant"] = b["median_us_per_run_step"] / r["median_us_per_run_step"]
            r["ratio_base_over_variant_min"] = b["min_us_per_run_step"] / r["min_us_per_run_step"]
            print(
                f"    {v}: x{r['ratio_base_over_variant']:.3f} (minima x"
                f"{r['ratio_base_over_variant_min']:.3f})",
                flush=True,
            )

    variants = {"base": with_options({})} | {n: with_options(o) for n, o in specs.items()}
    rows, devs, n_steps = _ab.rows_for_filters(args, variants, on_row, note=f"base options {base}; ")
    _ab.write(args, "bench_xla_options", rows, devs, n_steps, base_options=base)


if __name__ == "__main__":
    main()
