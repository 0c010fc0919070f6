"""Batched Monte Carlo for any :class:`jaxnav.Model`: truth and measurements sampled from the
model itself (:func:`simulate_model`) or supplied, several filters on the same draws, vmapped
over runs in chunks (:func:`run_model_mc`), and the accuracy and consistency statistics of
Bar-Shalom, Li & Kirubarajan (2001), Sec. 5.4: RMSE, NEES and NIS with chi-square bands.

Nothing ``(T, d, d)``-sized is kept per run: each run's :func:`filter_scan` accumulates its
squared errors and NIS on the fly (its ``accumulate`` hook) and keeps only the NEES at every
``record_every``-th step (its ``Save``).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import equinox as eqx
import jax
import jax.numpy as jnp
import jax.random as jr
import numpy as np

from .._linalg import cholesky, solve_lower
from .._model import Model, _chi2_ppf
from ._filters import AbstractFilter
from ._registry import REGISTRY, make_filter
from ._run import check_inputs
from ._scan import Save, clean_inputs, filter_scan

__all__ = [
    "ModelSimulation",
    "simulate_model",
    "ModelMcRuns",
    "ModelMcResult",
    "run_model_mc",
    "chi2_interval",
]


def chi2_interval(dof: int, n_samples: int, prob: float = 0.95) -> tuple[float, float]:
    """Two-sided ``prob`` interval of the average of ``n_samples`` independent chi-square(``dof``)
    values: ``chi2.ppf((1 -+ prob) / 2, dof n) / n`` (Bar-Shalom et al. 2001, Sec. 5.4.2)."""
    lo, hi = (_chi2_ppf(p, dof * n_samples) for p in ((1 - prob) / 2, (1 + prob) / 2))
    return lo / n_samples, hi / n_samples


class ModelSimulation(eqx.Module):
    """One run drawn from a model by :func:`simulate_model`.

    Attributes:
        x0: the initial state ``(n,)`` (before the first step).
        truth: the states ``x_1 .. x_T`` ``(T, n)``, the ones the filter's step ``k`` estimates.
        zs: measurements ``(T, m)``; a tuple with one ``(T, m_j)`` entry per observation for a
            model with several (the form :func:`jaxnav.run_filter` takes).
        has_z: ``(T,)`` booleans (a tuple likewise).
    """

    x0: Any
    truth: Any
    zs: Any
    has_z: Any


def _sqrt_psd(M):
    """A factor ``L`` with ``L L^T = M`` for a symmetric positive semi-definite ``M`` (from the
    eigen-decomposition, so that a singular ``Q`` is allowed)."""
    lam, V = jnp.linalg.eigh(0.5 * (M + M.T))
    return V * jnp.sqrt(jnp.maximum(lam, 0.0))[None, :]


def _bare(model: Model) -> bool:
    return len(model.observations) == 1


def simulate_model(key, model: Model, m0, P0, T: int, us: Any = None, has_z: Any = None) -> ModelSimulation:
    """Draw one truth trajectory and its measurements from ``model`` itself (paper Eq. 10):

    ``x_0 = retract(m0, L e)`` with ``L L^T = P0``, ``e ~ N(0, I)``; ``x_k = f(x_{k-1}, w_k, u_k)``
    with ``w_k ~ N(0, Q)``; ``z_k^(j) = h_j(x_k) + v_k^(j)`` with ``v^(j) ~ N(0, R_j)``, for
    ``k = 1 .. T`` and each observation ``j``.

    Args:
        key: a ``jax.random`` key.
        model, m0, P0: as for :func:`jaxnav.run_filter` (``P0`` in the tangent space).
        T: the number of steps (a Python int).
        us: per-step inputs (leaves with leading axis ``T``) or ``None``.
        has_z: which steps have a measurement, ``(T,)`` booleans (a tuple per observation for a
            model with several); default all. Measurements are drawn at every step anyway; the
            filters ignore the rows without one.

    Pure: works under ``jax.jit`` and ``jax.vmap`` (over keys). The noise factors come from an
    eigen-decomposition, so a singular ``Q`` is allowed.
    """
    obs = model.observations
    J = len(obs)
    m0 = jnp.asarray(m0, dtype=float)
    P0 = jnp.asarray(P0, dtype=float)
    k0, kw, kv = jr.split(key, 3)
    kvs = jr.split(kv, J)
    d = P0.shape[0]
    x0 = model.space.retract(m0, _sqrt_psd(P0) @ jr.normal(k0, (d,)))
    ws = jr.normal(kw, (T, model.noise_dim)) @ _sqrt_psd(model.Q).T

    def step(x, wu):
        w, u = wu
        x = model.f(x, w, u)
        zk = tuple(o.bind(u).h(x) for o in obs)
        return x, (x, zk)

    _, (xs, hx) = jax.lax.scan(step, x0, (ws, us), length=T)
    zs = tuple(hx_j + jr.normal(k, (T, o.dim)) @ _sqrt_psd(o.R).T for hx_j, k, o in zip(hx, kvs, obs))
    if has_z is None:
        hz = tuple(jnp.ones(T, dtype=bool) for _ in obs)
    else:
        hz = (has_z,) if not isinstance(has_z, (tuple, list)) else tuple(has_z)
        hz = tuple(jnp.ones(T, dtype=bool) if h is None else jnp.asarray(h, dtype=bool) for h in hz)
    if _bare(model):
        return ModelSimulation(x0=x0, truth=xs, zs=zs[0], has_z=hz[0])
    return ModelSimulation(x0=x0, truth=xs, zs=zs, has_z=hz)


@dataclasses.dataclass(frozen=True, eq=False)
class ModelMcRuns:
    """One filter's per-run metrics (NumPy; ``N`` runs, ``d`` tangent dimension, ``J``
    observations, ``R`` record steps).

    Attributes:
        sq_err_sum: ``(N, d)`` sums over the steps from ``burn_in`` on of the squared tangent
            error ``space.difference(mean, truth)`` per component.
        nees: ``(N, R)`` the NEES ``e^T P^-1 e`` at the record steps (Bar-Shalom et al. 2001,
            Eq. 5.4.2-1).
        nees_sum: ``(N,)`` the NEES summed over the steps from ``burn_in`` on.
        nis_sum: ``(N, J)`` sums of the NIS ``nu^T S^-1 nu`` of the applied updates (Eq. 5.4.2-5)
            from ``burn_in`` on; nis_count: ``(N, J)`` how many.
        log_likelihood: ``(N,)`` each run's log-likelihood.
        health: ``(N,)`` the OR of the run's step health masks (:func:`jaxnav.describe_health`).
        healthy: ``(N,)`` ``health == 0`` and every metric finite.
    """

    sq_err_sum: np.ndarray
    nees: np.ndarray
    nees_sum: np.ndarray
    nis_sum: np.ndarray
    nis_count: np.ndarray
    log_likelihood: np.ndarray
    health: np.ndarray
    healthy: np.ndarray


def _mean_ci(values) -> tuple[float, float]:
    """Mean and the half-width of its 95% interval (normal approximation, 1.96 s / sqrt(n))."""
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    if v.size == 0:
        return float("nan"), float("nan")
    half = float(1.96 * np.std(v, ddof=1) / math.sqrt(v.size)) if v.size > 1 else float("nan")
    return float(np.mean(v)), half


@dataclasses.dataclass(frozen=True, eq=False)
class ModelMcResult:
    """What :func:`run_model_mc` returns: per-run metrics of each filter on the same draws.

    Attributes:
        filters: the filter labels (registry names, or the labels given).
        seeds: ``(N,)`` the runs' PRNG seeds (``None`` for supplied truth and measurements).
        steps: ``T``. burn_in: the first step counted in the RMSE, NEES and NIS statistics.
        record_steps: ``(R,)`` the steps (0-based) whose NEES is kept per run.
        meas_dims: ``(J,)`` the observations' dimensions. tangent_dim: ``d``.
        per_filter: ``{label: ModelMcRuns}``.
        info: chunk size and wall time.
    """

    filters: tuple
    seeds: np.ndarray | None
    steps: int
    burn_in: int
    record_steps: np.ndarray
    meas_dims: tuple
    tangent_dim: int
    per_filter: dict
    info: dict

    def rmse(self, name: str) -> np.ndarray:
        """Per-run RMSE of each tangent component over the steps from ``burn_in`` on, ``(N, d)``;
        NaN for unhealthy runs."""
        r = self.per_filter[name]
        ms = r.sq_err_sum / max(self.steps - self.burn_in, 1)
        return np.where(r.healthy[:, None], np.sqrt(ms), np.nan)

    def average_nees(self, name: str) -> np.ndarray:
        """The NEES at each record step averaged over the healthy runs, ``(R,)`` (Bar-Shalom et
        al. 2001, Eq. 5.4.2-2: in the band of :func:`chi2_interval` ``(d, N)`` if consistent)."""
        r = self.per_filter[name]
        return (
            np.mean(r.nees[r.healthy], axis=0) if r.healthy.any() else np.full(len(self.record_steps), np.nan)
        )

    def summary(self) -> dict:
        """Per filter: runs, healthy runs; RMSE per component and of the whole tangent error
        (mean over the healthy runs with its 95% interval half-width); the average NEES over
        the runs at the record steps from ``burn_in`` on (its mean, the chi-square 95% band of an
        N-run average of chi-square(d) values and the fraction of record steps inside it); per
        observation the mean NIS over all counted updates with its band (chi-square(m), one
        value per update)."""
        out = {}
        d = self.tangent_dim
        after = self.record_steps >= self.burn_in
        for name in self.filters:
            r = self.per_filter[name]
            ok = r.healthy
            n_ok = int(ok.sum())
            rm = self.rmse(name)
            comp = [dict(zip(("mean", "ci95"), _mean_ci(rm[:, i]))) for i in range(d)]
            total = np.sqrt(np.sum(rm**2, axis=1))
            row = dict(
                runs=int(len(ok)),
                healthy=n_ok,
                rmse=comp,
                rmse_total=dict(zip(("mean", "ci95"), _mean_ci(total))),
            )
            if n_ok:
                nees_t = self.average_nees(name)
                sel = nees_t[after] if after.any() else nees_t
                lo, hi = chi2_interval(d, n_ok)
                row["nees"] = dict(
                    mean=float(np.mean(sel)),
                    band95=(lo, hi),
                    fraction_in_band=float(np.mean((sel >= lo) & (sel <= hi))),
                )
                nis = []
                for j, m in enumerate(self.meas_dims):
                    cnt = int(r.nis_count[ok, j].sum())
                    nis.append(
                        dict(
                            mean=float(r.nis_sum[ok, j].sum() / cnt) if cnt else float("nan"),
                            band95=chi2_interval(m, cnt) if cnt else (float("nan"),) * 2,
                            count=cnt,
                        )
                    )
                row["nis"] = nis
            out[name] = row
        return out


# Python-side trace counter of the batched kernel (the tests check one compilation per shape).
_TRACES = [0]


@eqx.filter_jit
def _mc_chunk(filt, model, m0, P0, seeds, data, us, has_z, burn_in, every: int, T: int):
    """The metrics of a chunk of runs of one filter: ``seeds (B,)`` drawn by
    :func:`simulate_model`, or ``data = (truth (B, T, n), zs)`` supplied (then ``seeds`` is
    ``None``); ``burn_in`` is traced (no compilation per value)."""
    _TRACES[0] += 1
    space = model.space
    J = len(model.observations)

    def error_and_nees(out, x_true):
        """The tangent error and ``e^T P^-1 e`` (by the Cholesky factor, no inverse)."""
        e = space.difference(out.mean, x_true)
        L, _ = cholesky(out.cov)
        r = solve_lower(L, e)
        return e, r @ r

    def accumulate(acc, out, aux):
        sq, nees_sum, nis_sum, nis_cnt = acc
        x_true, k = aux
        e, nees = error_and_nees(out, x_true)
        after = k >= burn_in
        sq = sq + jnp.where(after, e**2, 0.0)
        nees_sum = nees_sum + jnp.where(after, nees, 0.0)
        used = out.has_z & ~out.rejected & after
        nis_sum = nis_sum + jnp.where(used, out.nis, 0.0)
        return sq, nees_sum, nis_sum, nis_cnt + used.astype(jnp.int32)

    def record(out, aux):
        return error_and_nees(out, aux[0])[1]

    def one(truth, zs):
        zc, _ = clean_inputs(model, zs, has_z, None)
        d = P0.shape[0]
        acc0 = (jnp.zeros(d), jnp.zeros(()), jnp.zeros(J), jnp.zeros(J, jnp.int32))
        res = filter_scan(
            filt,
            model,
            m0,
            P0,
            zc,
            us,
            has_z,
            aux=(truth, jnp.arange(T, dtype=jnp.int32)),
            save=Save(fn=record, every=every),
            accumulate=accumulate,
            acc0=acc0,
        )
        sq, nees_sum, nis_sum, nis_cnt = res.acc
        finite = jnp.isfinite(jnp.sum(sq) + nees_sum + jnp.sum(nis_sum) + jnp.sum(res.saved))
        return dict(
            sq_err_sum=sq,
            nees=res.saved,
            nees_sum=nees_sum,
            nis_sum=nis_sum,
            nis_count=nis_cnt,
            log_likelihood=res.log_likelihood,
            health=res.health,
            healthy=(res.health == 0) & finite,
        )

    if seeds is None:
        truth, zs = data
        return jax.vmap(one)(truth, zs)

    def drawn(s):
        sim = simulate_model(jr.key(s), model, m0, P0, T, us, has_z)
        return one(sim.truth, sim.zs)

    return jax.vmap(drawn)(seeds)


def _label(f, i: int) -> str:
    for name, entry in REGISTRY.items():
        if eqx.tree_equal(entry.make(), f) is True:
            return name
    return f"{i}:{type(f).__name__}"


def _resolve_filters(filters) -> dict:
    """``{label: filter}`` from names, filter objects, or a dict of them."""
    if isinstance(filters, (str, AbstractFilter)):
        filters = (filters,)
    items = list(filters.items()) if isinstance(filters, dict) else [(None, f) for f in filters]
    if not items:
        raise ValueError("`jaxnav.run_model_mc(filters, ...)` needs at least one filter.")
    out = {}
    for i, (label, f) in enumerate(items):
        if isinstance(f, str):
            filt = make_filter(f)  # ValueError naming the registered filters
            label = label or f
        elif isinstance(f, AbstractFilter):
            filt = f
            label = label or _label(f, i)
        else:
            raise ValueError(
                f"`jaxnav.run_model_mc(filters, ...)`: each filter must be a registry "
                f"name or a jaxnav filter; got {f!r}."
            )
        if label in out:
            raise ValueError(f"`jaxnav.run_model_mc(filters, ...)`: filter label {label!r} twice.")
        out[label] = filt
    return out


def run_model_mc(
    filters,
    model: Model,
    m0,
    P0,
    T: int,
    runs: int | None = None,
    seed: int = 0,
    *,
    us: Any = None,
    has_z: Any = None,
    truth=None,
    zs=None,
    chunk: int | None = None,
    burn_in: int = 0,
    record_every: int = 1,
) -> ModelMcResult:
    """Monte-Carlo study of ``model``: each filter on the same ``runs`` draws, vmapped over runs.

    Run ``i`` draws its truth and measurements with :func:`simulate_model` from the key
    ``jax.random.key(seed + i)``, exactly as a loop of ``simulate_model`` and
    :func:`jaxnav.run_filter` calls would (a test checks this); or ``truth`` and ``zs`` are
    supplied for every run. Each run accumulates, from step ``burn_in`` on, the squared tangent
    error ``space.difference(mean, truth)`` per component, the NEES ``e^T P^-1 e`` and the NIS
    of every applied update (Bar-Shalom et al. 2001, Sec. 5.4), and keeps the NEES at every
    ``record_every``-th step; nothing ``(T, d, d)``-sized is kept.

    Args:
        filters: registry names (``"ekf"``, ``"ackf"``, ...), filter objects
            (``jaxnav.CKF(augmented=True)``), or a dict ``{label: name or filter}``.
        model, m0, P0: as for :func:`jaxnav.run_filter`; ``m0, P0`` are both the filters' prior
            and the distribution the initial truth is drawn from.
        T: steps per run.
        runs: the number of runs (default: the number of supplied truths); seeds ``seed ..
            seed + runs - 1``.
        us: per-step inputs shared by every run (leaves with leading axis ``T``), or ``None``.
        has_z: ``(T,)`` booleans shared by every run (a tuple per observation); default all.
        truth, zs: supplied runs instead of draws: ``truth (N, T, n)`` (the states ``x_1 ..
            x_T``) and ``zs (N, T, m)`` (a tuple of ``(N, T, m_j)`` for several observations).
        chunk: runs per vmapped batch (default: up to 64, fewer if ``T`` is long); the last
            chunk is padded by repeating its last run (dropped afterwards), so one compilation
            per filter serves every chunk and every later call with the same shapes.
        burn_in: the first step counted in the statistics.
        record_every: keep the NEES at steps ``record_every - 1, 2 record_every - 1, ...``.

    Returns:
        A :class:`ModelMcResult` (NumPy arrays; :meth:`ModelMcResult.summary` for the table).
    """
    import time

    flt = _resolve_filters(filters)
    if not isinstance(model, Model):
        raise ValueError(f"`jaxnav.run_model_mc(..., model, ...)` must be a jaxnav.Model; got {model!r}.")
    if not (isinstance(T, (int, np.integer)) and T >= 1):
        raise ValueError(f"`jaxnav.run_model_mc(..., T=...)` must be an integer >= 1; got {T!r}.")
    T = int(T)
    J = len(model.observations)
    supplied = truth is not None or zs is not None
    if supplied:
        if truth is None or zs is None:
            raise ValueError("`jaxnav.run_model_mc(..., truth=..., zs=...)` go together: give both.")
        truth = jnp.asarray(truth, dtype=float)
        zt = (zs,) if not isinstance(zs, (tuple, list)) else tuple(zs)
        if len(zt) != J:
            raise ValueError(
                f"`jaxnav.run_model_mc(..., zs=...)` must have one entry per observation "
                f"({J}); got {len(zt)}."
            )
        zt = tuple(jnp.asarray(z, dtype=float) for z in zt)
        n = jnp.shape(m0)[0] if jnp.ndim(m0) == 1 else None
        if truth.ndim != 3 or truth.shape[1] != T or truth.shape[2] != n or truth.shape[0] < 1:
            raise ValueError(
                f"`jaxnav.run_model_mc(..., truth=...)` must have shape (runs, {T}, {n}); got {truth.shape}."
            )
        N = truth.shape[0]
        for j, (z, o) in enumerate(zip(zt, model.observations)):
            if z.shape != (N, T, o.dim):
                name = "zs" if J == 1 else f"zs[{j}]"
                raise ValueError(
                    f"`jaxnav.run_model_mc(..., {name}=...)` must have shape "
                    f"({N}, {T}, {o.dim}) like truth; got {z.shape}."
                )
        if runs is not None and runs != N:
            raise ValueError(f"`jaxnav.run_model_mc(..., runs={runs})` differs from the {N} supplied runs.")
        runs = N
        seeds = None
    else:
        if runs is None or not isinstance(runs, (int, np.integer)) or runs < 1:
            raise ValueError(f"`jaxnav.run_model_mc(..., runs=...)` must be an integer >= 1; got {runs!r}.")
        seeds = np.arange(seed, seed + runs, dtype=np.int64)
        if seeds[0] < 0 or seeds[-1] >= 2**31:
            raise ValueError("`jaxnav.run_model_mc(..., seed=...)`: seeds must lie in [0, 2**31).")
    if not (isinstance(burn_in, int) and 0 <= burn_in < T):
        raise ValueError(
            f"`jaxnav.run_model_mc(..., burn_in=...)` must be an integer in [0, {T}); got {burn_in!r}."
        )
    if not (isinstance(record_every, int) and 1 <= record_every <= T):
        raise ValueError(
            f"`jaxnav.run_model_mc(..., record_every=...)` must be an integer in "
            f"[1, {T}]; got {record_every!r}."
        )
    # The checks of run_filter (shapes, finite and positive definite m0, P0, Q, R, has_z, us) on
    # a placeholder measurement sequence.
    z_dummy = tuple(jnp.zeros((T, o.dim)) for o in model.observations)
    model, m0, P0, _, us, hz, _, _ = check_inputs(
        next(iter(flt.values())), model, m0, P0, z_dummy[0] if J == 1 else z_dummy, us, has_z
    )
    hz = hz[0] if J == 1 else hz
    if chunk is None:
        n, q = m0.shape[0], model.noise_dim
        per_run = 8 * T * (4 * n + q + 2 * sum(o.dim for o in model.observations) + 8)
        chunk = int(max(1, min(64, 1e9 // per_run)))
    if not (isinstance(chunk, (int, np.integer)) and chunk >= 1):
        raise ValueError(f"`jaxnav.run_model_mc(..., chunk=...)` must be an integer >= 1; got {chunk!r}.")
    chunk = int(min(chunk, runs))
    n_chunks = -(-runs // chunk)

    def pad(a, lo, hi):
        part = a[lo:hi]
        if part.shape[0] < chunk:
            part = jnp.concatenate([part, jnp.repeat(part[-1:], chunk - part.shape[0], axis=0)])
        return part

    per_filter = {}
    b_in = jnp.asarray(burn_in, dtype=jnp.int32)
    t0 = time.perf_counter()
    for label, filt in flt.items():
        parts = []
        for c in range(n_chunks):
            lo, hi = c * chunk, min((c + 1) * chunk, runs)
            if supplied:
                zc = tuple(pad(z, lo, hi) for z in zt)
                data = (pad(truth, lo, hi), zc[0] if J == 1 else zc)
                out = _mc_chunk(filt, model, m0, P0, None, data, us, hz, b_in, record_every, T)
            else:
                s = pad(jnp.asarray(seeds, dtype=jnp.int64), lo, hi)
                out = _mc_chunk(filt, model, m0, P0, s, None, us, hz, b_in, record_every, T)
            parts.append({k: np.asarray(v)[: hi - lo] for k, v in out.items()})
        per_filter[label] = ModelMcRuns(**{k: np.concatenate([p[k] for p in parts]) for k in parts[0]})
    wall = time.perf_counter() - t0
    n_rec = -(-T // record_every)
    rec = np.minimum((np.arange(n_rec) + 1) * record_every - 1, T - 1)
    return ModelMcResult(
        filters=tuple(flt),
        seeds=seeds,
        steps=T,
        burn_in=burn_in,
        record_steps=rec,
        meas_dims=tuple(o.dim for o in model.observations),
        tangent_dim=int(P0.shape[0]),
        per_filter=per_filter,
        info=dict(chunk=chunk, chunks=n_chunks, wall_s=wall),
    )
