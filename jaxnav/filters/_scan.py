"""The one filtering loop: :func:`filter_step` (one predict and the step's updates) and
:func:`filter_scan` (``lax.scan`` over time, keeping what the caller asks for).

``run_filter`` (everything per step), the noise-learning loss (only the log-likelihood, with
checkpointing), the Monte-Carlo engine (per-step error sums against a truth, a record every
k-th step) and navigation all run on :func:`filter_scan`; only what they keep differs, as with
diffrax's ``SaveAt(fn=...)`` and ``RecursiveCheckpointAdjoint(checkpoints=...)``.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, Bool, Float, Int

from .._model import Model
from ._filters import AbstractFilter

__all__ = [
    "StepOutput",
    "filter_step",
    "Save",
    "ScanResult",
    "filter_scan",
    "clean_inputs",
    "dense_updates",
    "HEALTH_OK",
    "HEALTH_NONFINITE",
    "HEALTH_CHOLESKY",
    "HEALTH_INNOVATION",
]

# Per-step health flags (a bit mask): 0 means the step is fine.
HEALTH_OK = 0
HEALTH_NONFINITE = 1  # a mean or covariance entry is NaN or infinite
HEALTH_CHOLESKY = 2  # the Cholesky factor of P (or of Q, P-) failed: not positive definite
HEALTH_INNOVATION = 4  # the update failed: S (or, plain filters, P-) is not positive definite


class StepOutput(eqx.Module):
    """What one recursion of :func:`filter_step` produces.

    Attributes:
        mean, cov: filtered mean ``(n,)`` and covariance ``(d, d)`` (after the step's updates).
        pred_mean, pred_cov: the predicted moments.
        innovation: ``z - z_hat`` per observation (zeros without an update): a tuple with one
            ``(m_j,)`` entry per observation of the model.
        innovation_cov: ``S`` per observation (zeros without an update), ``(m_j, m_j)`` each.
        log_likelihood: the sum over the step's applied updates of ``log N(z; z_hat, S)``.
        has_z: which observations had a measurement, ``(J,)`` booleans.
        nis: ``nu^T S^-1 nu`` per observation ``(J,)`` (zero without a measurement).
        rejected: ``(J,)`` measurements refused by the observation's gate (not applied).
        gate_count: ``(J,)`` consecutive rejections so far (the gate's memory).
        health: the bit mask (0: healthy; :func:`jaxnav.describe_health`).
    """

    mean: Float[Array, " n"]
    cov: Float[Array, "d d"]
    pred_mean: Float[Array, " n"]
    pred_cov: Float[Array, "d d"]
    innovation: tuple
    innovation_cov: tuple
    log_likelihood: Float[Array, ""]
    has_z: Bool[Array, " J"]
    nis: Float[Array, " J"]
    rejected: Bool[Array, " J"]
    gate_count: Int[Array, " J"]
    health: Int[Array, ""]


def _as_tuple(x, n: int) -> tuple:
    """Per-observation values as a tuple (the one-observation form passes them bare)."""
    if isinstance(x, (tuple, list)):
        return tuple(x)
    return (x,) * n if x is None else (x,)


def filter_step(
    filt: AbstractFilter, model: Model, m, P, z, u, has_z, R_k=None, gate_count=None, select: bool = False
) -> StepOutput:
    """One recursion: predict with ``u``, then apply each observation ``j`` of the model, in
    order, where ``has_z[j]`` (a traced boolean; ``lax.cond``) with ``R_k[j]`` replacing its
    ``R`` if given. ``z``, ``has_z``, ``R_k`` are tuples with one entry per observation (bare
    values for a one-observation model).

    An augmented filter's update reuses the predict's propagated points (paper Sec. 3.3) if no
    earlier update of this step changed the state; otherwise it draws fresh points from the
    current ``N(m, P)``, as a plain filter does.

    Gating (:class:`jaxnav.Observation` ``gate``): a measurement whose NIS exceeds the gate's
    chi-square quantile is not applied (state, covariance and likelihood as without it) unless
    ``gate_count[j]`` (its consecutive rejections so far, default 0) has reached ``gate_reset``;
    then it is applied with the prior covariance inflated by NIS / threshold, so that the filter
    can follow a true jump.

    ``select`` (static): compute each update on every step and keep it where ``has_z`` (a
    select) instead of branching (``lax.cond``). The same results; under reverse-mode
    differentiation a conditional in the scan costs more than the update of a small model
    (its residuals pass through both branches), so dense measurements differentiate faster
    this way, while sparse ones (an update every tenth step) run faster with the branch.

    ``P`` and the returned ``cov``/``pred_cov`` are what the filter carries: the covariance,
    or for a square-root filter (``filt.carries_factor()``) its lower Cholesky factor
    (:func:`filter_scan` converts at its ends).
    """
    obs_all = model.observations
    J = len(obs_all)
    zs, hs, Rs = _as_tuple(z, J), _as_tuple(has_z, J), _as_tuple(R_k, J)
    if not len(zs) == len(hs) == len(Rs) == J:
        raise ValueError(
            f"`jaxnav.filter_step`: the model has {J} observation(s); got "
            f"{len(zs)} measurement(s), {len(hs)} has_z and {len(Rs)} R."
        )
    m_p, P_p, cache, ok_p = filt.predict(model, m, P, u)
    m_c, P_c = m_p, P_p
    updated = jnp.array(False)
    ok_u = jnp.array(True)
    ll = jnp.zeros((), m_p.dtype)
    counts = jnp.zeros(J, jnp.int32) if gate_count is None else jnp.asarray(gate_count, jnp.int32)
    nus, Ss, nis_all, rej_all, cnt_all = [], [], [], [], []
    for j, (obs, z_j, h_j, R_j) in enumerate(zip(obs_all, zs, hs, Rs)):
        obs = obs.bind(u)  # h(x, u) for an observation that uses the step input
        R_use = obs.R if R_j is None else R_j
        md = obs.dim

        def fresh(args, obs=obs, R_use=R_use):
            mm_, PP_, zz = args
            return filt.update(model, obs, mm_, PP_, None, zz, R_use)

        def cached(args, obs=obs, R_use=R_use):
            mm_, PP_, zz = args
            return filt.update(model, obs, mm_, PP_, cache, zz, R_use)

        if cache is None:
            apply = fresh
        elif not nus:  # the first observation: nothing can have changed the state yet
            apply = cached
        else:

            def apply(args, fresh=fresh, cached=cached, updated=updated):
                return jax.lax.cond(updated, fresh, cached, args)

        def skip(args, md=md):
            mm_, PP_, _ = args
            zero = jnp.zeros((), mm_.dtype)
            return mm_, PP_, jnp.zeros(md), jnp.zeros((md, md)), zero, zero, jnp.array(True)

        if select:
            # Both computed, one kept (the rows without a measurement are finite: clean_inputs).
            o_a, o_s = apply((m_c, P_c, z_j)), skip((m_c, P_c, z_j))
            m_u, P_u, nu, S, ll_j, nis_j, ok_j = jax.tree_util.tree_map(
                lambda a, b: jnp.where(h_j, a, b), o_a, o_s
            )
        else:
            m_u, P_u, nu, S, ll_j, nis_j, ok_j = jax.lax.cond(h_j, apply, skip, (m_c, P_c, z_j))
        thr = obs.gate_threshold()
        if thr is None:
            accept = jnp.array(True)
            count = counts[j]
        else:
            over = nis_j > thr
            forced = jnp.array(False) if obs.gate_reset is None else counts[j] >= obs.gate_reset
            accept = ~over | forced
            if obs.gate_reset is not None:
                # A forced acceptance re-opens the filter: the prior covariance is inflated by
                # NIS / threshold (fading memory; Bar-Shalom et al. 2001, Sec. 11.7) so that the
                # measurement is consistent with it, and the update uses fresh points.
                def inflated(args, fresh=fresh, thr=thr):
                    mm_, PP_, zz, nis0 = args
                    return fresh((mm_, filt.scale_carry(PP_, nis0 / thr), zz))

                def keep(args, out=(m_u, P_u, nu, S, ll_j, nis_j, ok_j)):
                    return out

                m_u, P_u, nu, S, ll_j, _, ok_j = jax.lax.cond(
                    h_j & forced & over, inflated, keep, (m_c, P_c, z_j, nis_j)
                )
            count = jnp.where(h_j, jnp.where(accept, 0, counts[j] + 1), counts[j])
            m_u = jnp.where(accept, m_u, m_c)
            P_u = jnp.where(accept, P_u, P_c)
            ll_j = jnp.where(accept, ll_j, 0.0)
        m_c, P_c = m_u, P_u
        nus.append(nu)
        Ss.append(S)
        nis_all.append(nis_j)
        rej_all.append(h_j & ~accept)
        cnt_all.append(count)
        ll = ll + ll_j
        ok_u = ok_u & ok_j
        updated = updated | (h_j & accept)
    # One fused reduction: a NaN or inf anywhere makes the sum non-finite.
    finite = jnp.isfinite(jnp.sum(m_c) + jnp.sum(P_c) + ll)
    health = (
        jnp.where(finite, 0, HEALTH_NONFINITE)
        | jnp.where(ok_p, 0, HEALTH_CHOLESKY)
        | jnp.where(ok_u, 0, HEALTH_INNOVATION)
    ).astype(jnp.int32)
    return StepOutput(
        mean=m_c,
        cov=P_c,
        pred_mean=m_p,
        pred_cov=P_p,
        innovation=tuple(nus),
        innovation_cov=tuple(Ss),
        log_likelihood=ll,
        has_z=jnp.stack([jnp.asarray(h) for h in hs]),
        nis=jnp.stack(nis_all),
        rejected=jnp.stack(rej_all),
        gate_count=jnp.stack(cnt_all),
        health=health,
    )


def dense_updates(has_z: Any) -> bool:
    """Whether ``has_z`` says "a measurement on every step" without values: ``None``, or a
    tuple of ``None`` (the defaults). Those runs select their updates in :func:`filter_scan`
    (``select_updates``), which differentiates faster than the branch; a given ``has_z`` keeps
    the branch, so that the compiled function does not depend on its values (no recompile for
    another ``has_z`` of the same shape)."""
    hs = tuple(has_z) if isinstance(has_z, (tuple, list)) else (has_z,)
    return all(h is None for h in hs)


def clean_inputs(model: Model, zs, has_z, Rs):
    """Zero the measurement rows without an update (NaN there never reaches a gradient) and put
    identities in their ``Rs``; per observation (tuples, or bare values for one)."""
    J = len(model.observations)
    bare = not isinstance(zs, (tuple, list))
    zt, ht, Rt = _as_tuple(zs, J), _as_tuple(has_z, J), _as_tuple(Rs, J)
    zo = tuple(jnp.where(h[:, None], z, 0.0) for z, h in zip(zt, ht))
    Ro = tuple(
        None if R is None else jnp.where(h[:, None, None], R, jnp.eye(o.dim)[None])
        for R, h, o in zip(Rt, ht, model.observations)
    )
    if bare:
        return zo[0], Ro[0]
    return zo, Ro


class Save(eqx.Module):
    """What :func:`filter_scan` keeps per step.

    Args:
        fn: ``fn(out: StepOutput, aux) -> pytree`` stored per kept step (``aux``: that step's
            slice of the ``aux`` input); ``None`` keeps the whole :class:`StepOutput`.
        every: keep every ``every``-th step (steps ``every - 1, 2 every - 1, ...``, and the last
            step of a shorter final block); ``fn`` is evaluated only there.
    """

    fn: Callable | None = eqx.field(static=True, default=None)
    every: int = eqx.field(static=True, default=1)

    def __check_init__(self):
        if not (isinstance(self.every, int) and self.every >= 1):
            raise ValueError(f"`jaxnav.Save(every=...)` must be an integer >= 1; got {self.every!r}.")


class ScanResult(eqx.Module):
    """What :func:`filter_scan` returns.

    Attributes:
        mean, cov: the state after the last step.
        saved: the kept values, with a leading axis over the kept steps (``None`` without
            ``save``).
        acc: the final value of the ``accumulate`` carry (``None`` without it).
        log_likelihood: the sum of the step log-likelihoods.
        health: the OR of the step health masks.
        gate_count: ``(J,)`` consecutive gate rejections at the end (to continue a run).
    """

    mean: Array
    cov: Array
    saved: Any
    acc: Any
    log_likelihood: Array
    health: Array
    gate_count: Array


# Whether filter_scan rematerialises each step in the reverse pass (jax.checkpoint around the
# step; read when a function is traced; benchmarks/probes/bench_grad_remat.py switches it off
# for its A/B).
_REMAT_STEPS = True


def _grouped(fn, carry, xs, T: int, g: int, wrap=lambda f: f):
    """Apply ``fn(carry, group)`` over consecutive groups of ``g`` items of ``xs`` (leading axis
    ``T``) with ``lax.scan``; a final shorter group is applied on its own. Returns the carry and
    the outputs stacked over the groups."""
    n, r = divmod(T, g)
    body = wrap(fn)
    ys = None
    if n:
        head = jax.tree_util.tree_map(lambda a: a[: n * g].reshape((n, g) + a.shape[1:]), xs)
        carry, ys = jax.lax.scan(body, carry, head)
    if r:
        tail = jax.tree_util.tree_map(lambda a: a[n * g :], xs)
        carry, y = body(carry, tail)
        y = jax.tree_util.tree_map(lambda a: a[None], y)
        ys = y if ys is None else jax.tree_util.tree_map(lambda a, b: jnp.concatenate([a, b]), ys, y)
    return carry, ys


def filter_scan(
    filt: AbstractFilter,
    model: Model,
    m0: Array,
    P0: Array,
    zs: Any,
    us: Any,
    has_z: Any,
    Rs: Any = None,
    *,
    aux: Any = None,
    save: Save | None = Save(),
    accumulate: Callable | None = None,
    acc0: Any = None,
    checkpoint: int | None = None,
    gate_count0: Any = None,
    select_updates: bool = False,
) -> ScanResult:
    """Run ``filt`` over ``T`` steps in one ``lax.scan`` and keep what is asked for.

    Inputs are as for :func:`jaxnav.run_filter` (already checked and cleaned: rows without a
    measurement finite); ``aux`` is any pytree with leading axis ``T`` handed to ``save.fn``
    and ``accumulate`` (e.g. the truth, for errors computed on the fly).

    Args:
        save: what to keep per step (:class:`Save`); ``None``: nothing per step.
        accumulate: ``accumulate(acc, out: StepOutput, aux) -> acc``, folded over the steps
            from ``acc0`` (statistics that must not be stored per step).
        checkpoint: steps per ``jax.checkpoint`` ed chunk (a multiple of ``save.every``):
            reverse-mode memory then grows like ``T / checkpoint + checkpoint`` steps instead of
            ``T``, for about one more forward pass (Griewank & Walther 2008, ch. 12).
        gate_count0: ``(J,)`` gate rejections carried in from an earlier part of the run
            (``ScanResult.gate_count``); default zeros.
        select_updates: :func:`filter_step`'s ``select`` (static; the same results): for
            gradients of runs with a measurement on every step (:func:`dense_updates`).

    Not jitted itself (callers jit the whole computation); pure and differentiable.
    """
    T = int(jax.tree_util.tree_leaves(has_z)[0].shape[0])
    every = 1 if save is None else save.every
    if checkpoint is not None and (checkpoint < 1 or checkpoint % every):
        raise ValueError(
            f"`jaxnav.filter_scan(checkpoint=...)` must be a positive multiple of "
            f"save.every = {every}; got {checkpoint}."
        )
    keep = None if save is None else (save.fn or (lambda out, a: out))
    xs = (zs, us, has_z, Rs, aux)

    J = len(model.observations)

    def step(carry, x):
        m, P, ll, health, gates, acc = carry
        z, u, h, R, a = x
        out = filter_step(filt, model, m, P, z, u, h, R, gates, select=select_updates)
        P_next = out.cov
        if filt.carries_factor():  # the square-root filters: kept values are covariances
            out = eqx.tree_at(
                lambda o: (o.cov, o.pred_cov),
                out,
                (filt.cov_from_carry(out.cov), filt.cov_from_carry(out.pred_cov)),
            )
        if accumulate is not None:
            acc = accumulate(acc, out, a)
        return (
            (out.mean, P_next, ll + out.log_likelihood, health | out.health, out.gate_count, acc),
            (out, a),
        )

    if _REMAT_STEPS:
        # Reverse mode recomputes each step from its carry instead of storing the step's
        # residuals (Griewank & Walther 2008, ch. 12, with one step per checkpoint): on CPU the
        # per-step writes and reads of dozens of small residual arrays cost more than a second
        # evaluation of a small model's step (docs/results/gradients.md). Without
        # differentiation nothing changes (the forward program is the same).
        step = jax.checkpoint(step, prevent_cse=False)

    g0 = jnp.zeros(J, jnp.int32) if gate_count0 is None else jnp.asarray(gate_count0, jnp.int32)
    carry0 = (m0, filt.carry_from_cov(P0), jnp.zeros((), m0.dtype), jnp.zeros((), jnp.int32), g0, acc0)

    if every == 1:

        def unit(carry, x):
            carry, (out, a) = step(carry, x)
            return carry, (None if keep is None else keep(out, a))

        def over_units(carry, part):  # a chunk of single steps
            return jax.lax.scan(unit, carry, part)
    else:
        # jit's trace cache: the kept output's shape (eval_shape) and the inner scan's body
        # share one trace of the step (docs/design.md, "Trace once"); XLA inlines the call.
        jstep = jax.jit(step)

        def block(carry, blk):  # every steps; keep only the last one's output
            x0 = jax.tree_util.tree_map(lambda a: a[0], blk)
            out0, a0 = jax.eval_shape(lambda c, x: jstep(c, x)[1], carry, x0)
            last0 = jax.tree_util.tree_map(lambda s: jnp.zeros(s.shape, s.dtype), (out0, a0))

            def inner(c, x):
                c2, last = jstep(c[0], x)
                return (c2, last), None

            (carry, (out, a)), _ = jax.lax.scan(inner, (carry, last0), blk)
            return carry, keep(out, a)

        def over_units(carry, part):
            n = int(jax.tree_util.tree_leaves(part[2])[0].shape[0])
            return _grouped(block, carry, part, n, every)

    if checkpoint is None or checkpoint >= T:
        if every == 1:
            carry, saved = jax.lax.scan(unit, carry0, xs)
        else:
            carry, saved = _grouped(block, carry0, xs, T, every)
    else:
        n_full, r = divmod(T, checkpoint)
        ck = jax.checkpoint(over_units)
        head = jax.tree_util.tree_map(
            lambda a: a[: n_full * checkpoint].reshape((n_full, checkpoint) + a.shape[1:]), xs
        )
        carry, saved = jax.lax.scan(ck, carry0, head)
        saved = jax.tree_util.tree_map(lambda a: a.reshape((-1,) + a.shape[2:]), saved)
        if r:
            carry, s_tail = ck(carry, jax.tree_util.tree_map(lambda a: a[n_full * checkpoint :], xs))
            saved = jax.tree_util.tree_map(lambda a, b: jnp.concatenate([a, b]), saved, s_tail)
    m, P, ll, health, gates, acc = carry
    return ScanResult(
        mean=m,
        cov=filt.cov_from_carry(P),
        saved=saved,
        acc=acc,
        log_likelihood=ll,
        health=health,
        gate_count=gates,
    )
