"""The per-point INS propagation in float32 against float64 (A/B): speed and accuracy.

The issue (#15) lists float32 for the per-point propagation as a lever, to keep only if the
study's metrics agree with float64. This measures, before any such code is written, what it
could give at most and what it would cost in accuracy.

What is measured
    ``InsProcess.points`` (Eq. 5 at the ACKF's 78 points: the engine's per-point strapdown, on
    rows, with the stages) for ``--chunk`` runs, as the engine calls it (``vmap`` over the runs,
    each device its shard by ``shard_map``), inside a ``lax.scan`` of ``--steps`` IMU steps,
    once on float64 inputs and once on the same inputs cast to float32; the two are timed
    interleaved call by call over ``--repeats`` calls (medians, us per run-step). In the same
    process, interleaved with them, the engine's whole ACKF chunk function
    (``jaxnav.nav._mc._compiled``) is timed on the same devices, so that the strapdown's share
    of a run-step, and so the largest saving float32 propagation could bring, can be read off.
    Accuracy: the float32 points after ``--steps`` steps against the float64 ones, in metres
    (north, east, down), m/s and rad (the attitude difference); the float32 spacing of the
    latitude itself (``eps * |lat|`` times the meridian radius) is recorded as the position
    resolution float32 can hold at all.

The points are the ACKF's sigma points (Eq. 15 on the augmented state ``[x; w]``) about the
circle's true state at the start with the study's P0 and Q.

How to run
    python benchmarks/probes/bench_float32.py                 # 32 runs, 50 steps, 4 CPU devices
    JSON goes to benchmarks/results/bench_float32.json unless --out is given.
"""

from __future__ import annotations

import sys as _sys
from pathlib import Path as _Path

_sys.path.insert(0, str(_Path(__file__).resolve().parents[1]))  # benchmarks/: _ab.py, _machine.py

import argparse
import statistics
import time
from pathlib import Path

import jax

RESULTS = Path(__file__).resolve().parents[1] / "results" / "bench_float32.json"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--chunk", type=int, default=32, help="runs per call")
    ap.add_argument("--steps", type=int, default=50, help="IMU steps per call (50 = 1 s)")
    ap.add_argument("--devices", type=int, default=4, help="forced CPU devices (the chunk function)")
    ap.add_argument("--duration", type=float, default=20.0, help="seconds of the circle per run (chunk)")
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--out", type=Path, default=RESULTS)
    args = ap.parse_args()
    jax.config.update("jax_num_cpu_devices", args.devices)
    import jax.numpy as jnp
    import numpy as np
    from _machine import cpu_model, load_average, stamp, write_results
    from jax.sharding import Mesh, NamedSharding, PartitionSpec

    import jaxnav  # noqa: F401  (float64)
    from jaxnav import ins
    from jaxnav.nav import StudySetup, _mc

    setup = StudySetup(duration=args.duration, burn_in=0.0)
    prob = _mc._problem(setup)
    truth, k0 = prob.truth, prob.k0
    devs = tuple(jax.devices())
    print(f"{cpu_model()}, {len(devs)} CPU device(s); load average {load_average()}", flush=True)

    # The ACKF's points (Eq. 15, n = 21 + 18): the mean and +-sqrt(n) columns of chol(blkdiag(P0, Q)).
    x0, P0, Q = jnp.asarray(prob.x0), jnp.asarray(prob.P0), jnp.asarray(prob.model.Q)
    n_x, n_w = P0.shape[0], Q.shape[0]
    n = n_x + n_w
    L = jnp.sqrt(n) * jnp.linalg.cholesky(jax.scipy.linalg.block_diag(P0, Q))
    dZ = jnp.concatenate([L.T, -L.T])  # (2n, n)
    X = ins.InsSpace().retract_points(x0, dZ[:, :n_x])  # (2n, 22)
    W = dZ[:, n_x:]  # (2n, 18)
    rng = np.random.default_rng(0)
    # the runs: the same state points, noise points of slightly different spread
    Xs = jnp.stack([X] * args.chunk)
    Ws = jnp.stack([W * (1.0 + 0.01 * r) for r in rng.standard_normal(args.chunk)])
    u = ins.imu_samples(truth.dtheta[k0:], truth.dvel[k0:], jnp.diff(truth.t[k0:]))
    u = jax.tree_util.tree_map(lambda a: a[: args.steps], u)
    proc = prob.model.f

    def run(proc, Xs, Ws, u):
        def body(Xs, uk):
            return jax.vmap(lambda X, W: proc.points(X, W, uk))(Xs, Ws), None

        return jax.lax.scan(body, Xs, u)[0]

    # on the devices as the engine runs its chunk: each device its shard of the runs (shard_map)
    mesh = Mesh(np.array(devs), ("runs",))
    runs, rep = PartitionSpec("runs"), PartitionSpec()
    sharded = jax.jit(
        jax.shard_map(run, mesh=mesh, in_specs=(rep, runs, runs, rep), out_specs=runs, check_vma=False)
    )
    cast = lambda tree, dt: jax.tree_util.tree_map(lambda a: jnp.asarray(a, dt), tree)  # noqa: E731
    put = (
        lambda tree: (
            jax.device_put(tree[0], NamedSharding(mesh, rep)),  # noqa: E731
            *(jax.device_put(a, NamedSharding(mesh, runs)) for a in tree[1:3]),
            jax.device_put(tree[3], NamedSharding(mesh, rep)),
        )
    )
    inputs = {"float64": put((proc, Xs, Ws, u)), "float32": put(cast((proc, Xs, Ws, u), jnp.float32))}
    comp = {}
    for name, inp in inputs.items():
        t0 = time.perf_counter()
        comp[name] = sharded.lower(*inp).compile()
        print(f"  {name}: compiled in {time.perf_counter() - t0:.1f} s", flush=True)
    raw = {k: jax.block_until_ready(c(*inputs[k])) for k, c in comp.items()}
    assert raw["float32"].dtype == jnp.float32  # nothing promoted the float32 path to float64
    outs = {k: np.asarray(v, np.float64) for k, v in raw.items()}

    # the engine's whole ACKF chunk function, for the strapdown's share of a run-step
    seeds = jax.device_put(jnp.arange(args.chunk, dtype=jnp.int64), NamedSharding(mesh, runs))
    truth_r = jax.device_put(prob.truth, NamedSharding(mesh, rep))
    params = jax.device_put(_mc.params_array(setup), NamedSharding(mesh, rep))
    chunk_fn = _mc._compiled("ackf", setup, int(setup.imu_rate), devs)[0]
    chunk_steps = int(prob.truth.t.shape[0]) - 1 - k0
    jax.block_until_ready(chunk_fn(seeds, truth_r, params))

    times = {k: [] for k in (*comp, "ackf_chunk")}
    for _ in range(args.repeats):
        for k, c in comp.items():
            t0 = time.perf_counter()
            jax.block_until_ready(c(*inputs[k]))
            times[k].append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        jax.block_until_ready(chunk_fn(seeds, truth_r, params))
        times["ackf_chunk"].append(time.perf_counter() - t0)
    per = {k: 1e6 * statistics.median(times[k]) / (args.chunk * args.steps) for k in comp}
    per["ackf_chunk"] = 1e6 * statistics.median(times["ackf_chunk"]) / (args.chunk * chunk_steps)
    share = per["float64"] / per["ackf_chunk"]
    saving = (per["float64"] - per["float32"]) / per["ackf_chunk"]

    # accuracy after args.steps steps, float32 against float64
    S = ins.STATE
    a64, a32 = outs["float64"], outs["float32"]
    rm, rn = (float(r) for r in ins.radii(float(x0[0])))
    dpos = a32[..., S.pos] - a64[..., S.pos]
    dpos_m = np.stack(
        [
            dpos[..., 0] * (rm + float(x0[2])),
            dpos[..., 1] * (rn + float(x0[2])) * np.cos(float(x0[0])),
            -dpos[..., 2],
        ],
        -1,
    )
    dvel = a32[..., S.vel] - a64[..., S.vel]
    q32 = a32[..., S.quat] / np.linalg.norm(a32[..., S.quat], axis=-1, keepdims=True)
    dot = np.abs(np.sum(q32 * a64[..., S.quat], axis=-1)).clip(max=1.0)
    datt = 2.0 * np.arccos(dot)
    lat_res = float(np.spacing(np.float32(x0[0]))) * (rm + float(x0[2]))
    acc = dict(
        max_pos_error_m=float(np.max(np.abs(dpos_m))),
        rms_pos_error_m=float(np.sqrt(np.mean(dpos_m**2))),
        max_vel_error_mps=float(np.max(np.abs(dvel))),
        max_att_error_rad=float(np.max(datt)),
        float32_latitude_spacing_m=lat_res,
        rtk_sigma_m=[0.05, 0.05, 0.10],
    )
    rows = dict(
        us_per_run_step=per,
        ratio_float64_over_float32=per["float64"] / per["float32"],
        strapdown_share_of_ackf_step=share,
        largest_saving_of_ackf_step=saving,
        accuracy_after_steps=acc,
        n=args.repeats,
    )
    print(
        f"  per run-step (medians of {args.repeats}): strapdown float64 {per['float64']:.2f} us, "
        f"float32 {per['float32']:.2f} us (x{per['float64'] / per['float32']:.2f}); ACKF chunk "
        f"{per['ackf_chunk']:.2f} us: the strapdown is {100 * share:.0f}% of it, float32 would save at "
        f"most {100 * saving:.0f}%",
        flush=True,
    )
    print(
        f"  float32 after {args.steps} steps: position error up to {acc['max_pos_error_m']:.3f} m "
        f"(rms {acc['rms_pos_error_m']:.3f}), velocity {acc['max_vel_error_mps']:.1e} m/s, attitude "
        f"{acc['max_att_error_rad']:.1e} rad; float32 latitude spacing {lat_res:.2f} m",
        flush=True,
    )
    settings = vars(args) | {"out": str(args.out)}
    write_results(
        args.out,
        dict(
            benchmark="bench_float32",
            **stamp(),
            machine=cpu_model(),
            settings=settings,
            devices=[str(d) for d in devs],
            chunk_steps_per_run=chunk_steps,
            **rows,
        ),
    )


if __name__ == "__main__":
    main()
