"""Gradient of the negative log-likelihood with and without the per-step rematerialisation of
``filter_scan`` (``jaxnav.filters._scan._REMAT_STEPS``), against kalman-py, in one process.

``jax.grad`` (or ``jax.value_and_grad``) with respect to the noise scale ``s`` (``Q = s Q_0``)
on the problems of ``benchmarks/bench_peers.py``, for ``run_filter`` (``jaxnav``) and
``jaxnav.learn.negative_log_likelihood`` (``learn``, 200-step checkpointed chunks), each with
the step rematerialised (``remat``, the default) and storing the step's residuals (``store``);
minimum and median of alternating calls, and kalman-py's time over each (> 1: jaxnav faster).

    PYTHONPATH=. python benchmarks/probes/bench_grad_remat.py --T 1000
    PYTHONPATH=. python benchmarks/probes/bench_grad_remat.py --T 1000 --batch 64   # vmapped
    PYTHONPATH=. python benchmarks/probes/bench_grad_remat.py --cases linear:KF --vag
"""

import argparse
import sys
from pathlib import Path
from unittest import mock

import jax
import jax.numpy as jnp

sys.path.append(str(Path(__file__).resolve().parents[1]))  # bench_peers, after PYTHONPATH
import bench_peers as bp  # noqa: E402

import jaxnav  # noqa: E402
from jaxnav.filters import _scan  # noqa: E402

CASES = ["pendulum:EKF", "pendulum:UKF", "rangebearing:EKF", "rangebearing:UKF", "linear:KF"]


def _traced_with(flag, fn):
    """``fn`` traced with ``_REMAT_STEPS = flag`` (the flag is read when tracing)."""

    def g(*a):
        with mock.patch.object(_scan, "_REMAT_STEPS", flag):
            return fn(*a)

    return g


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--cases", nargs="+", default=CASES, help="problem:filter")
    ap.add_argument("--T", type=int, default=1000)
    ap.add_argument("--batch", type=int, default=0, help="vmapped runs (0: single run)")
    ap.add_argument("--rounds", type=int, default=9)
    ap.add_argument("--vag", action="store_true", help="value_and_grad instead of grad")
    ap.add_argument("--no-learn", dest="learn", action="store_false")
    args = ap.parse_args()
    print("jaxnav from", jaxnav.__file__, flush=True)
    d = jax.value_and_grad if args.vag else jax.grad
    for case in args.cases:
        pname, kind = case.split(":")
        pb = bp.make_problem(pname, args.T, max(args.batch, 1))
        zs = jnp.asarray(pb["zs"][0] if args.batch == 0 else pb["zs"][: args.batch])
        libs = {"jaxnav": bp.jaxnav_fns(pb, kind, "jaxnav")["nll"]}
        if args.learn:
            libs["learn"] = bp.jaxnav_fns(pb, kind, "jaxnav-learn")["nll"]
        fns = {}
        for lib, nll in libs.items():
            for name, flag in (("remat", True), ("store", False)):
                fns[f"{lib} {name}"] = _traced_with(flag, d(nll))
        fns["kalman-py"] = d(bp.kpy_fns(pb, kind)["nll"])
        if pname == "linear":
            try:
                fns["dynamax"] = d(bp.dynamax_fns(pb, kind)["nll"])
            except ImportError:
                pass
        if args.batch:
            fns = {k: jax.vmap(v, in_axes=(None, 0)) for k, v in fns.items()}
        res = bp._timed_set(fns, (jnp.asarray(1.0), zs), args.rounds)
        k = res["kalman-py"]
        mode = "single" if args.batch == 0 else f"vmap {args.batch}"
        for n, r in res.items():
            print(
                f"{pname} {kind} T={args.T} {mode} {'vag' if args.vag else 'grad'} {n:14s} "
                f"min {1e3 * r['min_s']:8.2f} med {1e3 * r['median_s']:8.2f} ms "
                f"compile {r['compile_s']:5.2f} s  kpy/this min {k['min_s'] / r['min_s']:.2f} "
                f"med {k['median_s'] / r['median_s']:.2f}",
                flush=True,
            )


if __name__ == "__main__":
    main()
