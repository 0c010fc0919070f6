"""Where the time of one Monte-Carlo step goes: a JAX profiler trace of ``run_mc``'s compiled
chunk function, its kernels grouped by the filter's named scopes.

What is measured
    ``run_mc``'s function (``jaxnav.nav._mc._compiled``) for ``--filter`` on a short circle
    (``--duration`` s) with ``--chunk`` runs on ``--devices`` CPU devices, called ``--calls``
    times under ``jax.profiler.trace``. From the Perfetto trace, every XLA kernel's time is
    attributed to the first of the filter's scopes (points, process, mean, difference,
    covariance, observe, correct) found in the metadata of the operations it fuses, or to its
    own name (dots and LAPACK calls without a scope); loop and conditional thunks, which contain
    their bodies' kernels, are not counted. Printed: microseconds per run-step per
    group and kernel launches per step, then the largest kernels. Kernel times are summed over
    XLA's threads, so they can exceed the wall time. Profiling adds overhead: compare groups
    within one run, not with the timings of ``bench_mc.py``.

How to run
    python benchmarks/probes/profile_mc_step.py                       # ACKF, 8 runs, 1 device
    python benchmarks/probes/profile_mc_step.py --chunk 32 --filter ekf
"""

from __future__ import annotations

import sys as _sys
from pathlib import Path as _Path

_sys.path.insert(0, str(_Path(__file__).resolve().parents[1]))  # benchmarks/: _ab.py, _machine.py

import argparse
import collections
import glob
import gzip
import json
import re
import tempfile

import jax

SCOPES = ("points", "process", "mean", "difference", "covariance", "observe", "correct")

# Control-flow thunks (``cond.3``, ``cond.3.clone.2``, ``conditional.146`` (the stages of
# jaxnav._staging), ``while.12``): their time is their bodies'.
_CONTROL = re.compile(r"(while|cond|conditional|call)(\.\d+)*(\.clone(\.\d+)*)?$")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--filter", default="ackf")
    ap.add_argument("--chunk", type=int, default=8)
    ap.add_argument("--devices", type=int, default=1)
    ap.add_argument("--duration", type=float, default=4.0)
    ap.add_argument("--calls", type=int, default=3)
    ap.add_argument("--top", type=int, default=15)
    args = ap.parse_args()
    jax.config.update("jax_num_cpu_devices", args.devices)
    import jax.numpy as jnp
    import numpy as np
    from jax.sharding import Mesh, NamedSharding, PartitionSpec

    import jaxnav  # noqa: F401
    from jaxnav.nav import StudySetup, _mc

    setup = StudySetup(duration=args.duration, burn_in=0.0)
    devs = jax.devices()
    prob = _mc._problem(setup)
    fn, _, _ = _mc._compiled(args.filter, setup, int(setup.imu_rate), tuple(devs))
    mesh = Mesh(np.array(devs), ("runs",))
    runs = NamedSharding(mesh, PartitionSpec("runs"))
    seeds = jax.device_put(jnp.arange(args.chunk, dtype=jnp.int64), runs)
    truth = jax.device_put(prob.truth, NamedSharding(mesh, PartitionSpec()))
    params = jax.device_put(_mc.params_array(setup), NamedSharding(mesh, PartitionSpec()))
    comp = fn.lower(seeds, truth, params).compile()
    jax.block_until_ready(comp(seeds, truth, params))
    n_steps = int(prob.truth.t.shape[0]) - 1 - prob.k0
    with tempfile.TemporaryDirectory() as tmp:
        with jax.profiler.trace(tmp, create_perfetto_trace=True):
            for _ in range(args.calls):
                jax.block_until_ready(comp(seeds, truth, params))
        trace = json.load(gzip.open(glob.glob(f"{tmp}/**/perfetto_trace.json.gz", recursive=True)[0]))
    events = trace["traceEvents"] if isinstance(trace, dict) else trace
    time_us, count = collections.Counter(), collections.Counter()
    for e in events:
        name = e.get("name", "")
        if (
            e.get("ph") == "X"
            and not name.startswith(("$", "end: "))
            and "Execute" not in name
            and "PjitFunction" not in name
            and "ThreadPool" not in name
            and "Threadpool" not in name
            and name != "ParseArguments"
            and not _CONTROL.match(name)
        ):
            # (while/cond/call thunks, and their clones, contain the kernels of their bodies:
            # not counted twice)
            time_us[name] += e.get("dur", 0)
            count[name] += 1
    # Kernel (fusion) name -> the scopes of the operations it contains.
    text = comp.as_text()
    inside, calls, current = collections.defaultdict(collections.Counter), {}, None
    for line in text.splitlines():
        if line and not line.startswith(" ") and "{" in line:
            current = line.split()[0].lstrip("%")
        m = re.search(r'op_name="([^"]+)"', line)
        if m and current:
            inside[current][m.group(1)] += 1
        c = re.match(r"\s*(?:ROOT )?%?([\w.\-]+) = .*?calls=%?([\w.\-]+)", line)
        if c:
            calls[c.group(1)] = c.group(2)
        d = re.match(r"\s*(?:ROOT )?%?([\w.\-]+) = .*metadata=\{op_name=\"([^\"]+)\"", line)
        if d:
            inside[d.group(1)][d.group(2)] += 1

    def group(kernel):
        scopes = collections.Counter()
        for op, n in inside.get(calls.get(kernel, kernel), {}).items():
            hit = [p for p in re.split(r"[/()]", op) if p in SCOPES]
            scopes[hit[0] if hit else "(no filter scope)"] += n
        named = [s for s in scopes if s != "(no filter scope)"]
        return max(named, key=scopes.get) if named else re.sub(r"\.\d+$", "", kernel)

    run_steps = args.calls * args.chunk * n_steps
    groups, launches = collections.Counter(), collections.Counter()
    for k, v in time_us.items():
        groups[group(k)] += v
        launches[group(k)] += count[k]
    print(
        f"{args.filter}, {args.chunk} runs on {len(devs)} device(s), {n_steps} steps: kernel time "
        f"{sum(time_us.values()) / run_steps:.1f} us per run-step, "
        f"{sum(count.values()) / args.calls / n_steps:.0f} kernel launches per step"
    )
    for g, v in groups.most_common(args.top):
        per_step = launches[g] / args.calls / n_steps
        print(f"{v / run_steps:8.2f} us/run-step  {per_step:6.1f} launches/step  {g}")
    print("largest kernels:")
    for k, v in time_us.most_common(args.top):
        print(f"{v / run_steps:8.2f} us/run-step  {k}  [{group(k)}]")


if __name__ == "__main__":
    main()
