"""A fusion boundary for XLA:CPU: compute a function of many elementwise outputs once.

XLA:CPU fuses elementwise work into one loop per output and, when a shared intermediate can be
fused into every consumer, it is duplicated into each of them: a step with ten outputs that all
depend on the same rotation and Earth terms evaluates those terms ten times per element.
``jax.lax.optimization_barrier`` does not prevent this on CPU (it is expanded before fusion).
A conditional is a boundary that XLA keeps: its operands and results are materialised.
:func:`stage` runs ``fn`` as the taken branch of a ``lax.cond`` on a predicate that is always
true but that XLA cannot fold, and that stays unbatched under ``vmap`` (a batched predicate
would turn the conditional into a select of both branches).
``benchmarks/probes/bench_staging.py`` measures the Monte-Carlo engine with and without the stages.
"""

from __future__ import annotations

import contextlib

import jax
import jax.numpy as jnp
from jax import custom_batching

__all__ = ["stage", "staging", "all_of"]

_ENABLED = True


@contextlib.contextmanager
def staging(enabled: bool):
    """Trace :func:`stage` calls as boundaries (``True``, the default) or inline them
    (``False``: one XLA computation, as without staging) inside the block; read when a function
    is traced, so for A/B measurements (``benchmarks/probes/bench_staging.py``) only."""
    global _ENABLED
    old, _ENABLED = _ENABLED, bool(enabled)
    try:
        yield
    finally:
        _ENABLED = old


@custom_batching.custom_vmap
def _true(x):
    """True, computed from ``x`` so that XLA cannot fold it: ``x == x or x != x`` holds for every
    float, NaN included."""
    x = jnp.ravel(x)[0].astype(float)
    return (x == x) | (x != x)


@_true.def_vmap
def _true_vmap(axis_size, in_batched, x):
    del axis_size, in_batched
    return _true(jnp.ravel(x)[0]), False  # unbatched: the conditional survives vmap


@custom_batching.custom_vmap
def all_of(pred):
    """``pred`` (a boolean scalar) for one run; under ``vmap``, whether it holds for every
    member of the batch, unbatched, so that a ``lax.cond`` on it stays a conditional (one
    branch computed for the whole batch) instead of becoming a select of both branches."""
    return pred


@all_of.def_vmap
def _all_of_vmap(axis_size, in_batched, pred):
    del axis_size, in_batched
    return all_of(jnp.all(pred)), False


def _poison(shape):
    return jnp.full(shape.shape, jnp.nan if jnp.issubdtype(shape.dtype, jnp.inexact) else 0, shape.dtype)


def stage(fn, *args):
    """``fn(*args)``, compiled as a computation of its own (module docstring): its inputs and
    outputs are materialised, and the work inside is not duplicated into the consumers of its
    outputs. Differentiable and vmap-able like ``fn``.

    The conditional's other branch (never taken: the predicate is always true) returns NaNs of
    the output shapes, so that it costs nothing to compile."""
    if not _ENABLED:
        return fn(*args)
    leaf = jnp.asarray(jax.tree_util.tree_leaves(args)[0])
    jfn = jax.jit(fn)  # traced once: the shapes below and the branch share jit's trace cache
    out = jax.eval_shape(jfn, *args)
    return jax.lax.cond(
        _true(jax.lax.stop_gradient(leaf)), jfn, lambda *_: jax.tree_util.tree_map(_poison, out), *args
    )
