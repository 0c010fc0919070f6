"""The negative innovation log-likelihood of one or several sequences, with bounded gradient
memory (a chunked, checkpointed scan).

For a Gaussian filter the prediction-error decomposition gives the marginal likelihood of the
measurements (Särkkä 2013, Ch. 12: the energy function of the Kalman filter and of its
Gaussian-filter approximations; Harvey 1990, Sec. 3.4)::

    -log p(z_1:T | theta) ~= sum_k 1/2 [ nu_k^T S_k^-1 nu_k + log det(2 pi S_k) ],
    nu_k = z_k - z_hat_k,   S_k = Cov[z_k | z_1:k-1]

over the steps with a measurement, ``nu_k`` and ``S_k`` from the filter's update. It is a
pure function of the parameters, differentiable end to end (jaxnav's filters are).

Memory: reverse-mode differentiation of a ``lax.scan`` keeps something per step: its residuals
(for the ACKF of the 22-state INS, tens of kB per step; 20,000 steps of a 400 s 50 Hz run:
gigabytes), or, as :func:`jaxnav.filters.filter_scan` rematerialises each step, the step's
carry ``(m, P)`` and inputs. The scan here runs over chunks of ``chunk_size`` steps, each chunk
under ``jax.checkpoint``: the backward pass stores the ``(m, P)`` at each chunk boundary and
recomputes one chunk at a time, so memory grows like ``T / c + c`` steps instead of ``T`` for
about one more forward pass of compute (Griewank & Walther 2008, ch. 12).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Float, Int

from .._model import Model
from ..filters import AbstractFilter, clean_inputs, dense_updates, filter_scan
from ..filters._run import _structure_checks
from ._params import constrain

__all__ = ["Sequence", "negative_log_likelihood", "sequence_log_likelihood", "sequence_statistics"]

DEFAULT_CHUNK = 200


class Sequence(eqx.Module):
    """One measurement sequence and its prior (the data of :func:`negative_log_likelihood`).

    Attributes:
        m0: prior mean ``(n,)`` before the first predict.
        P0: prior covariance ``(d, d)`` (tangent space).
        zs: measurements ``(T, m)``; rows without a measurement are ignored (may hold NaN). A
            tuple with one entry per observation for a model with several (as ``run_filter``).
        us: per-step inputs, a pytree with leading axis ``T``, or ``None``.
        has_z: ``(T,)`` booleans (default all True).
        Rs: optional per-step measurement covariances ``(T, m, m)`` replacing the model's ``R``
            (e.g. a receiver's per-epoch std); ``None`` uses the model's ``R``, which is then
            what gets learned.
        weight: optional ``(T,)`` weights of the step log-likelihoods (default 1). A weight of 0
            on the first steps leaves a start-up transient out of the loss (the filter still runs
            through it): the loss is then the likelihood of the later measurements given the
            earlier ones.
    """

    m0: Float[Array, " n"]
    P0: Float[Array, "d d"]
    zs: Any
    us: Any = None
    has_z: Any = None
    Rs: Any = None
    weight: Float[Array, " T"] | None = None
    dense: bool = eqx.field(static=True, default=False)

    def __init__(
        self,
        m0: ArrayLike | tuple | list,
        P0: ArrayLike,
        zs: Any,
        us: Any = None,
        has_z: Any = None,
        Rs: Any = None,
        weight: ArrayLike | None = None,
    ):
        self.m0 = jnp.asarray(m0, dtype=float)
        self.P0 = jnp.asarray(P0, dtype=float)
        bare = not isinstance(zs, (tuple, list))
        zt = tuple(jnp.asarray(z, dtype=float) for z in ((zs,) if bare else zs))
        for j, z in enumerate(zt):
            if z.ndim != 2:
                name = "zs" if bare else f"zs[{j}]"
                raise ValueError(
                    f"`jaxnav.learn.Sequence({name}=...)` must have shape (T, m); got {z.shape}."
                )
        T = zt[0].shape[:1]
        if has_z is None:
            ht = tuple(jnp.ones(T, dtype=bool) for _ in zt)
        else:
            ht = tuple(jnp.asarray(h) for h in ((has_z,) if bare else has_z))
        for j, h in enumerate(ht):
            if h.dtype != jnp.bool_ or h.shape != T or len(ht) != len(zt):
                name = "has_z" if bare else f"has_z[{j}]"
                raise ValueError(
                    f"`jaxnav.learn.Sequence({name}=...)` must be booleans of shape "
                    f"{T}; got {h.dtype} {h.shape}."
                )
        if Rs is None:
            Rt = (None,) * len(zt)
        else:
            Rt = tuple(None if R is None else jnp.asarray(R, dtype=float) for R in ((Rs,) if bare else Rs))
        for j, (R, z) in enumerate(zip(Rt, zt)):
            if R is not None and R.shape != z.shape + z.shape[1:]:
                name = "Rs" if bare else f"Rs[{j}]"
                raise ValueError(
                    f"`jaxnav.learn.Sequence({name}=...)` must have shape "
                    f"{z.shape + z.shape[1:]}; got {R.shape}."
                )
        unwrap = (lambda t: t[0]) if bare else (lambda t: t)
        # has_z omitted (a measurement on every step; read before the default becomes an array):
        # the loss's scan then selects its updates instead of branching (faster gradients)
        self.dense = dense_updates(has_z)
        self.zs, self.has_z, self.Rs = unwrap(zt), unwrap(ht), unwrap(Rt)
        self.us = jax.tree_util.tree_map(jnp.asarray, us)
        self.weight = None if weight is None else jnp.asarray(weight, dtype=float)
        if self.weight is not None and self.weight.shape != T:
            raise ValueError(
                f"`jaxnav.learn.Sequence(weight=...)` must have shape {T}; got {self.weight.shape}."
            )


def _scan(filt, model, seq: Sequence, chunk_size):
    """Sum of the (weighted) step log-likelihoods and OR of the health flags of one sequence:
    :func:`jaxnav.filters.filter_scan` keeping nothing per step, checkpointed in chunks."""
    zs, Rs = clean_inputs(model, seq.zs, seq.has_z, seq.Rs)

    def weighted(acc, out, w):
        return acc + w * out.log_likelihood

    res = filter_scan(
        filt,
        model,
        seq.m0,
        seq.P0,
        zs,
        seq.us,
        seq.has_z,
        Rs,
        aux=seq.weight,
        save=None,
        accumulate=None if seq.weight is None else weighted,
        acc0=None if seq.weight is None else jnp.zeros(()),
        checkpoint=chunk_size,
        select_updates=seq.dense,
    )
    ll = res.log_likelihood if seq.weight is None else res.acc
    return ll, res.health


def _scan_stats(filt, model, seq: Sequence):
    """As :func:`_scan` (no checkpointing: forward only), also folding the NIS sum and the
    number of applied updates per observation."""
    zs, Rs = clean_inputs(model, seq.zs, seq.has_z, seq.Rs)
    J = len(model.observations)
    T = int(jax.tree_util.tree_leaves(seq.has_z)[0].shape[0])
    aux = jnp.ones(T) if seq.weight is None else seq.weight

    def fold(acc, out, w):
        ll, nis, n = acc
        used = out.has_z & ~out.rejected
        return (ll + w * out.log_likelihood, nis + jnp.where(used, out.nis, 0.0), n + used.astype(nis.dtype))

    res = filter_scan(
        filt,
        model,
        seq.m0,
        seq.P0,
        zs,
        seq.us,
        seq.has_z,
        Rs,
        aux=aux,
        save=None,
        accumulate=fold,
        acc0=(jnp.zeros(()), jnp.zeros(J), jnp.zeros(J)),
    )
    ll, nis, n = res.acc
    return ll, res.health, nis, n


def sequence_statistics(
    params: Any,
    model_fn: Callable[[Any], Model],
    filt: AbstractFilter,
    data: Sequence | tuple | list,
) -> dict:
    """The forward-only statistics of :func:`negative_log_likelihood` at ``params``, summed over
    the sequences of ``data``: ``loss`` (NaN where the filter became unhealthy), ``health``
    (OR of the bit masks), ``nis_sum`` and ``nis_count`` ``(J,)`` per observation of the model
    (applied updates; mean NIS = ``nis_sum / nis_count``, expected: the observation's
    dimension). Not jitted and not checkpointed (no gradient memory needed): meant to be
    ``jax.vmap`` ed over parameter sets inside a jitted function (finite differences,
    :func:`jaxnav.learn.minimize_lbfgs`)."""
    model = model_fn(constrain(params))
    tot = None
    for seq in _sequences(data):
        _check(filt, model, seq)
        ll, bad, nis, n = _scan_stats(filt, model, seq)
        tot = (ll, bad, nis, n) if tot is None else (tot[0] + ll, tot[1] | bad, tot[2] + nis, tot[3] + n)
    ll, bad, nis, n = tot
    return dict(loss=jnp.where(bad == 0, -ll, jnp.nan), health=bad, nis_sum=nis, nis_count=n)


def _check(filt, model, seq):
    if not isinstance(seq, Sequence):
        raise ValueError(
            "`jaxnav.learn.negative_log_likelihood(..., data=...)` must be a "
            f"jaxnav.learn.Sequence or a tuple of them; got {type(seq).__name__}."
        )
    if not isinstance(model, Model):
        raise ValueError(
            "`jaxnav.learn.negative_log_likelihood(..., model_fn=...)` must return a "
            f"jaxnav.Model; got {type(model).__name__}."
        )
    bare = not isinstance(seq.zs, tuple)
    tup = (lambda x: (x,)) if bare else tuple
    J = len(model.observations)
    if len(tup(seq.zs)) != J:
        raise ValueError(
            f"`jaxnav.learn.Sequence(zs=...)` must have one entry per observation of "
            f"the model ({J}); got {len(tup(seq.zs))}."
        )
    _structure_checks(filt, model, seq.m0, seq.P0, tup(seq.zs), seq.us, tup(seq.has_z), bare)


def _sequences(data) -> tuple:
    return tuple(data) if isinstance(data, (tuple, list)) else (data,)


@eqx.filter_jit
def sequence_log_likelihood(
    params: Any,
    model_fn: Callable[[Any], Model],
    filt: AbstractFilter,
    data: Sequence | tuple | list,
    *,
    chunk_size: int | None = DEFAULT_CHUNK,
) -> tuple[Float[Array, " B"], Int[Array, " B"]]:
    """Per-sequence innovation log-likelihoods ``(B,)`` and health bit masks ``(B,)`` (0:
    healthy; see :func:`jaxnav.describe_health`). Arguments as in
    :func:`negative_log_likelihood`."""
    model = model_fn(constrain(params))
    lls, bads = [], []
    for seq in _sequences(data):
        _check(filt, model, seq)
        ll, bad = _scan(filt, model, seq, chunk_size)
        lls.append(ll)
        bads.append(bad)
    return jnp.stack(lls), jnp.stack(bads)


@eqx.filter_jit
def negative_log_likelihood(
    params: Any,
    model_fn: Callable[[Any], Model],
    filt: AbstractFilter,
    data: Sequence | tuple | list,
    *,
    chunk_size: int | None = DEFAULT_CHUNK,
) -> Float[Array, ""]:
    """``-sum log N(z_k; z_hat_k, S_k)`` over the updates of every sequence in ``data``
    (prediction-error decomposition; Särkkä 2013, Ch. 12), as a pure function of ``params``.

    Args:
        params: any pytree of parameters; :class:`Positive` nodes are replaced by their values
            (:func:`constrain`) before ``model_fn`` sees them.
        model_fn: ``values -> jaxnav.Model``, e.g. ``lambda v: eqx.tree_at(lambda m: (m.Q, m.R),
            base, (jnp.diag(v["q"] ** 2), jnp.diag(v["r"] ** 2)))``. A function or an
            ``eqx.Module`` (its arrays are traced, so changing them does not recompile).
        filt: any jaxnav filter (``jaxnav.EKF()``, ``jaxnav.CKF(augmented=True)``, ...).
        data: a :class:`Sequence` or a tuple of them (the losses add up; sequences may differ in
            length).
        chunk_size: steps per checkpointed chunk (static); gradient memory grows like
            ``T / chunk_size + chunk_size`` steps. ``None``: one plain scan (keeps every step's
            carry and inputs).

    Returns:
        The scalar loss; NaN where the filter became unhealthy on any sequence (a lost
        factorisation or a non-finite value), so that an optimiser can reject the step.

    The gradient is ``eqx.filter_grad(negative_log_likelihood)(params, ...)``. Jitted; a second
    call with arrays of the same shapes does not recompile.
    """
    lls, bads = sequence_log_likelihood(params, model_fn, filt, data, chunk_size=chunk_size)
    nll = -jnp.sum(lls)
    return jnp.where(jnp.all(bads == 0), nll, jnp.nan)
