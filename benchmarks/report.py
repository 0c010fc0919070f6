"""Print the README's benchmark table (Markdown) from benchmarks/results/bench_generic.json.

    .venv/bin/python benchmarks/report.py [PATH]
"""

import json
import sys
from pathlib import Path

path = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(__file__).parent / "results" / "bench_generic.json"
d = json.loads(path.read_text())
m = d["machine"]
rows = {(r["filter"], r["library"], r["model"], r["mode"]): r["us_per_step"] for r in d["results"]}
print(f"Measured {d['date'][:16]} on {m['cpu_model']}, {m['cpu_count']} cores, CPU only, JAX {m['jax']}, "
      f"float64 (`python benchmarks/bench_generic.py`; JSON in `benchmarks/results/`). Microseconds per "
      "step (per run-step for 64 vmapped runs); a ratio > 1 means jaxnav is faster.\n")
print("| model | mode | filter | jaxnav | dynamax | FilterPy | dynamax / jaxnav | FilterPy / jaxnav |")
print("|---|---|---|---|---|---|---|---|")
for model in ("ct4", "l96"):
    for mode in ("jit", "vmap64"):
        for f in ("EKF", "CKF", "ACKF", "UKF", "AUKF"):
            j = rows[(f, "jaxnav", model, mode)]
            dy = rows.get((f, "dynamax", model, mode))
            fp = rows.get((f, "filterpy", model, "loop")) if mode == "jit" else None
            cells = [model, "1 run" if mode == "jit" else "vmap 64", f, f"{j:.2f}",
                     f"{dy:.2f}" if dy else "-", f"{fp:.0f}" if fp else "-",
                     f"{dy / j:.2f}" if dy else "-", f"{fp / j:.0f}" if fp else "-"]
            print("| " + " | ".join(cells) + " |")
