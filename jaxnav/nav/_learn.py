"""Noise learning for the paper's 22-state RTK/MIMU model, on the generic :mod:`jaxnav.learn`:
the parameters of a KF-GINS config (``gnssstd`` and the ``imunoise`` block) as unconstrained
log-stds, the model they build, and one call that learns a chosen subset from a navigation run.

Parameter names are the config's keys; values inside are SI (the units of
:class:`jaxnav.ins.ImuErrorSpec`), and :func:`ins_values_to_kfgins` converts to the file's.
"""

from __future__ import annotations

import dataclasses
import functools
from typing import Any

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jax.flatten_util import ravel_pytree
from jaxtyping import Array, ArrayLike, Float

from .._model import Model
from .._units import DEG_PER_H, DEG_PER_SQRT_H, HOUR, MGAL, MPS_PER_SQRT_H, PPM
from ..filters import AbstractFilter
from ..ins import ImuErrorSpec, ins_model
from ..learn import (
    DEFAULT_CHUNK,
    Positive,
    Sequence,
    constrain,
    default_optimizer,
    fit,
    fit_lbfgs,
    negative_log_likelihood,
    trainable_mask,
)
from ._problem import NavSteps

__all__ = [
    "INS_PARAMS",
    "AID_OBSERVATION",
    "SIGNED_PARAMS",
    "ins_params",
    "InsNoiseModel",
    "ins_values_to_kfgins",
    "InsTuneResult",
    "tune_ins",
    "OutagePlan",
    "outage_sequences",
]

#: Learnable parameters: name -> (meaning, KF-GINS unit, SI value of one KF-GINS unit).
INS_PARAMS: dict[str, tuple[str, str, float]] = {
    "gnssstd": ("GNSS position standard deviation N, E, D", "m", 1.0),
    "arw": ("gyro angle random walk", "deg/sqrt(h)", DEG_PER_SQRT_H),
    "vrw": ("accelerometer velocity random walk", "m/s/sqrt(h)", MPS_PER_SQRT_H),
    "gbstd": ("gyro bias instability (Gauss-Markov sigma)", "deg/h", DEG_PER_H),
    "abstd": ("accelerometer bias instability (Gauss-Markov sigma)", "mGal", MGAL),
    "gsstd": ("gyro scale-factor Gauss-Markov sigma", "ppm", PPM),
    "asstd": ("accelerometer scale-factor Gauss-Markov sigma", "ppm", PPM),
    "corrtime": ("Gauss-Markov correlation time (shared)", "h", HOUR),
    "gnssvelstd": ("GNSS velocity standard deviation N, E, D (aid)", "m/s", 1.0),
    "zuptstd": ("zero-velocity update standard deviation (aid)", "m/s", 1.0),
    "nhcstd": ("non-holonomic constraint standard deviation lateral, vertical (aid)", "m/s", 1.0),
    "timeoffset": ("IMU-GNSS time offset, added to imutimeoffset", "s", 1.0),
}
#: Parameters that are not standard deviations: learned as they are (no log), any sign.
SIGNED_PARAMS = ("timeoffset",)
#: The aids' parameters: name -> the name of the observation whose ``R`` they set.
AID_OBSERVATION = {"gnssvelstd": "velocity", "zuptstd": "zupt", "nhcstd": "nhc"}
_CORE = tuple(k for k in INS_PARAMS if k not in AID_OBSERVATION and k not in SIGNED_PARAMS)


def ins_params(
    spec: ImuErrorSpec,
    gnss_std: ArrayLike | tuple | list,
    transform: str = "log",
    aids: dict | None = None,
    time_offset: float | None = None,
) -> dict:
    """The :data:`INS_PARAMS` of ``spec`` and ``gnss_std`` ([N, E, D] m) as :class:`Positive`
    (per-axis ``(3,)`` arrays; ``corrtime`` a scalar when the spec's four correlation times are
    equal, as in a KF-GINS config, else ``(4,)``), and the aids' std named in ``aids``
    (``{"gnssvelstd": (3,), "zuptstd": scalar, "nhcstd": (2,)}``, m/s; only those given: an aid
    std that is a parameter replaces that aid's per-step ``Rs``). Every value must be > 0 (a
    zero noise cannot be learned in log space and makes the augmented filters' ``Q``
    singular). ``time_offset`` [s] adds ``timeoffset``, a plain (signed) array: a further
    offset of the IMU times (:class:`jaxnav.ins.RtkObservation`)."""
    ct = np.asarray(spec.corr_time)
    corr = ct[0] if np.all(ct == ct[0]) else ct
    si = dict(
        gnssstd=gnss_std,
        arw=spec.arw,
        vrw=spec.vrw,
        gbstd=spec.gb_std,
        abstd=spec.ab_std,
        gsstd=spec.gs_std,
        asstd=spec.as_std,
        corrtime=corr,
    )
    for name, value in (aids or {}).items():
        if name not in AID_OBSERVATION:
            raise ValueError(
                f"`jaxnav.nav.ins_params(aids=...)`: unknown aid parameter {name!r}; "
                f"expected some of {', '.join(AID_OBSERVATION)}."
            )
        si[name] = value
    out = {}
    for name, value in si.items():
        v = (
            jnp.broadcast_to(jnp.asarray(value, dtype=float), (3,))
            if name == "gnssstd"
            else jnp.asarray(value, dtype=float)
        )
        if not bool(jnp.all(v > 0)):
            raise ValueError(
                f"`jaxnav.nav.ins_params`: {name} must be > 0 on every axis to be "
                f"learned in log space; got {np.asarray(v).tolist()} (SI)."
            )
        out[name] = Positive.of(v, transform)
    if time_offset is not None:
        out["timeoffset"] = jnp.asarray(time_offset, dtype=float)
    return out


class InsNoiseModel(eqx.Module):
    """``values -> jaxnav.Model``: the paper's model (:func:`jaxnav.nav.ins_model`) with
    ``Q = diag([vrw, arw, gbstd, abstd, gsstd, asstd]^2)``, correlation time ``corrtime`` and
    ``R = diag(gnssstd^2)`` (used where the data carry no per-epoch ``Rs``); an aid std in the
    values (``gnssvelstd``, ``zuptstd``, ``nhcstd``) sets ``R = diag(std^2)`` of that aid's
    observation.

    Attributes:
        lever_arm: antenna lever arm in the body frame [m].
        ref: chart origin ``[lat, lon, h]`` [rad, rad, m] of the fixes.
        observations: the aiding observations after the position (GNSS velocity, ZUPT, NHC:
            :mod:`jaxnav.ins` ``*Observation``), kept as they are.
    """

    lever_arm: Float[Array, "3"]
    ref: Float[Array, "3"]
    observations: tuple

    def __init__(
        self, lever_arm: ArrayLike | tuple | list, ref: ArrayLike | tuple | list, observations: tuple = ()
    ):
        self.lever_arm = jnp.asarray(lever_arm, dtype=float)
        self.ref = jnp.asarray(ref, dtype=float)
        self.observations = tuple(observations)

    def __call__(self, values: dict) -> Model:
        missing = [k for k in _CORE if k not in values]
        if missing:
            raise ValueError(f"`jaxnav.nav.InsNoiseModel`: missing parameter(s) {missing}.")
        spec = ImuErrorSpec(
            arw=values["arw"],
            vrw=values["vrw"],
            gb_std=values["gbstd"],
            ab_std=values["abstd"],
            gs_std=values["gsstd"],
            as_std=values["asstd"],
            corr_time=values["corrtime"],
        )
        by_obs = {AID_OBSERVATION[k]: values[k] for k in AID_OBSERVATION if k in values}

        def with_r(o):
            if o.name not in by_obs:
                return o
            std = jnp.broadcast_to(jnp.asarray(by_obs[o.name], dtype=float), (o.dim,))
            return eqx.tree_at(lambda ob: ob.R, o, jnp.diag(std**2))

        return ins_model(
            spec,
            self.lever_arm,
            self.ref,
            R=values["gnssstd"],
            observations=tuple(with_r(o) for o in self.observations),
            time_offset=values.get("timeoffset"),
        )


def ins_values_to_kfgins(values: dict) -> dict:
    """SI values (``constrain(params)``) -> KF-GINS units, as plain lists/floats."""
    out = {}
    for name, v in values.items():
        unit = INS_PARAMS[name][2]
        a = np.asarray(v, dtype=float) / unit
        out[name] = (
            float(np.mean(a))
            if name in ("corrtime", "zuptstd", "timeoffset")
            else [float(x) for x in np.ravel(a)]
        )
    return out


class InsTuneResult(eqx.Module):
    """What :func:`tune_ins` returns (values SI; KF-GINS units via :func:`ins_values_to_kfgins`).

    Attributes:
        initial: the starting values.
        values: the learned values (the fixed ones are the starting values, bit-identical).
        params: the learned :class:`Positive` parameters.
        loss_history: loss at the start and after each step (``values`` is the lowest).
        best_step: the index of ``values`` in ``loss_history``.
        trained: the names that were trained.
        rejected: steps discarded because the filter failed.
        seconds: wall time (with ``method="lbfgs"`` the Hessian included).
        method: ``"adam"`` or ``"lbfgs"``.

    With ``method="lbfgs"`` also (else ``None``):

    Attributes:
        se_log: per trained name, the standard error of the log-value (the curvature of the loss
            at the optimum, :func:`jaxnav.learn.curvature_uncertainty`), NaN on the axes that
            are not identified; ``None`` when the Hessian of the identified ones is not
            positive definite (``uncertainty["note"]`` says so).
        uncertainty: ``curvature_uncertainty``'s dict (``hessian`` added; log space, the order
            of ``trained``, axes within a name).
        stats_initial, stats_final: loss, ``nis_sum`` and ``nis_count`` per observation (the
            position first, then the aids) at the start and learned values.
        iterations, evaluations: L-BFGS iterations and batched evaluations (each ``n + 1``
            parameter sets; the Hessian's included in ``evaluations``); converged, message:
            whether it stopped by its tolerances, and why. at_bound: trained names that ended
            on the box bound (a factor 1000 from the start). compiles: how many times the
            batched statistics were traced in this call (1 at most: no recompile across
            iterations; 0 when an earlier call with the same shapes compiled it).
    """

    initial: dict
    values: dict
    params: dict
    loss_history: Float[Array, " K"]
    best_step: int = eqx.field(static=True)
    trained: tuple = eqx.field(static=True)
    rejected: int = eqx.field(static=True)
    seconds: float = eqx.field(static=True)
    method: str = eqx.field(static=True, default="adam")
    se_log: Any = None
    uncertainty: Any = None
    stats_initial: Any = None
    stats_final: Any = None
    iterations: int = eqx.field(static=True, default=0)
    evaluations: int = eqx.field(static=True, default=0)
    converged: bool = eqx.field(static=True, default=False)
    message: str = eqx.field(static=True, default="")
    at_bound: tuple = eqx.field(static=True, default=())
    compiles: int = eqx.field(static=True, default=0)


@dataclasses.dataclass(frozen=True)
class OutagePlan:
    """Artificial GNSS outages for the dead-reckoning objective (:func:`outage_sequences`).

    Attributes:
        length: outage length [s] (the user's, e.g. ``outagelen``).
        recover: fixes used between two outages [s] (the filter re-converges there).
        phases: how many filter runs, each with the schedule shifted by ``(length + recover) /
            phases``, so the outages cover the window evenly.
        settle: no outage starts in the first ``settle`` s (the start-up transient).
    """

    length: float
    recover: float = 10.0
    phases: int = 2
    settle: float = 5.0

    def windows(self, t0: float, t1: float, phase: int) -> list[tuple[float, float]]:
        """The outages ``(start, end)`` of ``phase`` that end inside ``(t0, t1]`` [s]."""
        period = self.length + self.recover
        a = t0 + self.settle + phase * period / self.phases
        out = []
        while a + self.length < t1:
            out.append((a, a + self.length))
            a += period
        return out


def outage_sequences(steps: NavSteps, x0, P0, Rs, plan: OutagePlan) -> tuple:
    """One :class:`jaxnav.learn.Sequence` per phase of ``plan``: inside each outage the GNSS
    (position fixes and, if fused, the GNSS velocity) is removed, the other aids (ZUPT, NHC)
    stay, as in a real outage; the weight is 1 on the first position fix after each outage and
    0 elsewhere (its velocity, if any, is dropped there), so the loss is ``-sum log p(z_end |
    z before the outage)``: the predictive likelihood of the fix after dead reckoning over the
    outage (a proper scoring rule of the outage-end prediction; Gneiting & Raftery 2007). It is
    differentiable through the filter like the one-step likelihood.

    Raises:
        ValueError: when no outage fits into the steps (window too short for the plan).
    """
    zs, us, has_z, _ = steps.filter_inputs()
    t = np.asarray(steps.t)
    bare = not steps.aids
    has = [np.asarray(h) for h in ((has_z,) if bare else has_z)]
    names = ["position"] + [a.name for a in steps.aids]
    gnss = [j for j, n in enumerate(names) if n in ("position", "velocity")]
    seqs, scored = [], 0
    for ph in range(plan.phases):
        h = [x.copy() for x in has]
        w = np.zeros(len(t))
        for a, b in plan.windows(float(t[0]), float(t[-1]), ph):
            inside = (t > a) & (t <= b)
            for j in gnss:
                h[j] &= ~inside
            after = np.flatnonzero((t > b) & has[0])
            if after.size:
                k = int(after[0])
                w[k] = 1.0
                scored += 1
                for j in gnss[1:]:
                    h[j][k] = False
        if not w.any():
            continue
        hz = jnp.asarray(h[0]) if bare else tuple(jnp.asarray(x) for x in h)
        seqs.append(Sequence(x0, P0, zs, us, hz, Rs, weight=w))
    if not seqs:
        raise ValueError(
            f"no artificial outage of {plan.length:g} s (with {plan.settle:g} s to "
            f"settle first) ends before the last fix of the tuning window "
            f"({t[-1] - t[0]:.1f} s): lengthen the window or shorten the outages"
        )
    return tuple(seqs)


@functools.cache
def _ins_loss(filt: AbstractFilter, chunk_size: int | None):
    """One loss object per (filter, chunk) so repeated fits reuse the compilation."""

    def loss(params, data):
        noise_model, seq = data
        return negative_log_likelihood(params, noise_model, filt, seq, chunk_size=chunk_size)

    return loss


def _np_stats(row: dict) -> dict:
    return {k: np.asarray(v).tolist() for k, v in row.items()}


def tune_ins(
    steps: NavSteps,
    x0: ArrayLike,
    P0: ArrayLike,
    lever_arm: ArrayLike | tuple | list,
    spec: ImuErrorSpec,
    gnss_std: ArrayLike | tuple | list,
    train: Any,
    filt: AbstractFilter,
    *,
    use_step_rs: bool = False,
    n_steps: int = 50,
    learning_rate: float = 0.1,
    optimizer: Any = None,
    chunk_size: int | None = DEFAULT_CHUNK,
    progress: bool = True,
    observations: tuple = (),
    aid_std: dict | None = None,
    method: str = "adam",
    ftol: float = 1e-3,
    gtol: float = 1e-2,
    hessian_step: float = 5e-2,
    outages: OutagePlan | None = None,
) -> InsTuneResult:
    """Learn the noise parameters named in ``train`` (keys of :data:`INS_PARAMS`) from one
    navigation run by minimising its negative innovation log-likelihood.

    Args:
        steps: the run (:func:`jaxnav.nav.build_steps`).
        x0 (22,), P0 (21, 21): the filter's prior; lever_arm [m].
        spec, gnss_std: the starting values (and the fixed ones).
        train: names to learn, e.g. ``("gnssstd",)`` or ``("gnssstd", "vrw")``.
        filt: the filter that evaluates the likelihood (the EKF is about 3x cheaper than the
            ACKF per step).
        use_step_rs: use the per-epoch covariances ``steps.Rs`` (a receiver's std) instead of
            ``gnssstd``; not allowed when ``gnssstd`` is trained.
        n_steps, learning_rate: Adam steps and the (log-space) step size of
            :func:`default_optimizer`; or pass ``optimizer``. With ``method="lbfgs"``:
            ``n_steps`` is the most L-BFGS iterations (``learning_rate`` unused).
        method: ``"adam"`` (:func:`jaxnav.learn.fit`, reverse-mode gradients) or ``"lbfgs"``
            (:func:`jaxnav.learn.minimize_lbfgs`: L-BFGS-B on forward differences from one
            vmapped forward pass of ``n + 1`` parameter sets, stopping when an iteration lowers
            the loss by less than ``ftol`` or every gradient entry is below ``gtol``; then the
            Hessian by second differences of step ``hessian_step`` (log space) and the
            standard errors of the learned log-values from it).
        chunk_size: steps per checkpointed chunk (gradient memory).
        observations: the aiding observations of ``steps.aids`` (same order), e.g. the
            problem model's ``model.observations[1:]``.
        aid_std: starting values of aid std to make parameters (``{"nhcstd": (2,), ...}``, m/s,
            :func:`ins_params`); those aids then use ``diag(std^2)`` instead of their per-step
            ``Rs``. Only these aid std can be in ``train``.
        outages: score dead reckoning instead of one-step predictions
            (:func:`outage_sequences`): the likelihood of the first fix after each artificial
            outage of the plan; ``None``: every fix and aid update (the one-step likelihood).
    """
    names = (train,) if isinstance(train, str) else tuple(train)
    params = ins_params(spec, gnss_std, aids=aid_std, time_offset=0.0 if "timeoffset" in names else None)
    mask = trainable_mask(params, train)
    trained = tuple(k for k in params if k in (train if not isinstance(train, str) else (train,)))
    if use_step_rs and "gnssstd" in trained:
        raise ValueError(
            "`jaxnav.nav.tune_ins`: gnssstd cannot be trained while the per-epoch "
            "std of the data is used (use_step_rs=True)."
        )
    zs, us, has_z, Rs = steps.filter_inputs()
    as_param = {AID_OBSERVATION[k] for k in (aid_std or {})}
    if steps.aids:  # the aids keep their per-step R unless their std is a parameter; the
        # position's only with use_step_rs
        Rs = (
            Rs[0] if use_step_rs else None,
            *(None if a.name in as_param else R for a, R in zip(steps.aids, Rs[1:])),
        )
    elif not use_step_rs:
        Rs = None
    if outages is None:
        seq = Sequence(x0, P0, zs, us, has_z, Rs)
    else:
        seq = outage_sequences(steps, x0, P0, Rs, outages)
    data = (InsNoiseModel(lever_arm, steps.ref, observations), seq)
    if method == "lbfgs":
        return _tune_lbfgs(params, mask, trained, data, filt, n_steps, ftol, gtol, hessian_step, progress)
    if method != "adam":
        raise ValueError(f"`jaxnav.nav.tune_ins(method=...)` must be 'adam' or 'lbfgs'; got {method!r}.")
    opt = optimizer if optimizer is not None else default_optimizer(learning_rate, n_steps)
    res = fit(
        _ins_loss(filt, chunk_size),
        params,
        data,
        trainable=mask,
        optimizer=opt,
        steps=n_steps,
        progress=progress,
        desc="tune " + ",".join(trained),
    )
    return InsTuneResult(
        initial=constrain(params),
        values=res.values,
        params=res.params,
        loss_history=res.loss_history,
        best_step=res.best_step,
        trained=trained,
        rejected=res.rejected,
        seconds=res.seconds,
    )


def _tune_lbfgs(
    params, mask, trained, data, filt, n_steps, ftol, gtol, hessian_step, progress
) -> InsTuneResult:
    noise_model, seq = data
    fit = fit_lbfgs(
        noise_model,
        filt,
        params,
        seq,
        trainable=mask,
        max_iter=n_steps,
        ftol=ftol,
        gtol=gtol,
        hessian_step=hessian_step,
        progress=progress,
        desc="tune " + ",".join(trained),
    )
    res, unc = fit.result, dict(fit.uncertainty)
    unc["hessian"] = np.asarray(unc["hessian"]).tolist()
    se_log = None
    if fit.se is not None:
        raw = lambda v: v.raw if isinstance(v, Positive) else v  # noqa: E731
        se_log = {k: np.asarray(raw(fit.se[k])) for k in trained}  # NaN: not identified
        unc["se"] = [None if not np.isfinite(v) else float(v) for v in unc["se"]]
        unc["cov"] = [[None if not np.isfinite(v) else float(v) for v in r] for r in unc["cov"]]
    _, unravel = ravel_pytree(eqx.filter(params, mask))
    bound_tree = unravel(jnp.asarray(res.at_bound, dtype=float))
    at_bound = tuple(
        k
        for k in trained
        if bool(
            np.any(
                np.asarray(bound_tree[k].raw if isinstance(bound_tree[k], Positive) else bound_tree[k]) > 0
            )
        )
    )
    return InsTuneResult(
        initial=constrain(params),
        values=fit.values,
        params=fit.params,
        loss_history=jnp.asarray(np.asarray(res.loss_history)),
        best_step=len(res.loss_history) - 1,
        trained=trained,
        rejected=0,
        seconds=fit.seconds,
        method="lbfgs",
        se_log=se_log,
        uncertainty=unc,
        stats_initial=_np_stats(fit.start),
        stats_final=_np_stats(fit.final),
        iterations=res.iterations,
        evaluations=fit.batches,
        converged=res.converged,
        message=res.message,
        at_bound=at_bound,
        compiles=fit.compiles,
    )
