"""The INS learning loss's forward pass alone: this checkout, this checkout without the per-step
rematerialisation (``jaxnav.filters._scan._REMAT_STEPS`` off when traced), and an earlier
commit, in one process.

``benchmarks/bench_grad_vs_commit.py`` times the forward loss between value-and-gradient calls of
several seconds, which disturb it; this probe calls only the forward programs, alternating,
median and minimum. Same problem as that script (the simulated inclined circle, 50 Hz IMU, 1 Hz
RTK fixes, the 22-state model).

    python benchmarks/probes/bench_learn_forward_vs_commit.py --base b9ebb69 --duration 400
"""

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path
from unittest import mock

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import bench_grad_vs_commit as gvc  # noqa: E402  (its loss and its base extraction)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--base", required=True, help="the commit to compare with")
    ap.add_argument("--filter", default="ackf", help="a make_filter name")
    ap.add_argument("--duration", type=float, default=400.0, help="seconds of the run (50 Hz steps)")
    ap.add_argument("--repeats", type=int, default=9)
    args = ap.parse_args()

    import equinox as eqx
    import jax

    tmp = tempfile.TemporaryDirectory()
    gvc._extract_base(args.base, Path(tmp.name))
    sys.path.insert(0, tmp.name)
    import jaxnav  # noqa: F401  (float64)
    from jaxnav.filters import _scan

    def program(pkg):
        loss, args_, _ = gvc.learning_loss(pkg, args.filter, args.duration)
        return eqx.filter_jit(loss).lower(*args_).compile(), args_

    progs = {"this": program("jaxnav")}
    with mock.patch.object(_scan, "_REMAT_STEPS", False):
        progs["this, residuals stored"] = program("jaxnav")
    progs[args.base] = program("jaxnav_base")
    times = {k: [] for k in progs}
    for f, a in progs.values():  # warm-up
        jax.block_until_ready(f(*a))
    for r in range(args.repeats):
        for k in list(progs) if r % 2 == 0 else list(reversed(progs)):
            f, a = progs[k]
            t0 = time.perf_counter()
            jax.block_until_ready(f(*a))
            times[k].append(time.perf_counter() - t0)
    print(f"{args.filter}, {args.duration:g} s, forward loss, {args.repeats} alternating calls:")
    for k, v in times.items():
        print(f"  {k:24s} median {statistics.median(v):.3f} s  min {min(v):.3f} s")


if __name__ == "__main__":
    main()
