"""``run_filter``: predict/update over a whole sequence in one ``lax.scan``."""

from __future__ import annotations

from typing import Any

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Bool, Float, Int

from .._model import Model
from ._filters import AbstractFilter, SigmaPointFilter

__all__ = ["FilterResult", "run_filter", "HEALTH_OK", "HEALTH_NONFINITE", "HEALTH_CHOLESKY",
           "HEALTH_INNOVATION", "describe_health", "filter_step", "clean_inputs"]

# Per-step health flags (a bit mask): 0 means the step is fine.
HEALTH_OK = 0
HEALTH_NONFINITE = 1  # a mean or covariance entry is NaN or infinite
HEALTH_CHOLESKY = 2  # the Cholesky factor of P (or of Q, P-) failed: not positive definite
HEALTH_INNOVATION = 4  # the update failed: S (or, plain filters, P-) is not positive definite
_HEALTH_TEXT = {
    HEALTH_NONFINITE: "non-finite mean or covariance",
    HEALTH_CHOLESKY: "covariance not positive definite (Cholesky failed)",
    HEALTH_INNOVATION: "update failed: innovation (or predicted) covariance not positive definite",
}


def describe_health(code: int) -> str:
    """Human-readable text of a health code, e.g. ``describe_health(result.health[k])``."""
    code = int(code)
    if code == HEALTH_OK:
        return "ok"
    return "; ".join(text for bit, text in _HEALTH_TEXT.items() if code & bit)


class FilterResult(eqx.Module):
    """Output of :func:`run_filter` for a sequence of ``T`` steps.

    Attributes:
        mean: filtered means ``(T, n)`` (after the update where there is one).
        cov: filtered covariances ``(T, d, d)`` (tangent space).
        pred_mean: predicted means ``(T, n)``.
        pred_cov: predicted covariances ``(T, d, d)``.
        innovation: ``z_k - z_hat_k`` ``(T, m)``; zero on steps without a measurement.
        innovation_cov: ``S_k`` ``(T, m, m)``; zero on steps without a measurement.
        step_log_likelihood: ``log N(z_k; z_hat_k, S_k)`` ``(T,)``; zero without a measurement.
        log_likelihood: the sum of ``step_log_likelihood``.
        has_z: which steps were updated ``(T,)``.
        health: per-step bit mask ``(T,)``; 0 is healthy (see :func:`describe_health`).
    """

    mean: Float[Array, "T n"]
    cov: Float[Array, "T d d"]
    pred_mean: Float[Array, "T n"]
    pred_cov: Float[Array, "T d d"]
    innovation: Float[Array, "T m"]
    innovation_cov: Float[Array, "T m m"]
    step_log_likelihood: Float[Array, " T"]
    log_likelihood: Float[Array, ""]
    has_z: Bool[Array, " T"]
    health: Int[Array, " T"]

    @property
    def ok(self) -> Bool[Array, ""]:
        """True when every step is healthy."""
        return jnp.all(self.health == HEALTH_OK)


def _is_concrete(*xs) -> bool:
    return not any(isinstance(leaf, jax.core.Tracer) for leaf in jax.tree_util.tree_leaves(xs))


def _not_finite(xp, M):
    return ~xp.all(xp.isfinite(M))


def _not_symmetric(xp, M):
    return xp.max(xp.abs(M - M.T)) > 1e-9 * xp.maximum(1.0, xp.max(xp.abs(M)))


def _not_pd(xp, M):
    if xp is np:
        try:
            np.linalg.cholesky(0.5 * (M + M.T))
        except np.linalg.LinAlgError:
            return True
        return False
    return ~jnp.all(jnp.isfinite(jnp.linalg.cholesky(0.5 * (M + M.T))))


def _not_psd(xp, M):
    return xp.min(xp.linalg.eigvalsh(0.5 * (M + M.T))) < -1e-10 * xp.maximum(1.0, xp.max(xp.abs(M)))


def _value_checks(filt, model: Model, m0, P0, zs, has_z):
    """Tier-2 checks: ValueError on concrete inputs, ``eqx.error_if`` under a transformation.

    Returns ``(m0, P0, zs, Q, R)``, carrying the ``error_if`` checks when traced.
    """
    aug = isinstance(filt, SigmaPointFilter) and filt.augmented
    a_P0, a_Q, a_R = "`jaxnav.run_filter(..., P0=...)`", "`jaxnav.Model(Q=...)`", "`jaxnav.Model(R=...)`"
    checks = [  # (index into args, predicate, message)
        (0, _not_finite, "`jaxnav.run_filter(..., m0=...)` must be finite."),
        (1, _not_finite, f"{a_P0} must be finite."),
        (1, _not_symmetric, f"{a_P0} must be symmetric."),
        (1, _not_pd, f"{a_P0} must be positive definite."),
        (3, _not_finite, f"{a_Q} must be finite."),
        (3, _not_symmetric, f"{a_Q} must be symmetric."),
        (3, _not_pd, f"{a_Q} must be positive definite for an augmented filter, which draws "
         "sigma points from it.") if aug else (3, _not_psd, f"{a_Q} must be positive semi-definite."),
        (4, _not_finite, f"{a_R} must be finite."),
        (4, _not_symmetric, f"{a_R} must be symmetric."),
        (4, _not_pd, f"{a_R} must be positive definite."),
        (2, lambda xp, z: xp.any(has_z & ~xp.all(xp.isfinite(z), axis=1)),
         "`jaxnav.run_filter(..., zs=...)` has non-finite entries on steps where `has_z` is "
         "True; mark those steps has_z=False."),
    ]
    args = [m0, P0, zs, model.Q, model.R]
    if _is_concrete(args, has_z):
        np_args = [np.asarray(a) for a in args]
        has_z = np.asarray(has_z)
        with np.errstate(all="ignore"):
            for i, pred, msg in checks:
                if pred(np, np_args[i]):
                    raise ValueError(msg)
        return tuple(args)
    for i, pred, msg in checks:
        args[i] = eqx.error_if(args[i], pred(jnp, args[i]), msg)
    return tuple(args)


def _structure_checks(filt, model: Model, m0, P0, zs, us, has_z):
    """Tier-1 checks (shapes, at trace time): ValueError naming the argument."""
    if not isinstance(filt, AbstractFilter):
        raise ValueError(f"`jaxnav.run_filter(filt, ...)` must be a jaxnav filter; got {filt!r}.")
    if not isinstance(model, Model):
        raise ValueError(f"`jaxnav.run_filter(..., model, ...)` must be a jaxnav.Model; got {model!r}.")
    if m0.ndim != 1:
        raise ValueError(f"`jaxnav.run_filter(..., m0=...)` must have shape (n,); got {m0.shape}.")
    n = m0.shape[0]
    d = model.space.tangent_dim(n)
    if P0.shape != (d, d):
        raise ValueError(
            f"`jaxnav.run_filter(..., P0=...)` must have shape ({d}, {d}) for a state of size {n}; "
            f"got {P0.shape}.")
    m = model.meas_dim
    if zs.ndim != 2 or zs.shape[1] != m or zs.shape[0] == 0:
        raise ValueError(
            f"`jaxnav.run_filter(..., zs=...)` must have shape (T, {m}) with T >= 1 (m from Model.R); "
            f"got {zs.shape}.")
    T = zs.shape[0]
    if has_z.shape != (T,):
        raise ValueError(f"`jaxnav.run_filter(..., has_z=...)` must have shape ({T},) like zs; "
                         f"got {has_z.shape}.")
    for leaf in jax.tree_util.tree_leaves(us):
        if jnp.ndim(leaf) == 0 or jnp.shape(leaf)[0] != T:
            raise ValueError(
                f"every leaf of `jaxnav.run_filter(..., us=...)` needs a leading time axis of "
                f"length {T}; got a leaf of shape {jnp.shape(leaf)}.")
    u0 = jax.tree_util.tree_map(lambda a: a[0], us)
    q = model.noise_dim
    if model.additive_noise and q != d:
        raise ValueError(f"`jaxnav.Model(additive_noise=True)` needs Q of the tangent size ({d}, {d}); "
                         f"got {model.Q.shape}.")
    x_out = jax.eval_shape(model.f, m0, jnp.zeros(q), u0)
    if getattr(x_out, "shape", None) != (n,):
        raise ValueError(
            f"`jaxnav.Model.f(x, w, u)` must return shape ({n},) for x {m0.shape}, w ({q},); "
            f"got {getattr(x_out, 'shape', x_out)}.")
    z_out = jax.eval_shape(model.h, m0)
    if getattr(z_out, "shape", None) != (m,):
        raise ValueError(f"`jaxnav.Model.h(x)` must return shape ({m},) like Model.R; "
                         f"got {getattr(z_out, 'shape', z_out)}.")


def run_filter(
    filt: AbstractFilter,
    model: Model,
    m0: ArrayLike,
    P0: ArrayLike,
    zs: ArrayLike,
    us: Any = None,
    has_z: ArrayLike | None = None,
    *,
    Rs: ArrayLike | None = None,
    throw: bool = True,
) -> FilterResult:
    """Run a filter over ``T`` steps.

    Step ``k`` predicts with ``us[k]`` (``f(x, w, us[k])``), then, where ``has_z[k]``, updates
    with ``zs[k]``. Steps without a measurement (multi-rate sensors, missing fixes) only
    predict; their ``zs`` rows are ignored and may hold NaN.

    Args:
        filt: ``jaxnav.EKF()``, ``jaxnav.CKF(augmented=...)``, ``jaxnav.UKF(...)``, ...
        model: the :class:`jaxnav.Model`.
        m0: prior mean ``(n,)`` before the first predict.
        P0: prior covariance ``(d, d)`` (tangent space; ``d = n`` for Euclidean models).
        zs: measurements ``(T, m)``.
        us: per-step inputs, a pytree whose leaves have a leading axis ``T``; or ``None``.
        has_z: ``(T,)`` booleans, default all True.
        Rs: optional per-step measurement covariances ``(T, m, m)`` replacing ``model.R``
            (e.g. a receiver's per-epoch standard deviations); rows where ``has_z`` is False
            are ignored.
        throw: raise (an ``EquinoxRuntimeError``) if any step is unhealthy (non-finite values, a
            failed Cholesky). With ``throw=False`` the run completes and ``result.health`` says
            which steps failed; use that under ``vmap`` for Monte Carlo.

    Returns:
        A :class:`FilterResult`.

    Works under ``jax.jit``, ``jax.vmap`` (over runs) and ``jax.grad`` (of
    ``result.log_likelihood`` with respect to ``Q``, ``R``, ``m0``, ``P0`` or model arrays).
    """
    m0 = jnp.asarray(m0, dtype=float)
    P0 = jnp.asarray(P0, dtype=float)
    zs = jnp.asarray(zs, dtype=float)
    us = jax.tree_util.tree_map(jnp.asarray, us)
    if has_z is None:
        has_z = jnp.ones(zs.shape[:1], dtype=bool)
    has_z = jnp.asarray(has_z)
    if has_z.dtype != jnp.bool_:
        raise ValueError(f"`jaxnav.run_filter(..., has_z=...)` must be booleans; got {has_z.dtype}.")
    _structure_checks(filt, model, m0, P0, zs, us, has_z)
    m0, P0, zs, Q, R = _value_checks(filt, model, m0, P0, zs, has_z)
    model = eqx.tree_at(lambda mo: (mo.Q, mo.R), model, (Q, R))
    if Rs is not None:
        Rs = _check_Rs(jnp.asarray(Rs, dtype=float), zs.shape, has_z)
    return _run_filter(filt, model, m0, P0, zs, us, has_z, Rs, throw)


def _check_Rs(Rs, zs_shape, has_z):
    T, m = zs_shape
    if Rs.shape != (T, m, m):
        raise ValueError(f"`jaxnav.run_filter(..., Rs=...)` must have shape ({T}, {m}, {m}); "
                         f"got {Rs.shape}.")
    msg = ("`jaxnav.run_filter(..., Rs=...)` must be finite, symmetric and positive definite on "
           "steps where `has_z` is True.")
    Rsym = 0.5 * (Rs + jnp.swapaxes(Rs, 1, 2))
    L = jnp.linalg.cholesky(jnp.where(has_z[:, None, None], Rsym, jnp.eye(m)[None]))
    asym = jnp.max(jnp.abs(Rs - jnp.swapaxes(Rs, 1, 2)), axis=(1, 2)) > 1e-9 * jnp.maximum(
        1.0, jnp.max(jnp.abs(Rs), axis=(1, 2)))
    bad = jnp.any(has_z & (~jnp.all(jnp.isfinite(L), axis=(1, 2)) | asym))
    if _is_concrete(Rs, has_z):
        if bool(bad):
            raise ValueError(msg)
        return Rs
    return eqx.error_if(Rs, bad, msg)


def filter_step(filt: AbstractFilter, model: Model, m, P, z, u, has_z, R_k=None):
    """One recursion of :func:`run_filter`: predict with ``u``, then update with ``z`` if
    ``has_z`` (a traced boolean; ``lax.cond``), with ``R_k`` replacing ``model.R`` if given.

    The building block for custom scans (Monte-Carlo metrics accumulated on the fly, a
    checkpointed likelihood): returns ``(m_f, P_f, m_p, P_p, nu, S, ll, health)`` with the
    filtered and predicted moments, the innovation and its covariance (zeros without an
    update), the step log-likelihood and the health bit mask.
    """
    m_dim = model.meas_dim
    m_p, P_p, cache, ok_p = filt.predict(model, m, P, u)
    model_k = model if R_k is None else eqx.tree_at(lambda mo: mo.R, model, R_k)

    def with_update(_):
        return filt.update(model_k, m_p, P_p, cache, z)

    def without_update(_):
        zero = jnp.zeros((), m_p.dtype)
        return (m_p, P_p, jnp.zeros(m_dim), jnp.zeros((m_dim, m_dim)), zero, jnp.array(True))

    m_f, P_f, nu, S, ll, ok_u = jax.lax.cond(has_z, with_update, without_update, None)
    # One fused reduction: a NaN or inf anywhere makes the sum non-finite.
    finite = jnp.isfinite(jnp.sum(m_f) + jnp.sum(P_f) + ll)
    health = (
        jnp.where(finite, 0, HEALTH_NONFINITE)
        | jnp.where(ok_p, 0, HEALTH_CHOLESKY)
        | jnp.where(ok_u, 0, HEALTH_INNOVATION)
    ).astype(jnp.int32)
    return m_f, P_f, m_p, P_p, nu, S, ll, health


def clean_inputs(model: Model, zs, has_z, Rs):
    """Zero the measurement rows without an update (NaN there never reaches a gradient) and
    put identities in their ``Rs``; as :func:`run_filter` does before its scan."""
    zs = jnp.where(has_z[:, None], zs, 0.0)
    if Rs is not None:
        Rs = jnp.where(has_z[:, None, None], Rs, jnp.eye(model.meas_dim)[None])
    return zs, Rs


@eqx.filter_jit
def _run_filter(filt, model, m0, P0, zs, us, has_z, Rs, throw):
    zs, Rs = clean_inputs(model, zs, has_z, Rs)

    def step(carry, inp):
        m, P = carry
        z, u, has, R_k = inp
        m_f, P_f, m_p, P_p, nu, S, ll, health = filter_step(filt, model, m, P, z, u, has, R_k)
        return (m_f, P_f), (m_f, P_f, m_p, P_p, nu, S, ll, health)

    _, (ms, Ps, mps, Pps, nus, Ss, lls, health) = jax.lax.scan(step, (m0, P0),
                                                                (zs, us, has_z, Rs))
    result = FilterResult(
        mean=ms, cov=Ps, pred_mean=mps, pred_cov=Pps, innovation=nus, innovation_cov=Ss,
        step_log_likelihood=lls, log_likelihood=jnp.sum(lls), has_z=has_z, health=health,
    )
    if throw:
        result = eqx.error_if(
            result, jnp.any(health != HEALTH_OK),
            "`jaxnav.run_filter`: the filter became unhealthy (non-finite values or a covariance "
            "that is not positive definite); pass throw=False and inspect `result.health`.",
        )
    return result
