"""The paper's circle study (Sec. 4, Table 1) with the filter in float32: covariance-form ACKF
against the square-root ACKF (jaxnav/filters/_sqrt.py), float64 ACKF as the reference.

What is measured
    The Monte-Carlo study of ``jaxnav.nav.run_mc`` (inclined circle, ADIS16405, 50 Hz IMU,
    1 Hz RTK, P0 1 m / 0.5 m/s / 15 deg, ``--runs`` seeds): the IMU errors and fixes of every
    run are simulated once in float64 (``jaxnav.nav._mc._run_fn``'s simulation, the same
    draws per seed); then each filter runs on the same inputs, in float64 and with the inputs,
    the model's arrays, ``x0`` and ``P0`` cast to float32 inside ``jax.enable_x64(False)`` (the
    whole filter, the INS model's mechanisation included, in float32). The estimates are
    scored in float64 against the float64 truth, exactly as ``run_mc`` scores them (RMSE
    after the burn-in, time-averaged error norms, NEES of the 9 navigation states at 1 s
    records, NIS of the fixes, health), and summarised by ``jaxnav.nav.summarise_mc``:
    Monte-Carlo mean and its 95% interval over the runs. Per filter also: unhealthy runs and
    the first unhealthy time, the smallest eigenvalue of the kept navigation covariance
    relative to its largest (positive definiteness), and non-finite values.

    ``--variant`` (:data:`VARIANTS`): ``paper`` is the study as ``run_mc`` runs it; ``equator``
    moves the circle to where float32 can hold the position (latitude and longitude are
    radians in the INS state: at the paper's 112.9 E one float32 step of longitude is 0.67 m on
    the ground, against 5 cm fixes); ``equator-tight`` has the fixes and R ten times more
    precise there; ``equator-prior`` adds a prior of 100 m and 5 m/s to those fixes, the case
    where the covariance form's ``P - K S K^T`` cancels in float32. ``paper-origin`` is
    ``paper`` with the INS state's position held as offsets from the start position
    (``jaxnav.ins.ins_model(origin=...)``; docs/design.md, "Position origin (float32)"): the
    float64 ACKF with absolute positions stays the reference, and both forms run in float64
    and float32 with the origin, their estimates converted back to absolute positions in
    float64 (``jaxnav.ins.from_origin``) before scoring; ``paper-origin-prior`` is that with
    ``equator-prior``'s fixes and prior, at the paper's location.

    Speed: the jitted, vmapped filter over one chunk of runs (the simulation excluded), float32
    against float64, for both forms, interleaved call by call in this process (``--rounds``
    rounds, medians); ``ratio`` is float64 time / float32 time (> 1: float32 is faster).

How to run
    python benchmarks/study_float32.py --runs 16 --chunk 8 --rounds 3 \
        --variant equator --variant paper --variant equator-tight      # about 25 min, loaded
    python benchmarks/study_float32.py --runs 8 --duration 100 --rounds 0 \
        --variant equator-prior --merge                                # about 5 min
    python benchmarks/study_float32.py --runs 16 --chunk 8 --rounds 3 \
        --variant paper-origin --merge
    python benchmarks/study_float32.py --runs 8 --duration 100 --rounds 0 \
        --variant paper-origin-prior --merge
    The first variant is also timed. ``--merge`` adds variants to the result file (each
    records its own runs, date and load), e.g. to run them in separate processes.
    JSON (machine, date, load average, the figures) goes to
    benchmarks/results/study_float32.json (``--out``).
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
from _machine import cpu_model, load_average, stamp, write_results  # benchmarks/_machine.py

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import jaxnav  # noqa: E402, F401  (enables float64)
from jaxnav import ins  # noqa: E402
from jaxnav._units import DEG  # noqa: E402
from jaxnav.filters import Save, filter_scan, make_filter  # noqa: E402
from jaxnav.ins import STATE, TANGENT, RtkObservation, imu_samples  # noqa: E402
from jaxnav.nav import StudySetup, summarise_mc  # noqa: E402
from jaxnav.nav import _mc as M  # noqa: E402
from jaxnav.nav._problem import limit_attitude_spread_traced  # noqa: E402
from jaxnav.nav._study import point_arrays, setup_structure, study_truth  # noqa: E402

RESULTS = ROOT / "benchmarks" / "results" / "study_float32.json"
#: (label, registry name, dtype): the float64 reference first.
CASES = (
    ("ackf_float64", "ackf", "float64"),
    ("srackf_float64", "srackf", "float64"),
    ("ackf_float32", "ackf", "float32"),
    ("srackf_float32", "srackf", "float32"),
)
#: The cases of the variants with a position origin: the absolute float64 ACKF as the
#: reference, then both forms with the origin (label suffix ``_origin``) in both precisions.
ORIGIN_CASES = (
    ("ackf_float64", "ackf", "float64"),
    ("ackf_float64_origin", "ackf", "float64"),
    ("srackf_float64_origin", "srackf", "float64"),
    ("ackf_float32_origin", "ackf", "float32"),
    ("srackf_float32_origin", "srackf", "float32"),
)
#: name -> (StudySetup fields, InclinedCircle fields). ``paper``: Sec. 4 as run_mc runs it (the
#: circle at 28.2 N, 112.9 E). ``equator``: the same circle moved to 0.05 N, 0.05 E, where float32
#: resolves latitude and longitude in radians to 0.7 mm on the ground (at 112.9 E: 0.67 m), so
#: that what is left is the filter's own arithmetic; ``equator-tight``: there, with the fixes and
#: R ten times more precise (5 mm horizontal); ``equator-prior``: there, 5 mm fixes against a
#: prior of 100 m and 5 m/s (the first fix shrinks the position variance by 4e8, beyond float32's
#: 1 / eps = 8e6: the covariance form's ``P - K S K^T`` cancels). The ``-origin`` variants
#: (names in :data:`WITH_ORIGIN`) run :data:`ORIGIN_CASES`, the model's position origin at the
#: start position.
VARIANTS = {
    "paper": ({}, {}),
    "equator": ({}, {"origin": (0.05 * DEG, 0.05 * DEG, 100.0)}),
    "equator-tight": ({"rtk_scale": 0.1}, {"origin": (0.05 * DEG, 0.05 * DEG, 100.0)}),
    "equator-prior": (
        {"rtk_scale": 0.1, "pos_std": 100.0, "vel_std": 5.0},
        {"origin": (0.05 * DEG, 0.05 * DEG, 100.0)},
    ),
    "paper-origin": ({}, {}),
    "paper-origin-prior": ({"rtk_scale": 0.1, "pos_std": 100.0, "vel_std": 5.0}, {}),
}
WITH_ORIGIN = ("paper-origin", "paper-origin-prior")


def _fixes(setup: StudySetup, truth, k0: int):
    """Fix sample indices and rows, as ``jaxnav.nav._mc._compiled`` derives them."""
    n_total = int(truth.t.shape[0]) - 1
    step = int(round(setup.imu_rate / setup.gnss_rate))
    all_fix = np.arange(step, n_total + 1, step)
    seen = ins.scenario(setup.scenario).gnss_visible(np.asarray(truth.t)[all_fix])
    sel = (all_fix > k0) & seen
    return all_fix[sel].astype(np.int32), np.nonzero(sel)[0].astype(np.int32)


def simulate(setup: StudySetup, seeds: np.ndarray, traj_kw: dict):
    """float64 inputs of every run (``run_mc``'s simulation): ``(us, zs, has_z)`` stacked;
    ``traj_kw`` moves the circle (:data:`VARIANTS`)."""
    struct = setup_structure(setup)
    traj = ins.scenario(setup.scenario, **traj_kw)
    if traj_kw:
        duration = setup.duration or traj.duration
        truth, k0 = study_truth(struct, ins.simulate_truth(traj, setup.imu_rate, duration=duration))
    else:
        truth, k0 = M._truth(struct)
    n_steps = int(truth.t.shape[0]) - 1 - k0
    fix_idx, fix_rows = _fixes(setup, truth, k0)
    params = M.params_array(setup)

    @jax.jit
    def sim(seed):
        a = point_arrays(setup, params, truth, k0)
        obs = RtkObservation(lever_arm=jnp.zeros(3), ref=truth.pos[k0])
        ds = ins.simulate_dataset(
            jax.random.key(seed),
            traj,
            a.spec,
            imu_rate=setup.imu_rate,
            gnss_rate=setup.gnss_rate,
            lever_arm=a.lever_arm,
            rtk_std=a.rtk_std,
            truth=truth,
        )
        dt = jnp.diff(truth.t)[k0:]
        us = imu_samples(ds.imu.dtheta[k0:], ds.imu.dvel[k0:], dt)
        zs = jnp.zeros((n_steps, 3)).at[fix_idx - 1 - k0].set(jax.vmap(obs.chart)(ds.rtk.pos[fix_rows]))
        has_z = jnp.zeros(n_steps, dtype=bool).at[fix_idx - 1 - k0].set(True)
        return us, zs, has_z

    runs = [jax.tree_util.tree_map(np.asarray, sim(int(s))) for s in seeds]
    return jax.tree_util.tree_map(lambda *a: np.stack(a), *runs), truth, k0, n_steps


def _cast(tree, dtype):
    """Every floating leaf of ``tree`` (NumPy or JAX) as ``dtype``; other leaves unchanged."""

    def one(a):
        if isinstance(a, (np.ndarray, jax.Array)) and jnp.issubdtype(a.dtype, jnp.floating):
            return jnp.asarray(np.asarray(a), dtype)
        return a

    return jax.tree_util.tree_map(one, tree)


def filter_fn(name: str, setup: StudySetup, truth, k0: int, block: int):
    """The jitted, vmapped filter of ``name`` over a chunk of runs: ``(model, x0, P0, us, zs,
    has_z) -> (means (T, 22), nav covariances every ``block`` steps, NIS, health per step)``,
    in whatever precision its inputs have (call it inside ``jax.enable_x64(False)`` with
    float32 inputs for float32)."""
    filt = make_filter(name)
    D = TANGENT

    def keep(out, aux):
        return out.mean, out.nis[0], out.health, out.cov[D.nav, D.nav]

    def both(model, x0, P0, us, zs, has_z):
        P0 = limit_attitude_spread_traced(filt, P0)  # sigma points inside the attitude chart
        res = filter_scan(filt, model, x0, P0, zs, us, has_z, save=Save(fn=keep, every=1))
        mean, nis, health, cov = res.saved
        return mean, nis, health, cov[block - 1 :: block]

    return jax.jit(jax.vmap(both, in_axes=(None, None, None, 0, 0, 0)))


def score(setup: StudySetup, truth, k0: int, n_steps: int, block: int, mean, nis, health, cov, has_z):
    """``run_mc``'s metrics of one filter from its outputs, in float64 (``McRuns``), plus the
    health and positive-definiteness figures."""
    space = ins.InsSpace()
    D = TANGENT
    tn = np.concatenate([truth.pos, truth.vel, truth.quat], axis=1)[k0 + 1 :]
    t_rel = np.asarray(truth.t[k0 + 1 :] - truth.t[k0])
    mean = np.asarray(mean, np.float64)

    @jax.jit
    @jax.vmap
    def errs(m):
        x_true = jnp.concatenate([jnp.asarray(tn), m[:, STATE.sensor]], axis=1)
        return jax.vmap(lambda a, b: space.difference(a, b)[D.nav])(m, x_true)

    e = np.asarray(errs(jnp.asarray(np.nan_to_num(mean))))  # (N, T, 9)
    finite = np.all(np.isfinite(mean), axis=(1, 2))
    after = t_rel >= setup.burn_in
    unhealthy = np.asarray(health) != 0  # (N, T)
    healthy = ~unhealthy.any(axis=1) & finite
    sq = np.sum(np.where(after[None, :, None], e**2, 0.0), axis=1)
    norms = np.stack([np.linalg.norm(e[..., g], axis=2) for g in (D.pos, D.vel, D.att)], axis=2)
    ab = np.sum(np.where(after[None, :, None], norms, 0.0), axis=1)
    rec = np.arange(block - 1, n_steps, block)
    cov = np.asarray(cov, np.float64)  # (N, R, 9, 9)
    er = e[:, rec]
    with np.errstate(invalid="ignore"):
        sig = np.sqrt(np.clip(np.diagonal(cov, axis1=2, axis2=3), 0, None))
        nees = np.full(er.shape[:2], np.nan)
        ev_ratio = np.full(er.shape[:2], np.nan)
        for i in range(er.shape[0]):
            for j in range(er.shape[1]):
                P = 0.5 * (cov[i, j] + cov[i, j].T)
                if np.all(np.isfinite(P)):
                    w = np.linalg.eigvalsh(P)
                    ev_ratio[i, j] = w[0] / w[-1]
                    try:
                        r = np.linalg.solve(np.linalg.cholesky(P), er[i, j])
                        nees[i, j] = r @ r
                    except np.linalg.LinAlgError:  # not positive definite: no NEES
                        pass
    has_z = np.asarray(has_z)
    nis = np.asarray(nis, np.float64)
    runs = M.McRuns(
        sq_err_sum=sq,
        abs_err_sum=ab,
        n_after=np.full(len(mean), int(after.sum()), np.int32),
        nis_sum=np.sum(np.where(has_z, nis, 0.0), axis=1),
        n_updates=int(has_z[0].sum()),
        healthy=healthy,
        err=er,
        sigma=sig,
        nees=nees,
    )
    first_bad = [float(t_rel[np.argmax(u)]) if u.any() else None for u in unhealthy]
    extra = dict(
        unhealthy_runs=int((~healthy).sum()),
        nonfinite_runs=int((~finite).sum()),
        first_unhealthy_s=min((t for t in first_bad if t is not None), default=None),
        unhealthy_steps_fraction=float(unhealthy.mean()),
        min_eig_ratio_nav_cov=float(np.nanmin(ev_ratio)) if np.isfinite(ev_ratio).any() else None,
        records_not_pd=int(np.sum(~(ev_ratio > 0))),
    )
    return runs, extra


def _spacing_m(pos) -> dict:
    """The float32 spacing of latitude and longitude [rad] at ``pos``, as metres on the ground
    (WGS-84 radii): the finest position step a float32 INS state can hold there."""
    lat = float(pos[0])
    a, e2 = 6378137.0, 6.69437999014e-3
    rn = a / np.sqrt(1 - e2 * np.sin(lat) ** 2)
    rm = rn * (1 - e2) / (1 - e2 * np.sin(lat) ** 2)
    return dict(
        north=float(np.spacing(np.float32(pos[0])) * rm),
        east=float(np.spacing(np.float32(pos[1])) * rn * np.cos(lat)),
    )


def study(
    setup: StudySetup, traj_kw: dict, seeds: np.ndarray, chunk: int, rounds: int, timing: bool, cases=CASES
) -> dict:
    """One variant: every case of ``cases`` (the first is the reference, ``ackf_float64``) on
    the same simulated runs, summarised (module docstring); ``timing`` adds :func:`speed`.
    A label ending in ``_origin`` runs the model with its position origin at the start
    position (``x0`` converted in float64, the estimates converted back before scoring)."""
    block = int(round(setup.imu_rate))  # 1 s records, as run_mc's default
    t0 = time.perf_counter()
    inputs, truth, k0, n_steps = simulate(setup, seeds, traj_kw)
    t_sim = time.perf_counter() - t0
    params = M.params_array(setup)
    origin = ins.position_origin(np.asarray(truth.pos[k0]))
    built = {
        False: point_arrays(setup_structure(setup), params, truth, k0),
        True: point_arrays(setup_structure(setup), params, truth, k0, origin=origin),
    }
    per_filter, extras, fns = {}, {}, {}
    for label, name, dtype in cases:
        x64 = dtype == "float64"
        with_origin = label.endswith("_origin")
        a = built[with_origin]
        with jax.enable_x64(x64):
            fn = filter_fn(name, setup, truth, k0, block)
            args = _cast((a.model, a.x0, a.P0), jnp.dtype(dtype))
            outs = []
            t0 = time.perf_counter()
            for c in range(0, len(seeds), chunk):
                us, zs, hz = jax.tree_util.tree_map(lambda v, c=c: v[c : c + chunk], inputs)
                us, zs = _cast((us, zs), jnp.dtype(dtype))
                o = fn(*args, us, zs, jnp.asarray(hz))
                outs.append(jax.tree_util.tree_map(np.asarray, o))
            wall = time.perf_counter() - t0
            mean, nis, health, cov = (np.concatenate(p) for p in zip(*outs))
            assert mean.dtype == np.dtype(dtype), (label, mean.dtype)
            fns[label] = (fn, args, x64)
        if with_origin:  # back to absolute latitude and longitude, in float64
            mean = ins.from_origin(mean, origin)
        runs, extra = score(setup, truth, k0, n_steps, block, mean, nis, health, cov, inputs[2])
        per_filter[label] = runs
        extras[label] = extra | {"wall_s_incl_compile": wall}
        print(f"{label}: {extra}", flush=True)
    res = M.McResult(
        setup=setup,
        seeds=seeds,
        filters=tuple(per_filter),
        t_record=np.minimum((np.arange(-(-n_steps // block)) + 1) * block, n_steps) / setup.imu_rate,
        per_filter=per_filter,
        info={},
    )
    summary = summarise_mc(res)
    ref = summary["ackf_float64"]
    for label in per_filter:
        row = summary[label]
        within = {}
        for k in ("position_m", "velocity_mps", "attitude_deg"):
            m, h = ref[k]["mean"], ref[k]["ci95"]
            within[k] = bool(abs(row[k]["mean"] - m) <= h)
        row["within_float64_interval"] = within
        row |= extras[label]
    out = dict(
        start_lat_lon_deg=np.degrees(np.asarray(truth.pos[k0, :2])).tolist(),
        position_origin_rad=None if "ackf_float64_origin" not in per_filter else list(origin),
        float32_spacing_m=_spacing_m(np.asarray(truth.pos[k0])),
        setup=dataclasses.asdict(setup),
        runs=len(seeds),
        steps_per_run=n_steps,
        simulate_s=t_sim,
        summary=summary,
    )
    if timing and rounds > 0:
        out["speed"] = speed(fns, inputs, chunk, rounds)
    return out


def speed(fns: dict, inputs, chunk: int, rounds: int) -> dict:
    """Interleaved timing of each compiled filter on the first chunk (medians, ms per call)."""
    calls = {}
    for label, (fn, args, x64) in fns.items():
        with jax.enable_x64(x64):
            us, zs, hz = jax.tree_util.tree_map(lambda v: v[:chunk], inputs)
            us, zs = _cast((us, zs), args[1].dtype)
            call_args = (*args, us, zs, jnp.asarray(hz))
            jax.block_until_ready(fn(*call_args))  # warm (compiled above)
        calls[label] = (fn, call_args, x64)
    times = {k: [] for k in calls}
    for _ in range(rounds):
        for label, (fn, call_args, x64) in calls.items():
            with jax.enable_x64(x64):
                t = time.perf_counter()
                jax.block_until_ready(fn(*call_args))
                times[label].append(time.perf_counter() - t)
    med = {k: statistics.median(v) * 1e3 for k, v in times.items()}
    sfx = "_origin" if "srackf_float32_origin" in med else ""
    out = dict(
        chunk_runs=chunk,
        rounds=rounds,
        median_ms=med,
        all_ms={k: [x * 1e3 for x in v] for k, v in times.items()},
        ratio_float64_over_float32={
            f: med[f"{f}_float64{sfx}"] / med[f"{f}_float32{sfx}"] for f in ("srackf", "ackf")
        },
        ratio_srackf_float32_over_ackf_float64=med[f"srackf_float32{sfx}"] / med["ackf_float64"],
    )
    if sfx:  # the origin's own cost in float64 (> 1: the offsets' adds cost time)
        out["ratio_ackf_float64_origin_over_absolute"] = med["ackf_float64_origin"] / med["ackf_float64"]
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--runs", type=int, default=16)
    ap.add_argument("--duration", type=float, default=None, help="seconds (default: the paper's 400)")
    ap.add_argument("--chunk", type=int, default=8, help="runs per vmapped call")
    ap.add_argument("--rounds", type=int, default=5, help="timing rounds (interleaved)")
    ap.add_argument(
        "--variant", action="append", choices=tuple(VARIANTS), help="settings to run (default: paper)"
    )
    ap.add_argument("--out", type=Path, default=RESULTS)
    ap.add_argument(
        "--merge", action="store_true", help="keep the other variants already in --out (replace these)"
    )
    args = ap.parse_args()
    variants = args.variant or ["paper"]
    seeds = np.arange(args.runs, dtype=np.int64)
    result = dict(
        benchmark="study_float32",
        machine=cpu_model(),
        **stamp(),
        settings=dict(runs=args.runs, duration=args.duration, chunk=args.chunk, rounds=args.rounds),
        variants={},
    )
    if args.merge and args.out.exists():
        import json  # noqa: PLC0415

        result["variants"] = json.loads(args.out.read_text())["variants"]
    for i, v in enumerate(variants):
        setup_kw, traj_kw = VARIANTS[v]
        setup = StudySetup(duration=args.duration, **setup_kw)
        print(f"variant {v}: {setup} {traj_kw}", flush=True)
        cases = ORIGIN_CASES if v in WITH_ORIGIN else CASES
        result["variants"][v] = study(
            setup, traj_kw, seeds, args.chunk, args.rounds, timing=i == 0, cases=cases
        )
        result["variants"][v]["trajectory"] = {k: list(map(float, x)) for k, x in traj_kw.items()}
        result["variants"][v]["measured"] = stamp() | {"chunk": args.chunk}
        result["load_average_after"] = load_average()
        write_results(args.out, result)  # after each variant


if __name__ == "__main__":
    main()
