"""Print the README's benchmark tables (Markdown) from the JSON files in benchmarks/results/.

    .venv/bin/python benchmarks/report.py [PATH]     # bench_generic.json (default) or bench_mc.json

The file's ``benchmark`` key picks the table: :func:`generic_table` or :func:`mc_table`.
"""

import json
import sys
from pathlib import Path

NAMES = {"ekf": "EKF", "ckf": "CKF", "ackf": "ACKF", "ukf": "UKF", "aukf": "AUKF"}


def generic_table(d):
    m = d["machine"]
    rows = {(r["filter"], r["library"], r["model"], r["mode"]): r["us_per_step"] for r in d["results"]}
    print(
        f"Measured {d['date'][:16]} on {m['cpu_model']}, {m['cpu_count']} cores, CPU only, JAX {m['jax']}, "
        f"float64 (`python benchmarks/bench_generic.py`; JSON in `benchmarks/results/`). Microseconds per "
        "step (per run-step for 64 vmapped runs); a ratio > 1 means jaxnav is faster.\n"
    )
    print("| model | mode | filter | jaxnav | dynamax | FilterPy | dynamax / jaxnav | FilterPy / jaxnav |")
    print("|---|---|---|---|---|---|---|---|")
    for model in ("ct4", "l96"):
        for mode in ("jit", "vmap64"):
            for f in ("EKF", "CKF", "ACKF", "UKF", "AUKF"):
                j = rows[(f, "jaxnav", model, mode)]
                dy = rows.get((f, "dynamax", model, mode))
                fp = rows.get((f, "filterpy", model, "loop")) if mode == "jit" else None
                cells = [
                    model,
                    "1 run" if mode == "jit" else "vmap 64",
                    f,
                    f"{j:.2f}",
                    f"{dy:.2f}" if dy else "-",
                    f"{fp:.0f}" if fp else "-",
                    f"{dy / j:.2f}" if dy else "-",
                    f"{fp / j:.0f}" if fp else "-",
                ]
                print("| " + " | ".join(cells) + " |")


def mc_table(d, name="bench_mc.json"):
    """bench_mc.json (or the file ``name``): us per run-step against the batch size, the FLOP
    fraction, the device scaling and the 1000-run study (each section with its own date and load
    average)."""
    m = d["machine"]
    mm = d.get("matmul", {})
    print(
        f"Measured on {m['cpu_model']}, {m['cpu_count']} cores, CPU only, JAX {m['jax']}, float64 "
        f"(`python benchmarks/bench_mc.py`; JSON in `benchmarks/results/{name}`). The CPU may be "
        "shared: the load average (1, 5, 15 min) is given with each measurement.\n"
    )
    sw = d.get("sweep")
    if sw:
        rows = sw["rows"]
        batches = sorted({r["batch"] for r in rows})
        filters = [f for f in NAMES if any(r["filter"] == f for r in rows)]
        cell = {(r["filter"], r["batch"]): r for r in rows}
        print(
            f"**Monte-Carlo throughput** ({sw['date'][:16]}, load average {sw['load_average']}): "
            "microseconds per run-step of `run_mc`'s compiled function (IMU/RTK simulation, filter, "
            "metrics; 50 Hz IMU, 1 Hz RTK, inclined circle) for B runs vmapped on one CPU device, median "
            "of >= 3 calls after a warm-up; in brackets the share of the dense float64 matmul rate "
            f"measured in the same run ({mm.get('peak_gflops', float('nan')):.0f} GFLOP/s, 1024 x 1024; "
            f"JAX {mm.get('jax_gflops', float('nan')):.0f}, "
            f"NumPy {mm.get('numpy_gflops', float('nan')):.0f}) that the filter's arithmetic reaches.\n"
        )
        print("| filter | kflop / run-step | " + " | ".join(f"B = {b}" for b in batches) + " | compile [s] |")
        print("|---|---|" + "---|" * len(batches) + "---|")
        fl = d.get("flops", {})
        for f in filters:
            cells = [NAMES[f], f"{fl[f]['flops_per_run_step'] / 1e3:.0f}" if f in fl else "-"]
            for b in batches:
                r = cell.get((f, b))
                if r is None:
                    cells.append("-")
                    continue
                frac = r.get("fraction_of_matmul")
                cells.append(f"{r['us_per_run_step']:.1f}" + (f" ({100 * frac:.1f}%)" if frac else ""))
            comp = [r["compile_s"] for r in rows if r["filter"] == f]
            cells.append(f"{min(comp):.0f}-{max(comp):.0f}")
            print("| " + " | ".join(cells) + " |")
        # the quaternion mean's iterations per filter (None: the Newton mean, no loop)
        its = {r.get("quat_iterations", 3) for r in fl.values() if isinstance(r, dict)} - {None}
        qmean = (
            f"the {max(its)}-iteration quaternion mean counted {max(its)} times"
            if its
            else "the quaternion mean by one Newton step (no loop)"
        )
        print(
            "\nkflop / run-step: XLA's cost analysis of one vmapped predict (+ 1/50 of an update), with "
            "the LAPACK Cholesky/triangular solves (custom calls, not counted by XLA) added and "
            f"{qmean}; transcendentals excluded; the simulation and "
            "the metrics are not counted, so the percentages are lower bounds.\n"
        )
    sc = d.get("scaling")
    if sc:
        print(
            f"**Devices** ({sc['date'][:16]}, load average {sc['load_average']}): B = {sc['batch']} runs "
            "sharded over 2 forced CPU devices (`XLA_FLAGS=--xla_force_host_platform_device_count=2`) "
            "against 1 device, us per run-step: "
            + "; ".join(
                f"{NAMES[f]} {r['1_device']['us_per_run_step']:.1f} -> "
                f"{r['2_device']['us_per_run_step']:.1f} (x{r['ratio_1_over_2']:.2f})"
                for f, r in sc["filters"].items()
            )
            + ".\n"
        )
    for key in ("study", "study_2_devices"):
        st = d.get(key)
        if st:
            _study_line(st)


def _study_line(st):
    if True:
        if st["extrapolated"]:
            what = (
                f"**{st['extrapolated_1000_s'] / 60:.1f} min, EXTRAPOLATED** from {st['runs']} runs "
                f"(chunk {st['chunk']}: {st['end_to_end_s']:.0f} s end to end, "
                f"{st['warm_s']:.0f} s warm; "
                f"1000-run estimate = fixed {st['fixed_s']:.0f} s + 1000/{st['runs']} x warm)"
            )
        else:
            what = (
                f"**{st['end_to_end_s'] / 60:.1f} min** measured end to end (chunk {st['chunk']}, "
                f"{st['us_per_run_step_end_to_end']:.1f} us per run-step all included)"
            )
        print(
            f"**The 1000-run x 400 s inclined-circle ACKF study** (`run_mc(StudySetup(), ('ackf',), "
            f"runs=1000)`, {st['date'][:16]}, load average at the start {st['load_average_start']}, "
            f"{st['n_devices']} device(s)): {what}; target {st['target_s'] / 60:.0f} min: "
            f"{'met' if st['meets_target'] else 'not met'}; {st['diverged']} of {st['runs']} runs "
            "diverged.\n"
        )


if __name__ == "__main__":
    default = Path(__file__).parent / "results" / "bench_generic.json"
    path = Path(sys.argv[1]) if len(sys.argv) > 1 else default
    data = json.loads(path.read_text())
    if data.get("benchmark") == "bench_mc":
        mc_table(data, path.name)
    else:
        generic_table(data)
