"""``fit``: minimise a loss of a parameter pytree with an optax optimiser (Adam by default),
training only a chosen subset (STYLE.md Sec. 6)."""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optax
from jaxtyping import Array, Float

from ._params import constrain

__all__ = ["FitResult", "fit", "default_optimizer"]


class FitResult(eqx.Module):
    """What :func:`fit` returns.

    Attributes:
        params: the parameters with the lowest loss seen (the loss is deterministic, so the
            best iterate is kept rather than the last one, which Adam's momentum may have
            carried past the minimum); same structure as the input, the fixed leaves are the
            input's arrays, unchanged.
        values: ``constrain(params)`` (e.g. standard deviations).
        final_params: the parameters after the last step.
        best_step: index into ``loss_history`` of ``params``.
        loss_history: ``(steps + 1,)``: the loss at the start and after each step (NaN where
            the filter failed; that step's update was discarded).
        rejected: how many steps were discarded (non-finite loss or gradient).
        seconds: wall time of the optimisation, compilation included.
    """

    params: Any
    values: Any
    final_params: Any
    loss_history: Float[Array, " K"]
    best_step: int = eqx.field(static=True)
    rejected: int = eqx.field(static=True)
    seconds: float = eqx.field(static=True)


def default_optimizer(learning_rate: float = 0.1, steps: int = 50) -> optax.GradientTransformation:
    """Adam with a cosine-decaying step size (``learning_rate`` -> ``learning_rate / 10`` over
    ``steps``), after clipping the global gradient norm to 1e6 (a guard against the rare huge
    gradient at a bad start). In log space ``learning_rate = 0.1`` moves a standard deviation by
    up to about 10% per step."""
    lr, n = float(learning_rate), float(max(int(steps), 1))

    def schedule(count):  # optax.cosine_decay_schedule(lr, n, alpha=0.1), written dtype-explicit
        frac = jnp.minimum(jnp.asarray(count, dtype=float) / n, 1.0)
        return lr * (0.1 + 0.9 * 0.5 * (1.0 + jnp.cos(jnp.pi * frac)))

    return optax.chain(optax.clip_by_global_norm(1e6), optax.adam(schedule))


@eqx.filter_jit
def _step(trainable, fixed, opt_state, data, loss_fn, optimizer):
    def loss_of(tr):
        return loss_fn(eqx.combine(tr, fixed), data)

    loss, grads = eqx.filter_value_and_grad(loss_of)(trainable)
    # optax mixes int32 step counts with floats (Adam's bias correction); allow that here even
    # when the caller runs with jax_numpy_dtype_promotion="strict" (jaxnav's tests do).
    with jax.numpy_dtype_promotion("standard"):
        updates, new_state = optimizer.update(grads, opt_state, trainable)
    new_trainable = eqx.apply_updates(trainable, updates)
    finite = jnp.isfinite(loss) & jnp.all(
        jnp.stack([jnp.all(jnp.isfinite(g)) for g in jax.tree_util.tree_leaves(grads)])
    )
    # A step with a non-finite loss or gradient is discarded: parameters and optimiser state
    # stay as they were.
    keep = lambda new, old: jax.tree_util.tree_map(lambda a, b: jnp.where(finite, a, b), new, old)
    return loss, keep(new_trainable, trainable), keep(new_state, opt_state), finite


@eqx.filter_jit
def _loss_only(params, data, loss_fn):
    return loss_fn(params, data)


def fit(
    loss_fn: Callable[[Any, Any], Any],
    params: Any,
    data: Any,
    *,
    trainable: Any = None,
    optimizer: optax.GradientTransformation | None = None,
    steps: int = 50,
    progress: bool = True,
    desc: str = "fit",
) -> FitResult:
    """Minimise ``loss_fn(params, data)`` over the trainable leaves of ``params``.

    Args:
        loss_fn: a pure scalar function ``(params, data) -> loss``, e.g.
            ``functools.partial(negative_log_likelihood_of_data, ...)``; passed to ``jax.jit``
            as a static argument (keep the same object to reuse the compilation).
        params: a pytree (typically a dict of :class:`Positive`); only its inexact-array leaves
            can train.
        data: the pytree of arrays the loss needs (traced, not baked into the compilation).
        trainable: a filter spec (a pytree of bools like ``params``, e.g. from
            :func:`trainable_mask`); ``None`` trains every inexact-array leaf. Leaves marked
            ``False`` are returned bit-identical.
        optimizer: an optax ``GradientTransformation``; default :func:`default_optimizer`
            (Adam, learning rate 0.1 with cosine decay over ``steps``).
        steps: optimiser steps.
        progress: show a tqdm bar with the current loss.

    Returns:
        A :class:`FitResult`. Nothing is mutated.
    """
    from tqdm.auto import tqdm

    steps = int(steps)
    if steps < 0:
        raise ValueError(f"`jaxnav.learn.fit(..., steps=...)` must be >= 0; got {steps}.")
    if trainable is None:
        trainable = jax.tree_util.tree_map(eqx.is_inexact_array, params)
    if not any(jax.tree_util.tree_leaves(trainable)):
        raise ValueError("`jaxnav.learn.fit(..., trainable=...)` selects no parameter to train.")
    optimizer = default_optimizer(steps=steps) if optimizer is None else optimizer
    tr, fixed = eqx.partition(params, trainable)
    with jax.numpy_dtype_promotion("standard"):
        opt_state = optimizer.init(eqx.filter(tr, eqx.is_inexact_array))
    history, rejected = [], 0
    best, best_loss, best_step = tr, np.inf, 0
    t0 = time.perf_counter()
    bar = tqdm(range(steps), disable=not progress, desc=desc, unit="step")
    for k in bar:
        loss, new_tr, opt_state, ok = _step(tr, fixed, opt_state, data, loss_fn, optimizer)
        history.append(float(loss))  # the loss at `tr`, before this step's update
        if np.isfinite(history[-1]) and history[-1] < best_loss:
            best, best_loss, best_step = tr, history[-1], k
        tr = new_tr
        rejected += int(not bool(ok))
        bar.set_postfix(loss=f"{history[-1]:.6g}")
    bar.close()
    final = eqx.combine(tr, fixed)
    history.append(float(_loss_only(final, data, loss_fn)))
    if np.isfinite(history[-1]) and history[-1] < best_loss:
        best, best_step = tr, steps
    params = eqx.combine(best, fixed)
    return FitResult(
        params=params,
        values=constrain(params),
        final_params=final,
        loss_history=jnp.asarray(np.asarray(history)),
        best_step=best_step,
        rejected=rejected,
        seconds=time.perf_counter() - t0,
    )
