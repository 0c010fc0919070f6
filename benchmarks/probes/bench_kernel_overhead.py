"""What a kernel costs on XLA:CPU inside a scan, and how the chunk function's time and CPU use
depend on the runs per device: whether the Monte-Carlo step is bound by its kernel count.

What is measured
    * ``chain``: a ``lax.scan`` of 2000 steps whose body is a chain of K links on ``(B,)``
      arrays (``y = 1/(x + 1.5); x = y*y + y``), K = 10 and 50, (a) as one XLA fusion (no
      boundary: XLA fuses the whole chain), (b) with every link a :func:`jaxnav._staging.stage`
      (a conditional: the boundary the INS step uses), (c) with a tiny reduction between links
      (a kernel boundary without a conditional). Per extra link: the difference of the K = 50
      and K = 10 times over 40; per kernel: over the difference of the kernels counted in the
      compiled HLO text (fusions, conditionals, copies). The median of 7 calls each.
    * ``grid``: ``run_mc``'s chunk function (the circle study, no burn-in, ``--duration`` s) on D
      forced CPU devices with B runs each, for each ``DxB`` of ``--grid``: wall time and the
      process's CPU time (user + system) per run-step, medians of ``--repeats`` calls after a
      warm-up, and their ratio (the cores in use; 2 is all of this machine's). The kernels per
      step of the scan's step body (fusions, conditionals with their taken branch, copies, dots,
      custom calls) are counted in the compiled HLO of D = 1, B = 8. Every cell runs in this one
      process of 32 devices, which slows the cells with fewer devices (benchmarks/HISTORY.md, "CPU devices, in
      processes of their own"); compare device counts with ``bench_devices.py --processes``.

Why
    Issue #15 read the step's profile as "many small kernels". With the kernels' own cost and
    the kernel count, the share of the step that is launch overhead follows; the grid shows
    whether the runs per device that ``run_mc`` uses (8) leave cores idle.

How to run
    python benchmarks/probes/bench_kernel_overhead.py                      # chain + grid, ACKF
    python benchmarks/probes/bench_kernel_overhead.py --grid 32x8,16x16,2x64 --repeats 5
    JSON goes to benchmarks/results/bench_kernel_overhead.json unless --out is given.
"""

from __future__ import annotations

import argparse
import os
import re
import resource
import statistics
import sys
import time
from pathlib import Path

os.environ.setdefault("XLA_FLAGS", "--xla_force_host_platform_device_count=32")

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402

jax.config.update("jax_enable_x64", True)

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # benchmarks/: _ab, _machine
import _ab  # noqa: E402
from _machine import cpu_model, stamp, write_results  # noqa: E402

RESULTS = Path(__file__).resolve().parents[1] / "results" / "bench_kernel_overhead.json"
KERNEL_OPS = ("fusion", "conditional", "copy", "dot", "custom-call")


def _count_kernels(txt: str) -> int:
    return sum(txt.count(f" {op}(") for op in KERNEL_OPS)


def chain(mode: str, K: int, B: int, T: int = 2000):
    """Seconds per scan step and kernels in the compiled program of the K-link chain."""
    from jaxnav._staging import stage

    def link(x):
        y = 1.0 / (x + 1.5)
        return y * y + y

    def body(x, _):
        for _ in range(K):
            if mode == "stage":
                x = stage(link, x)
            elif mode == "reduce":
                x = link(x)
                x = x + jnp.sum(x) * 1e-9
            else:
                x = link(x)
        return x, None

    f = jax.jit(lambda x: jax.lax.scan(body, x, None, length=T)[0])
    x = jnp.ones(B)
    c = f.lower(x).compile()
    jax.block_until_ready(c(x))
    ts = []
    for _ in range(7):
        t0 = time.perf_counter()
        jax.block_until_ready(c(x))
        ts.append(time.perf_counter() - t0)
    return statistics.median(ts) / T, _count_kernels(c.as_text())


def _branches(line: str) -> list:
    """The branch computations' names of a conditional's HLO line."""
    return re.findall(r"%([\w.\-]+)", re.search(r"branch_computations=\{([^}]*)\}", line).group(1))


def _blocks(txt: str) -> dict:
    return {
        m.group(1): m.group(2)
        for m in re.finditer(r"^(?:ENTRY )?%(\S+) (?:\([^\n]*)?\{\n(.*?)\n\}", txt, re.S | re.M)
    }


def step_kernels(txt: str) -> dict:
    """Kernels of the step body: the body of the innermost scan over steps (the while loop with
    a known trip count of 50, one second at 50 Hz), each conditional counted with its larger
    branch (the stages' taken one; the update's, which runs at 1 Hz, is listed apart)."""
    blocks = _blocks(txt)
    body = next(
        m.group(1)
        for m in re.finditer(
            r"while\([^)]*\), condition=%[\w.\-]+, body=%([\w.\-]+)[^\n]*known_trip_count\":\{\"n\":\"50\"",
            txt,
        )
    )

    def count(name):
        """Kernels of computation ``name`` (each conditional with its larger branch) and the
        kernels of each of its conditionals' larger branches."""
        n, conds = 0, []
        for line in blocks[name].split("\n"):
            m = re.match(r"\s*(?:ROOT )?%\S+ = .*? ([a-z][\w-]*)\(", line)
            if not m or m.group(1) not in KERNEL_OPS:
                continue
            n += 1
            if m.group(1) == "conditional":
                conds.append(max(count(s)[0] for s in _branches(line)))
                n += conds[-1]
        return n, conds

    total, per_cond = count(body)
    largest = max(per_cond)
    return dict(
        kernels_with_every_branch=total,
        update_branch=largest,
        kernels_without_update=total - largest,
        conditionals=len(per_cond),
    )


def grid(name: str, cells, duration: float, repeats: int):
    from jaxnav.nav import _mc

    rows = []
    for D, B in cells:
        setup, devs, seeds, truth, params, n_steps = _ab.mc_inputs(D * B, duration, jax.devices()[:D])
        fn, _, _ = _mc._compiled.__wrapped__(name, setup, int(setup.imu_rate), devs)
        c = fn.lower(seeds, truth, params).compile()
        jax.block_until_ready(c(seeds, truth, params))
        ws, cs = [], []
        for _ in range(repeats):
            r0 = resource.getrusage(resource.RUSAGE_SELF)
            t0 = time.perf_counter()
            jax.block_until_ready(c(seeds, truth, params))
            t1 = time.perf_counter()
            r1 = resource.getrusage(resource.RUSAGE_SELF)
            ws.append(t1 - t0)
            cs.append(r1.ru_utime - r0.ru_utime + r1.ru_stime - r0.ru_stime)
        rs = D * B * n_steps
        row = dict(
            devices=D,
            runs_per_device=B,
            wall_us_per_run_step=1e6 * statistics.median(ws) / rs,
            wall_min_us_per_run_step=1e6 * min(ws) / rs,
            cpu_us_per_run_step=1e6 * statistics.median(cs) / rs,
            cores_in_use=statistics.median(cs) / statistics.median(ws),
            **stamp(),
        )
        print(
            f"  {name} D={D:2d} B={B:3d}: {row['wall_us_per_run_step']:6.2f} us/run-step (min "
            f"{row['wall_min_us_per_run_step']:.2f}), CPU {row['cpu_us_per_run_step']:6.2f} us/run-step, "
            f"cores in use {row['cores_in_use']:.2f}",
            flush=True,
        )
        rows.append(row)
        if D == 1 and B == 8:
            rows[-1]["step_kernels"] = step_kernels(c.as_text())
    return rows


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--filter", default="ackf")
    ap.add_argument("--grid", default="32x8,16x16,4x8,2x64,1x8")
    ap.add_argument("--duration", type=float, default=5.0)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--out", type=Path, default=RESULTS)
    args = ap.parse_args()
    out = dict(machine=cpu_model(), cores=os.cpu_count(), jax=jax.__version__, **stamp())
    out["chain"] = []
    for mode in ("fused", "stage", "reduce"):
        for B in (1, 8, 64):
            t10, n10 = chain(mode, 10, B)
            t50, n50 = chain(mode, 50, B)
            row = dict(
                mode=mode,
                B=B,
                kernels_k10=n10,
                kernels_k50=n50,
                us_per_step_k10=1e6 * t10,
                us_per_step_k50=1e6 * t50,
                ns_per_link=1e9 * (t50 - t10) / 40,
                ns_per_kernel=(1e9 * (t50 - t10) / (n50 - n10)) if n50 > n10 else None,
            )
            out["chain"].append(row)
            per_k = "" if row["ns_per_kernel"] is None else f", {row['ns_per_kernel']:.0f} ns per kernel"
            print(
                f"  chain {mode:6s} B={B:3d}: kernels {n10} -> {n50}, {row['ns_per_link']:.0f} ns per link"
                + per_k,
                flush=True,
            )
    cells = [tuple(int(v) for v in g.split("x")) for g in args.grid.split(",")]
    if (1, 8) not in cells:
        cells.append((1, 8))
    out["grid"] = grid(args.filter, cells, args.duration, args.repeats)
    sk = next(r["step_kernels"] for r in out["grid"] if r["devices"] == 1 and r["runs_per_device"] == 8)
    print(
        f"  {args.filter} step body: {sk['kernels_without_update']} kernels without the update "
        f"({sk['conditionals']} conditionals; the update's branch {sk['update_branch']})"
    )
    write_results(args.out, out)


if __name__ == "__main__":
    main()
