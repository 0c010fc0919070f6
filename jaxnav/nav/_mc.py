"""Batched Monte-Carlo studies: one scenario, several filters, N seeds, simulated and filtered
together with ``vmap``, in chunks of runs (bounded memory), sharded over ``jax.devices()``.

Run ``i`` uses the PRNG key ``jax.random.key(seeds[i])`` exactly as :func:`run_study` does with
``seed=seeds[i]``: the same IMU errors and fixes, hence the same filter output (a test checks
this). Nothing ``(T, 21, 21)``-sized is kept: each run's scan accumulates its metrics on the fly:

* squared errors of the 9 navigation states summed over every IMU step after the burn-in
  (the RMSE of :func:`rmse_after`);
* at the record times (every ``record_every`` seconds): the error, the filter's standard
  deviation and the NEES ``e^T P^-1 e`` of the 9 navigation states (Bar-Shalom et al. 2001,
  Sec. 5.4), from which percentiles over the runs and the average NEES with its chi-square
  band are formed;
* the NIS ``nu^T S^-1 nu`` of every update and the health mask (a run whose health flag fires
  counts as diverged and is left out of the accuracy statistics).
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math
from pathlib import Path

import jax
import jax.numpy as jnp
import jax.random as jr
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec

from .. import ins
from .._linalg import cholesky, solve_lower
from ..filters import AbstractFilter, filter_step
from ..ins import RtkObservation, imu_samples
from ._metrics import chi2_interval
from ._problem import limit_attitude_spread, make_filter
from ._study import PAPER_TABLE1, StudyProblem, StudySetup, study_problem

__all__ = ["McResult", "run_mc", "summarise_mc", "error_percentiles", "save_mc", "load_mc",
           "reproduce_table1", "choose_chunk"]

_GROUPS = {"position_m": slice(0, 3), "velocity_mps": slice(3, 6), "attitude_deg": slice(6, 9)}


@dataclasses.dataclass(frozen=True, eq=False)
class McResult:
    """A Monte-Carlo study's per-run metrics (NumPy), for each filter.

    Attributes:
        setup: the :class:`StudySetup`.
        seeds: ``(N,)`` PRNG seeds of the runs.
        filters: the filter names.
        t_record: ``(R,)`` record times [s since the start].
        per_filter: ``{name: dict}`` with ``sq_err_sum (N, 9)``, ``abs_err_sum (N, 3)`` (sums of
            the position, velocity and attitude error norms) and ``n_after`` (IMU steps after
            the burn-in), ``healthy (N,)``, ``nis_sum (N,)``, ``n_updates``, and at the record
            times ``err (N, R, 9)``, ``sigma (N, R, 9)``, ``nees (N, R)``.
        info: run information (chunk size, devices, wall time).
    """

    setup: StudySetup
    seeds: np.ndarray
    filters: tuple
    t_record: np.ndarray
    per_filter: dict
    info: dict

    def rmse(self, name: str) -> dict:
        """Per-run RMSE after the burn-in of the position, velocity and attitude error norms
        (attitude in degrees, as :func:`rmse_after`) and of the yaw; NaN for diverged runs and for
        runs no longer than the burn-in."""
        d = self.per_filter[name]
        ms = d["sq_err_sum"] / np.maximum(d["n_after"], 1)[:, None]
        ok = _scored(d)
        out = {k: np.where(ok, np.sqrt(ms[:, s].sum(axis=1)), np.nan) for k, s in _GROUPS.items()}
        out["attitude_deg"] = np.degrees(out["attitude_deg"])
        out["yaw_deg"] = np.where(ok, np.degrees(np.sqrt(ms[:, 8])), np.nan)
        return out

    def mean_abs(self, name: str) -> dict:
        """Per-run time-average after the burn-in of the position, velocity and attitude error
        norms (attitude in degrees): "the average of the absolute estimation errors" of the
        paper's Table 1; NaN for diverged runs and for runs no longer than the burn-in."""
        d = self.per_filter[name]
        m = d["abs_err_sum"] / np.maximum(d["n_after"], 1)[:, None]
        m = np.where(_scored(d)[:, None], m, np.nan)
        return {"position_m": m[:, 0], "velocity_mps": m[:, 1], "attitude_deg": np.degrees(m[:, 2])}


def _scored(d: dict) -> np.ndarray:
    """Runs with accuracy statistics: healthy, and with samples after the burn-in."""
    return d["healthy"] & (d["n_after"] > 0)


def choose_chunk(runs: int, steps: int, n_devices: int, budget_bytes: float = 1.5e9,
                 per_device: int | None = None, platform: str = "cpu") -> int:
    """Runs per chunk: ``per_device`` runs per device (default 8 on CPU devices, 1024 on
    accelerators), fewer if the per-run inputs and simulation intermediates (about 40 float64
    values per run-step) would exceed ``budget_bytes``; a multiple of the device count, and no
    more than the runs need.

    Small batches are faster per run on CPU, where the vmapped sigma points of a small batch
    stay in the cache. Measured on the 2-core CI machine (ACKF, 400 s circle,
    ``benchmarks/bench_mc.py --study``): 1000 runs in chunks of 32 took 580 s on 4 forced CPU
    devices (8 runs each) and 642 s on 2; from 64 runs on 2 devices, 8, 16 and 64 runs per
    device gave 33, 30 and 44 us per run-step (before ``Model.noise_scope``); on one core
    (2-4 s runs) 8, 16, 32, 64 and 256 runs gave 51, 56, 64, 67-80 and 111 us. The
    accelerator default is not measured (no GPU was available); there the memory budget
    decides.
    """
    if per_device is None:
        per_device = 8 if platform == "cpu" else 1024
    per_run = 40 * 8 * steps
    n = max(1, min(per_device * n_devices, int(budget_bytes // per_run)))
    n = max(n_devices, n - n % n_devices)
    need = -(-runs // n_devices) * n_devices
    return min(n, need)


def _run_fn(filt: AbstractFilter, prob: StudyProblem, setup: StudySetup, n_steps: int,
            block: int, fix_idx: np.ndarray, fix_rows: np.ndarray):
    """``(seed, truth) -> metrics`` of one run of one filter (pure; vmapped by the caller).

    ``fix_idx``: truth sample of each fix after the start; ``fix_rows``: its row in the
    simulated fixes."""
    traj = ins.scenario(setup.scenario)
    k0, model, x0 = prob.k0, prob.model, prob.x0
    P0, _ = limit_attitude_spread(filt, prob.P0)  # sigma points inside the attitude chart
    n_blocks = -(-n_steps // block)
    pad = n_blocks * block - n_steps
    ref = prob.truth.pos[k0]
    obs = RtkObservation(lever_arm=jnp.zeros(3), ref=ref)
    burn_in = setup.burn_in
    space = model.space

    def one(seed, truth):
        ds = ins.simulate_dataset(jr.key(seed), traj, prob.spec, imu_rate=setup.imu_rate,
                                  gnss_rate=setup.gnss_rate, lever_arm=setup.lever_arm,
                                  rtk_std=setup.rtk_std, truth=truth)
        dt = jnp.diff(truth.t)[k0:]
        us = imu_samples(ds.imu.dtheta[k0:], ds.imu.dvel[k0:], dt)
        # The fix at truth sample j ends step j - 1 - k0.
        zs = jnp.zeros((n_steps, 3)).at[fix_idx - 1 - k0].set(jax.vmap(obs.chart)(ds.rtk.pos[fix_rows]))
        has_z = jnp.zeros(n_steps, dtype=bool).at[fix_idx - 1 - k0].set(True)
        tn = jnp.concatenate([truth.pos, truth.vel, truth.quat], axis=1)[k0 + 1:]
        t_rel = truth.t[k0 + 1:] - truth.t[k0]
        valid = jnp.ones(n_steps, dtype=bool)
        if pad:
            zero = lambda a: jnp.concatenate([a, jnp.zeros((pad,) + a.shape[1:], a.dtype)])  # noqa: E731
            us, zs, has_z, tn, t_rel, valid = jax.tree_util.tree_map(
                zero, (us, zs, has_z, tn, t_rel, valid))
        blocks = jax.tree_util.tree_map(
            lambda a: a.reshape((n_blocks, block) + a.shape[1:]), (us, zs, has_z, tn, t_rel, valid))

        def step(carry, inp):
            m, P, sq, ab, n_after, nis_sum, health = carry
            u, z, has, x_true, tr, ok_step = inp
            m_f, P_f, _, _, nu, S, _, h = filter_step(filt, model, m, P, z, u, has)
            keep = ok_step
            m_f = jnp.where(keep, m_f, m)
            P_f = jnp.where(keep, P_f, P)
            e = space.difference(m_f, jnp.concatenate([x_true, m_f[10:]]))[:9]
            after = keep & (tr >= burn_in)
            sq = sq + jnp.where(after, e**2, 0.0)
            norms = jnp.sqrt(jnp.stack([e[0:3] @ e[0:3], e[3:6] @ e[3:6], e[6:9] @ e[6:9]]))
            ab = ab + jnp.where(after, norms, 0.0)
            L, _ = cholesky(jnp.where(has, S, jnp.eye(3)))
            r = solve_lower(L, nu)
            nis_sum = nis_sum + jnp.where(has & keep, r @ r, 0.0)
            return (m_f, P_f, sq, ab, n_after + after.astype(jnp.int32), nis_sum,
                    health | jnp.where(keep, h, 0)), e

        def record(carry, blk):
            carry, errs = jax.lax.scan(step, carry, blk)
            P = carry[1]
            e = errs[-1]
            P9 = P[:9, :9]
            L, _ = cholesky(P9)
            r = jax.scipy.linalg.solve_triangular(L, e, lower=True)
            return carry, (e, jnp.sqrt(jnp.diagonal(P9)), r @ r)

        init = (x0, P0, jnp.zeros(9), jnp.zeros(3), jnp.zeros((), jnp.int32), jnp.zeros(()),
                jnp.zeros((), jnp.int32))
        (_, _, sq, ab, n_after, nis_sum, health), (err, sig, nees) = jax.lax.scan(record, init,
                                                                                 blocks)
        return dict(sq_err_sum=sq, abs_err_sum=ab, n_after=n_after, nis_sum=nis_sum,
                    healthy=health == 0,
                    err=err, sigma=sig, nees=nees)

    return one, n_blocks


def run_mc(setup: StudySetup | None = None, filters=("ackf",), runs: int = 100, seed: int = 0,
           *, seeds=None, chunk: int | None = None, devices=None, record_every: float = 1.0,
           progress: bool | None = None) -> McResult:
    """Monte-Carlo study of ``setup`` for each filter over ``runs`` seeds.

    Args:
        setup: the scenario, sensor, rates and initial uncertainty (default: the paper's Sec. 4).
        filters: filter names (``ekf``, ``ckf``, ``ackf``, ``ukf``, ``aukf``).
        runs: number of runs; their seeds are ``seed, seed + 1, ...`` unless ``seeds`` is given.
        chunk: runs per batch (default :func:`choose_chunk`); a multiple of the device count.
        devices: the devices to shard each chunk over (default ``jax.devices()``).
        record_every: seconds between the recorded errors, sigmas and NEES (a multiple of the
            IMU interval).
        progress: tqdm bar over the chunks (default: when there is more than one).

    The chunk's runs are laid out along a one-axis device mesh (``NamedSharding``); XLA runs
    each device's share of the vmapped batch there. One compilation per filter serves every
    chunk (the last chunk is padded with repeated seeds, dropped afterwards).
    """
    import time

    from tqdm.auto import tqdm

    setup = setup or StudySetup()
    if seeds is None:
        if runs < 1:
            raise ValueError(f"run_mc: runs must be >= 1; got {runs}.")
        seeds = np.arange(seed, seed + runs, dtype=np.int64)
    seeds = np.asarray(seeds, dtype=np.int64)
    if seeds.ndim != 1 or seeds.size == 0:
        raise ValueError("run_mc: seeds must be a non-empty 1-D sequence of integers.")
    if np.any(seeds < 0) or np.any(seeds >= 2**31):
        raise ValueError("run_mc: seeds must be in [0, 2**31).")
    for name in filters:
        make_filter(name)  # validates the names early
    devices = list(devices) if devices is not None else jax.devices()
    block = int(round(record_every * setup.imu_rate))
    if block < 1 or abs(block - record_every * setup.imu_rate) > 1e-6:
        raise ValueError(f"run_mc: record_every = {record_every} s must be a multiple of the IMU "
                         f"interval 1/{setup.imu_rate:g} s.")
    prob = _problem(setup)
    n_steps = int(prob.truth.t.shape[0]) - 1 - prob.k0
    chunk = chunk or choose_chunk(len(seeds), n_steps, len(devices), platform=devices[0].platform)
    if chunk % len(devices):
        raise ValueError(f"run_mc: chunk = {chunk} must be a multiple of the {len(devices)} devices.")
    mesh = Mesh(np.array(devices), ("runs",))
    runs_sharding = NamedSharding(mesh, PartitionSpec("runs"))
    replicated = NamedSharding(mesh, PartitionSpec())
    n_chunks = -(-len(seeds) // chunk)
    show = progress if progress is not None else n_chunks > 1
    per_filter = {}
    t0 = time.perf_counter()
    truth_rep = jax.device_put(prob.truth, replicated)
    for name in filters:
        fn, n_blocks, n_updates = _compiled(name, setup, block, tuple(devices))
        parts = []
        for c in tqdm(range(n_chunks), disable=not show, desc=f"mc {name}", unit="chunk"):
            s = seeds[c * chunk:(c + 1) * chunk]
            s_pad = np.concatenate([s, np.full(chunk - len(s), s[-1])])
            out = fn(jax.device_put(jnp.asarray(s_pad), runs_sharding), truth_rep)
            parts.append(jax.tree_util.tree_map(lambda a, n=len(s): np.asarray(a)[:n], out))
        per_filter[name] = {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
        per_filter[name]["n_updates"] = n_updates
    t_rec = (np.arange(n_blocks) + 1) * block / setup.imu_rate
    t_rec = np.minimum(t_rec, n_steps / setup.imu_rate)
    info = dict(chunk=chunk, devices=[str(d) for d in devices], wall_s=time.perf_counter() - t0,
                run_steps=int(len(seeds) * n_steps * len(filters)), steps_per_run=int(n_steps))
    return McResult(setup=setup, seeds=seeds, filters=tuple(filters), t_record=t_rec,
                    per_filter=per_filter, info=info)


@functools.lru_cache(maxsize=8)
def _problem(setup: StudySetup) -> StudyProblem:
    return study_problem(setup)


@functools.lru_cache(maxsize=32)
def _compiled(name: str, setup: StudySetup, block: int, devices: tuple):
    """The jitted, vmapped run of filter ``name`` with the runs sharded over ``devices``;
    cached, so a second study with the same setup does not retrace or recompile."""
    prob = _problem(setup)
    n_total = int(prob.truth.t.shape[0]) - 1
    n_steps = n_total - prob.k0
    # Fix sample indices (deterministic: simulate_rtk puts them on IMU samples).
    step = int(round(setup.imu_rate / setup.gnss_rate))
    all_fix = np.arange(step, n_total + 1, step)
    sel = all_fix > prob.k0
    one, n_blocks = _run_fn(make_filter(name), prob, setup, n_steps, block, all_fix[sel],
                            np.nonzero(sel)[0])
    mesh = Mesh(np.array(devices), ("runs",))
    runs_sharding = NamedSharding(mesh, PartitionSpec("runs"))
    replicated = NamedSharding(mesh, PartitionSpec())

    def batched(seeds, truth):
        return jax.vmap(lambda s: one(s, truth))(seeds)

    fn = jax.jit(batched, in_shardings=(runs_sharding, replicated), out_shardings=runs_sharding)
    return fn, n_blocks, int(sel.sum())


def _mean_ci(values) -> tuple[float, float]:
    """Mean and the half-width of its 95% interval (normal approximation, 1.96 s / sqrt(n))."""
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    if v.size == 0:
        return float("nan"), float("nan")
    half = float(1.96 * np.std(v, ddof=1) / math.sqrt(v.size)) if v.size > 1 else float("nan")
    return float(np.mean(v)), half


def summarise_mc(res: McResult) -> dict:
    """Per filter: RMSE (after the burn-in) as the mean over the healthy runs with a 95%
    interval, and its median; the same for the time-averaged error norms (``mean_abs``, the
    paper's Table 1 metric); diverged runs; the NEES of the 9 navigation states averaged over
    the runs at each record time after the burn-in (its mean, and the fraction of record times
    inside the chi-square 95% band of an N-run average); the NIS over all updates with its band."""
    out = {}
    after = res.t_record >= res.setup.burn_in
    for name in res.filters:
        d = res.per_filter[name]
        ok = d["healthy"]
        n_ok = int(ok.sum())
        rm = res.rmse(name)
        row = {k: dict(zip(("mean", "ci95"), _mean_ci(v))) | {"median": float(np.nanmedian(v))
                                                              if n_ok else float("nan")}
               for k, v in rm.items()}
        row["mean_abs"] = {k: dict(zip(("mean", "ci95"), _mean_ci(v)))
                           for k, v in res.mean_abs(name).items()}
        comp = np.sqrt(d["sq_err_sum"][ok] / np.maximum(d["n_after"][ok], 1)[:, None])  # (n_ok, 9)
        comp[:, 6:9] = np.degrees(comp[:, 6:9])
        row["rmse_components"] = dict(
            names=["N m", "E m", "D m", "vN m/s", "vE m/s", "vD m/s", "phiN deg", "phiE deg", "phiD deg"],
            mean=comp.mean(axis=0).tolist() if n_ok else [float("nan")] * 9)
        row["runs"] = int(len(ok))
        row["diverged"] = int(len(ok) - n_ok)
        if n_ok:
            nees_t = np.mean(d["nees"][ok], axis=0)  # (R,)
            lo, hi = chi2_interval(9, n_ok)
            sel = nees_t[after] if after.any() else nees_t
            row["nees9"] = dict(mean=float(np.mean(sel)), band95=(lo, hi),
                                fraction_in_band=float(np.mean((sel >= lo) & (sel <= hi))))
            n_nis = n_ok * d["n_updates"]
            row["nis3"] = dict(mean=float(np.sum(d["nis_sum"][ok]) / n_nis),
                               band95=chi2_interval(3, n_nis))
        out[name] = row
    return out


def error_percentiles(res: McResult, name: str, q=(50.0, 95.0)) -> dict:
    """Percentiles over the healthy runs of the position [m], velocity [m/s] and attitude [deg]
    error norms at each record time: ``{group: (len(q), R)}``, and the median filter sigma
    (root of the trace of the group's block) as ``sigma_<group>``."""
    d = res.per_filter[name]
    ok = d["healthy"]
    e, s = d["err"][ok], d["sigma"][ok]
    out = {}
    for k, sl in _GROUPS.items():
        norm = np.linalg.norm(e[:, :, sl], axis=2)
        sig = np.sqrt(np.sum(s[:, :, sl] ** 2, axis=2))
        if k == "attitude_deg":
            norm, sig = np.degrees(norm), np.degrees(sig)
        out[k] = np.percentile(norm, q, axis=0) if len(norm) else np.full((len(q), e.shape[1]), np.nan)
        out["sigma_" + k] = np.median(sig, axis=0) if len(sig) else np.full(e.shape[1], np.nan)
    return out


def _jsonable(v):
    if isinstance(v, dict):
        return {str(k): _jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_jsonable(x) for x in v]
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


def save_mc(res: McResult, out: str | Path, plots: bool = True) -> dict:
    """Write ``mc.npz`` (per-run metrics and record series, keys ``<filter>/<name>``; also the
    error percentiles over the runs, ``<filter>/percentiles_50_95/<group>``, and the median
    sigmas ``<filter>/median_sigma_<group>``),
    ``mc.json`` (the setup, the seeds, the summary, run information) and, with ``plots``,
    ``mc_errors.png`` (median and 95th-percentile error norms with the median 3-sigma) and
    ``mc_nees.png``, each file atomically. Returns the summary."""
    import io as _io

    from .. import __version__
    from .._plots import plot_mc_errors, plot_mc_nees
    from ..io import atomic_write

    out = Path(out)
    summary = summarise_mc(res)
    arrays = {"seeds": res.seeds, "t_record": res.t_record}
    for name in res.filters:
        for k, v in res.per_filter[name].items():
            arrays[f"{name}/{k}"] = np.asarray(v)
        for k, v in error_percentiles(res, name).items():  # (2, R): 50th and 95th percentiles
            key = f"{name}/median_{k}" if k.startswith("sigma_") else f"{name}/percentiles_50_95/{k}"
            arrays[key] = v
    buf = _io.BytesIO()
    np.savez_compressed(buf, **arrays)
    meta = dict(jaxnav=__version__, setup=dataclasses.asdict(res.setup), filters=list(res.filters),
                seeds=res.seeds.tolist(), summary=summary, info=res.info)
    out.mkdir(parents=True, exist_ok=True)
    atomic_write(out / "mc.npz", buf.getvalue())
    atomic_write(out / "mc.json", json.dumps(_jsonable(meta), indent=2) + "\n")
    if plots:
        pct = {name: error_percentiles(res, name) for name in res.filters}
        plot_mc_errors(out / "mc_errors.png", res.t_record, pct,
                       title=f"{res.setup.scenario}: {len(res.seeds)} runs (simulated)")
        nees_t = {name: np.mean(res.per_filter[name]["nees"][res.per_filter[name]["healthy"]], axis=0)
                  for name in res.filters if res.per_filter[name]["healthy"].any()}
        bands = {name: summary[name]["nees9"]["band95"] for name in nees_t}
        plot_mc_nees(out / "mc_nees.png", res.t_record, nees_t, bands,
                     title=f"{res.setup.scenario}: average NEES of the 9 navigation states")
    return summary


def load_mc(folder: str | Path) -> McResult:
    """Read back what :func:`save_mc` wrote."""
    folder = Path(folder)
    meta = json.loads((folder / "mc.json").read_text())
    setup_d = meta["setup"]
    setup = StudySetup(**{k: tuple(v) if isinstance(v, list) else v for k, v in setup_d.items()})
    with np.load(folder / "mc.npz") as z:
        per = {name: {k.split("/", 1)[1]: z[k] for k in z.files if k.startswith(name + "/")
                      and not k.split("/", 1)[1].startswith(("percentiles_", "median_"))}
               for name in meta["filters"]}
        seeds, t_rec = z["seeds"], z["t_record"]
    for name in per:
        per[name]["n_updates"] = int(per[name]["n_updates"])
    return McResult(setup=setup, seeds=seeds, filters=tuple(meta["filters"]), t_record=t_rec,
                    per_filter=per, info=meta["info"])


def reproduce_table1(runs: int = 10, filters=("ekf", "ckf", "ukf", "ackf", "aukf"),
                     setup: StudySetup | None = None, seed: int = 0, progress=None,
                     chunk: int | None = None) -> dict:
    """Sec. 4 / Table 1 on the Monte-Carlo engine: inclined circle, ``runs`` seeds, mean and
    95% interval of the RMSE after the burn-in for each filter, beside the paper's numbers."""
    setup = setup or StudySetup()
    res = run_mc(setup, filters, runs=runs, seed=seed, progress=progress, chunk=chunk)
    summary = summarise_mc(res)
    for name in filters:
        summary[name]["paper"] = PAPER_TABLE1.get(name)
    return dict(setup=dataclasses.asdict(setup), runs=runs, table=summary, result=res)
