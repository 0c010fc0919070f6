"""The Rauch-Tung-Striebel smoother on any filter of this package: a forward pass of the filter
(:func:`filter_scan`; with blocks a scan of :func:`filter_step`), then a backward recursion
that uses each filter's own prediction (:meth:`AbstractFilter.smoothing_predict`): the
extended RTS smoother for the EKF, the sigma-point (cubature, unscented) RTS smoothers for the
others (Särkkä 2013, "Bayesian Filtering and Smoothing", Theorem 8.2 / Eq. 8.6 and Alg. 9.3,
with its non-additive, augmented form in Ch. 9).

Memory: with ``block=B`` the forward pass keeps only the filter state (mean, covariance, gate
counts) at the start of each block of ``B`` steps; the backward pass visits the blocks in
reverse, re-runs the filter over each block from its stored state (the same arithmetic and the
same gating decisions) and smooths it, so that at most ``T / B + B`` steps of covariances are
held (also in reverse-mode differentiation: both passes are checkpointed per block).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Bool, Float, Int

from .._linalg import cholesky, mm, mv, symmetrize
from .._model import Model
from ._filters import AbstractFilter
from ._run import _is_concrete, check_inputs, describe_health
from ._scan import (
    HEALTH_CHOLESKY,
    HEALTH_NONFINITE,
    HEALTH_OK,
    Save,
    clean_inputs,
    filter_scan,
    filter_step,
)

__all__ = ["MomentSequence", "SmootherResult", "rts_smoother"]


class MomentSequence(eqx.Module):
    """Per-step means and covariances (what :func:`rts_smoother` keeps without ``save``).

    Attributes:
        mean: ``(K, n)`` states of ``model.space``.
        cov: ``(K, d, d)`` covariances in the tangent space.
    """

    mean: Float[Array, "K n"]
    cov: Float[Array, "K d d"]


class SmootherResult(eqx.Module):
    """Output of :func:`rts_smoother` for ``T`` steps, ``K`` of them kept (``K = T`` with
    ``every=1``).

    Attributes:
        smoothed: the smoothed moments ``p(x_k | z_1:T)`` of the kept steps: a
            :class:`MomentSequence` (``mean (K, n)``, ``cov (K, d, d)``), or with ``save`` the
            stacked ``save(mean, cov)`` outputs.
        filtered: the filter's moments ``p(x_k | z_1:k)`` (after step ``k``'s updates) of the
            same steps, in the same form.
        steps: ``(K,)`` the indices of the kept steps.
        log_likelihood: the filter's ``log p(z_1:T)`` (as :func:`jaxnav.run_filter`).
        health: the OR of the bit masks of every step of both passes (0: healthy;
            :func:`jaxnav.describe_health`); the backward pass sets ``HEALTH_CHOLESKY`` where
            ``P-`` (or the factor of ``P``, ``Q`` in the prediction) is not positive definite
            and ``HEALTH_NONFINITE`` where a smoothed value is not finite.
        gate_count: ``(J,)`` consecutive gate rejections at the end of the forward pass.
    """

    smoothed: Any
    filtered: Any
    steps: Int[Array, " K"]
    log_likelihood: Float[Array, ""]
    health: Int[Array, ""]
    gate_count: Int[Array, " J"]

    @property
    def ok(self) -> Bool[Array, ""]:
        """True when every step of both passes is healthy."""
        return self.health == HEALTH_OK


def _tree_blocks(tree, n: int, B: int):
    """Every leaf as ``(n, B, ...)`` (its length is ``n * B``)."""
    return jax.tree_util.tree_map(lambda x: x.reshape((n, B) + x.shape[1:]), tree)


def _tree_pad(tree, pad: int):
    """Every leaf with its last row repeated ``pad`` times (valid inputs for the padded
    steps, whose results are discarded)."""
    return jax.tree_util.tree_map(lambda x: jnp.concatenate([x, jnp.repeat(x[-1:], pad, axis=0)]), tree)


def _rts_step(filt: AbstractFilter, model: Model, m, P, u_next, m_s_next, P_s_next):
    """One backward step from the filtered ``m_k, P_k``, the input ``u_{k+1}`` of the next
    step and the smoothed ``m^s_{k+1}, P^s_{k+1}`` (Särkkä 2013, Theorem 8.2, Eq. 8.6; the
    sigma-point form Alg. 9.3). Returns ``(m^s_k, P^s_k, health)``.

    On a manifold this is first order: ``m^s_{k+1} [-] m^-_{k+1}`` is taken in the chart at
    ``m^-_{k+1}``, and ``P^s_{k+1}`` (in the chart at ``m^s_{k+1}``) is used there as it is,
    without transporting it between the charts.
    """
    space = model.space
    # m^-_{k+1}, P^-_{k+1} and D_{k+1} = C = Cov(x_k, x^-_{k+1}), by the filter's own predict
    # (Alg. 9.3: the predicted moments and the cross-covariance of the points).
    m_p, P_p, C, ok_p = filt.smoothing_predict(model, m, P, u_next)
    L, ok_l = cholesky(P_p)
    # G_k = D_{k+1} [P^-_{k+1}]^-1 (Eq. 8.6: G_k = P_k A^T [P^-_{k+1}]^-1): G^T by a Cholesky
    # solve with P^-_{k+1} = L L^T, no inverse.
    G = jax.scipy.linalg.cho_solve((L, True), C.T).T
    # m^s_k = m_k [+] G_k (m^s_{k+1} [-] m^-_{k+1})  (Eq. 8.6, Alg. 9.3).
    m_s = space.retract(m, mv(G, space.difference(m_s_next, m_p)))
    # P^s_k = P_k + G_k (P^s_{k+1} - P^-_{k+1}) G_k^T  (Eq. 8.6, Alg. 9.3), symmetrised.
    P_s = symmetrize(P + mm(mm(G, P_s_next - P_p), G.T))
    finite = jnp.isfinite(jnp.sum(m_s) + jnp.sum(P_s))
    health = (jnp.where(finite, 0, HEALTH_NONFINITE) | jnp.where(ok_p & ok_l, 0, HEALTH_CHOLESKY)).astype(
        jnp.int32
    )
    return m_s, P_s, health


def _backward(filt, model, carry, ms, Ps, us_next, ks, T: int):
    """The backward recursion over the steps ``ks`` (with filtered ``ms``, ``Ps`` and inputs
    ``us_next`` of the following steps), from ``carry``, the smoothed moments of the step
    after the last one (the covariance as the filter carries it: a factor for the square-root
    filters, whose step is their ``sqrt_rts_step``). Steps ``k >= T - 1`` (the last step;
    padding) keep the filtered moments: ``p(x_{T-1} | z_1:T)`` is the filter's. Returns the
    carry and, per step, ``(m^s, P^s, health)``."""

    def body(c, x):
        m, P, u, k = x
        last = k >= T - 1
        if filt.carries_factor():  # square-root filters: the carry holds the factor L^s
            m_s, L_s, L, ok = filt.sqrt_rts_step(model, m, P, u, *c)
            finite = jnp.isfinite(jnp.sum(m_s) + jnp.sum(L_s))
            h = (jnp.where(finite, 0, HEALTH_NONFINITE) | jnp.where(ok, 0, HEALTH_CHOLESKY)).astype(jnp.int32)
            m_s, L_s = jnp.where(last, m, m_s), jnp.where(last, L, L_s)
            P_s = jnp.where(last, P, filt.cov_from_carry(L_s))
            return (m_s, L_s), (m_s, P_s, jnp.where(last, 0, h))
        m_s, P_s, h = _rts_step(filt, model, m, P, u, *c)
        m_s, P_s = jnp.where(last, m, m_s), jnp.where(last, P, P_s)
        h = jnp.where(last, 0, h)
        return (m_s, P_s), (m_s, P_s, h)

    return jax.lax.scan(body, carry, (ms, Ps, us_next, ks), reverse=True)


def _keep(mean, cov, loc, save):
    """The moments at the local indices ``loc`` (static; all of them when ``None``), as kept."""
    if loc is not None:
        mean, cov = mean[loc], cov[loc]
    return (mean, cov) if save is None else jax.vmap(save)(mean, cov)


@eqx.filter_jit
def _rts(filt, model, m0, P0, zs, us, has_z, Rs, block, save, every, throw):
    zs, Rs = clean_inputs(model, zs, has_z, Rs)
    T = int(has_z[0].shape[0])
    # The input of step k + 1 for each step k (the last step's entry is not used).
    us_next = jax.tree_util.tree_map(lambda a: jnp.concatenate([a[1:], a[-1:]]), us)
    n_aligned = T // every  # kept steps every - 1, 2 every - 1, ... (then T - 1 if T % every)

    if block is None or block >= T:
        fwd = filter_scan(
            filt, model, m0, P0, zs, us, has_z, Rs, save=Save(fn=lambda out, _: (out.mean, out.cov))
        )
        ms, Ps = fwd.saved
        m_T, P_T, ll, health, gates = fwd.mean, fwd.cov, fwd.log_likelihood, fwd.health, fwd.gate_count
        _, (m_s, P_s, hs) = _backward(
            filt, model, (m_T, filt.carry_from_cov(P_T)), ms, Ps, us_next, jnp.arange(T), T
        )
        loc = None if every == 1 else np.arange(every - 1, T, every)
        smoothed, filtered = _keep(m_s, P_s, loc, save), _keep(ms, Ps, loc, save)
    else:
        # Blocks of B steps; the last one padded to B with steps that change nothing (their
        # inputs are copies of the last step's, their results discarded), so that every block
        # runs the same code.
        B = block
        n_blk = -(-T // B)
        pad = n_blk * B - T
        valid = jnp.arange(n_blk * B) < T
        zs_p, us_p, Rs_p = _tree_pad((zs, us, Rs), pad)
        xs = (zs_p, us_p, tuple(jnp.concatenate([h, jnp.zeros(pad, bool)]) for h in has_z), Rs_p)
        blocks = _tree_blocks((xs, valid, _tree_pad(us_next, pad), jnp.arange(n_blk * B)), n_blk, B)

        def fstep(state, x):
            m, P, g, ll, health = state
            (z, u, h, R), v = x
            out = filter_step(filt, model, m, P, z, u, h, R, g)
            new = (out.mean, out.cov, out.gate_count, ll + out.log_likelihood, health | out.health)
            new = jax.tree_util.tree_map(lambda a, b: jnp.where(v, a, b), new, state)
            return new, (new[0], filt.cov_from_carry(new[1]))  # a covariance (square-root: L L^T)

        @jax.checkpoint
        def forward_block(state, blk):  # keeps only the state at the start of the block
            (part, v, _, _) = blk
            end, _ = jax.lax.scan(lambda c, x: (fstep(c, x)[0], None), state, (part, v))
            return end, state

        J = len(model.observations)
        state0 = (
            m0,
            filt.carry_from_cov(P0),
            jnp.zeros(J, jnp.int32),
            jnp.zeros((), m0.dtype),
            jnp.zeros((), jnp.int32),
        )
        (m_T, P_T, gates, ll, health), starts = jax.lax.scan(forward_block, state0, blocks)
        P_T = filt.cov_from_carry(P_T)
        loc = None if every == 1 else np.arange(every - 1, B, every)  # B % every == 0

        @jax.checkpoint
        def backward_block(c, x):  # the filter again over the block, then the recursion
            start, (part, v, u_nx, ks) = x
            _, (ms, Ps) = jax.lax.scan(fstep, start, (part, v))
            c, (m_s, P_s, hs) = _backward(filt, model, c, ms, Ps, u_nx, ks, T)
            out = (_keep(m_s, P_s, loc, save), _keep(ms, Ps, loc, save))
            return c, (out, jnp.bitwise_or.reduce(hs))

        _, ((smoothed, filtered), hs) = jax.lax.scan(
            backward_block, (m_T, filt.carry_from_cov(P_T)), (starts, blocks), reverse=True
        )
        # (n_blk, B / every, ...) -> the kept steps before T (the padding dropped).
        smoothed, filtered = jax.tree_util.tree_map(
            lambda a: a.reshape((-1,) + a.shape[2:])[:n_aligned], (smoothed, filtered)
        )
    if T % every:  # the last step, kept as well: smoothed = filtered there
        last = _keep(m_T[None], P_T[None], None, save)
        smoothed, filtered = (
            jax.tree_util.tree_map(lambda a, b: jnp.concatenate([a, b]), x, last)
            for x in (smoothed, filtered)
        )
    if save is None:
        smoothed, filtered = MomentSequence(*smoothed), MomentSequence(*filtered)
    steps = np.arange(every - 1, T, every)
    if T % every:
        steps = np.append(steps, T - 1)
    health = (health | jnp.bitwise_or.reduce(hs)).astype(jnp.int32)
    result = SmootherResult(
        smoothed=smoothed,
        filtered=filtered,
        steps=jnp.asarray(steps),
        log_likelihood=ll,
        health=health,
        gate_count=gates,
    )
    if throw:
        result = eqx.error_if(
            result,
            health != HEALTH_OK,
            "`jaxnav.rts_smoother`: a step became unhealthy (non-finite values or a covariance "
            "that is not positive definite); pass throw=False and inspect `result.health`.",
        )
    return result


def rts_smoother(
    filt: AbstractFilter,
    model: Model,
    m0: ArrayLike,
    P0: ArrayLike,
    zs: Any,
    us: Any = None,
    has_z: Any = None,
    *,
    Rs: Any = None,
    block: int | None = None,
    save: Callable | None = None,
    every: int = 1,
    throw: bool = True,
) -> SmootherResult:
    """Rauch-Tung-Striebel smoothing: the moments of ``p(x_k | z_1:T)`` for every step.

    The forward pass is :func:`jaxnav.run_filter`'s filter (the same steps, gating and
    likelihood); the backward recursion (Särkkä 2013, Eq. 8.6 and Alg. 9.3), from the filtered
    ``m_k, P_k`` of step ``k`` (after its updates) and the prediction to step ``k + 1`` with
    ``us[k + 1]`` made again by the filter itself (:meth:`AbstractFilter.smoothing_predict`:
    ``m-``, ``P-`` and ``C = Cov(x_k, x_{k+1}^-)``), is::

        G_k   = C [P-_{k+1}]^-1                                   (Cholesky solve)
        m^s_k = m_k [+] G_k (m^s_{k+1} [-] m-_{k+1})
        P^s_k = P_k + G_k (P^s_{k+1} - P-_{k+1}) G_k^T

    with ``m^s_{T-1}, P^s_{T-1}`` the filtered moments of the last step. The EKF gives the
    extended RTS smoother (``C = P F^T``), the sigma-point filters the cubature / unscented RTS
    smoothers (``C = sum_i wc_i dX_i dY_i^T``; the augmented filters with the points of
    ``N([m; 0], blkdiag(P, Q))``). For a linear-Gaussian model all of them are the exact RTS
    smoother. On a manifold (``model.space``) the recursion is first order: the smoothed
    covariance of step ``k + 1`` is used in the chart of ``m-_{k+1}`` without being transported
    between the charts (docs/design.md, "The smoother").

    Args:
        filt, model, m0, P0, zs, us, has_z, Rs, throw: as for :func:`jaxnav.run_filter`
            (several observations as tuples, per-step ``Rs``, gating).
        block: ``None`` keeps the filtered moments of every step; ``B`` (an integer >= 1)
            keeps only the filter state at the start of each block of ``B`` steps and re-runs
            the filter over each block in the backward pass (about one more forward pass):
            memory ``T / B + B`` steps of covariances instead of ``T``, the same results (when
            ``B`` does not divide ``T`` the last block is padded with steps that are
            discarded).
        save: ``save(mean (n,), cov (d, d)) -> pytree``, applied to the smoothed and to the
            filtered moments of each kept step (e.g. the mean and ``sqrt(diag(cov))``);
            ``None`` keeps both moments (:class:`MomentSequence`).
        every: keep the steps ``every - 1, 2 every - 1, ...`` and the last one (a divisor of
            ``block``).

    Returns:
        A :class:`SmootherResult`.

    Pure; works under ``jax.jit``, ``jax.vmap`` (over runs, with ``throw=False``) and
    ``jax.grad`` (reverse mode through both passes).
    """
    if block is not None and (
        isinstance(block, bool) or not isinstance(block, (int, np.integer)) or block < 1
    ):
        raise ValueError(f"`jaxnav.rts_smoother(block=...)` must be None or an integer >= 1; got {block!r}.")
    if isinstance(every, bool) or not isinstance(every, (int, np.integer)) or every < 1:
        raise ValueError(f"`jaxnav.rts_smoother(every=...)` must be an integer >= 1; got {every!r}.")
    if block is not None and block % every:
        raise ValueError(
            f"`jaxnav.rts_smoother(block=...)` must be a multiple of every = {every}; got {block}."
        )
    if save is not None and not callable(save):
        raise ValueError(
            f"`jaxnav.rts_smoother(save=...)` must be None or a function save(mean, cov); got {save!r}."
        )
    block = None if block is None else int(block)
    every = int(every)
    model, m0, P0, zs, us, has_z, Rs, _ = check_inputs(filt, model, m0, P0, zs, us, has_z, Rs)
    if throw and _is_concrete(m0, P0, zs, us, has_z, Rs, model):
        # Eager: run without the in-graph check and say on the host what failed.
        result = _rts(filt, model, m0, P0, zs, us, has_z, Rs, block, save, every, False)
        code = int(result.health)
        if code != HEALTH_OK:
            raise eqx.EquinoxRuntimeError(
                f"`jaxnav.rts_smoother`: a step became unhealthy ({describe_health(code)}); pass "
                "throw=False and inspect `result.health`."
            )
        return result
    return _rts(filt, model, m0, P0, zs, us, has_z, Rs, block, save, every, throw)
