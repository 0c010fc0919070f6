"""Quasi-Newton minimisation of a small number of unconstrained parameters from batched loss
evaluations, and the curvature at the optimum.

For the noise of a long filter run, reverse-mode gradients (and ``jax.jacfwd``) are the
expensive part, to run and above all to compile, while a ``jax.vmap`` of the forward pass over
a few parameter sets costs a few forward passes (the measured figures are in
docs/guide/noise-learning.md). So the gradient here is a forward difference from one batched evaluation of
``d + 1`` points, and the Hessian a second difference from a few more batches of the same size
(the same compilation throughout):

* :func:`minimize_lbfgs`: SciPy's L-BFGS-B (Byrd, Lu, Nocedal & Zhu 1995) on that value and
  gradient, inside box bounds around the start; it stops on convergence (the loss changed by
  less than ``ftol`` in one iteration, or the largest gradient entry is below ``gtol``).
* :func:`fd_hessian`: ``H_ii = (f(x+d e_i) - 2 f(x) + f(x-d e_i)) / d^2`` and
  ``H_ij = (f(x+d e_i+d e_j) + f(x-d e_i-d e_j) - f(x+d e_i) - f(x-d e_i) - f(x+d e_j)
  - f(x-d e_j) + 2 f(x)) / (2 d^2)`` (both O(d^2)): ``1 + 2n`` evaluations, then ``2`` per
  pair of parameters that are both identified (the others' pairs are left out).
* :func:`curvature_uncertainty`: for a negative log-likelihood ``H`` is the observed Fisher
  information of the parameters, ``inv(H)`` their approximate covariance (Pawitan 2001,
  Ch. 2 and 9); a ``H`` that is not positive definite gives no standard errors (said so).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jax.flatten_util import ravel_pytree

from ._loss import sequence_statistics
from ._params import constrain

__all__ = ["MinimizeResult", "minimize_lbfgs", "fd_hessian", "curvature_uncertainty", "LbfgsFit", "fit_lbfgs"]


class _Batched:
    """``batch_fn`` called with exactly ``size`` rows (padded with copies of the first), its
    calls counted; ``batch_fn(X (size, n)) -> dict`` of arrays with leading axis ``size``
    including ``"loss"``."""

    def __init__(self, batch_fn: Callable, size: int):
        self.fn, self.size, self.calls, self.points = batch_fn, int(size), 0, 0

    def __call__(self, X: np.ndarray) -> dict:
        X = np.atleast_2d(np.asarray(X, dtype=float))
        outs = []
        for a in range(0, len(X), self.size):
            part = X[a : a + self.size]
            pad = np.concatenate([part, np.repeat(part[:1], self.size - len(part), axis=0)])
            out = {k: np.asarray(v) for k, v in self.fn(pad).items()}
            outs.append({k: v[: len(part)] for k, v in out.items()})
            self.calls += 1
            self.points += len(part)
        return {k: np.concatenate([o[k] for o in outs]) for k in outs[0]}


class MinimizeResult:
    """What :func:`minimize_lbfgs` returns (plain attributes).

    Attributes:
        x: the minimiser found ``(n,)``; loss: the loss there.
        start: the batch function's outputs at the start (row 0 of the first batch, a dict);
            final: the same at ``x``.
        loss_history: the loss at the start and after each iteration.
        iterations: the iterations; batches: the calls of the batch function; points: the
            parameter sets evaluated.
        converged: stopped by ``ftol``/``gtol`` (not by ``max_iter`` or a failed line search);
            message: SciPy's. at_bound: ``(n,)`` entries on the box bounds.
        seconds: wall time, compilation included.
    """

    def __init__(self, **kw):
        self.__dict__.update(kw)


def _value_and_fd_grad(batched: _Batched, x: np.ndarray, h: float) -> tuple[float, np.ndarray, dict]:
    n = len(x)
    out = batched(np.vstack([x, x + h * np.eye(n)]))
    f = out["loss"]
    g = (f[1:] - f[0]) / h
    g = np.where(np.isfinite(g), g, 0.0)
    return float(f[0]), g, {k: v[0] for k, v in out.items()}


def minimize_lbfgs(
    batch_fn: Callable,
    x0,
    *,
    batch_size: int | None = None,
    fd_step: float = 1e-4,
    max_iter: int = 50,
    ftol: float = 1e-3,
    gtol: float = 1e-2,
    bound: float = float(np.log(1e3)),
    progress: bool = True,
    desc: str = "L-BFGS",
) -> MinimizeResult:
    """Minimise ``loss(x)`` over ``x (n,)`` from batched evaluations (module docstring).

    Args:
        batch_fn: ``X (B, n) -> dict`` of arrays with leading axis ``B`` including ``"loss"``
            (NaN where the loss cannot be evaluated); it is always called with ``B =
            batch_size`` rows (default ``n + 1``, one value and a forward-difference gradient),
            so a jitted ``batch_fn`` compiles once.
        x0: the start; fd_step: the forward-difference step.
        max_iter: at most this many L-BFGS iterations.
        ftol: stop when one iteration lowers the loss by less than ``ftol`` (absolute; for a
            negative log-likelihood 1e-3 is far below its sampling noise).
        gtol: stop when every gradient entry is below ``gtol`` in magnitude.
        bound: box ``x0 +- bound`` (default a factor 1000 in log space) keeping the filter in
            a range where it runs.
    """
    from scipy.optimize import minimize
    from tqdm.auto import tqdm

    x0 = np.asarray(x0, dtype=float)
    n = len(x0)
    batched = _Batched(batch_fn, n + 1 if batch_size is None else batch_size)
    t0 = time.perf_counter()
    state: dict = {}
    bar = tqdm(total=max_iter, disable=not progress, desc=desc, unit="it")

    def fun(x):
        key = np.asarray(x, dtype=float).tobytes()
        if state.get("last", (None,))[0] == key:  # SciPy asks again for the start
            return state["last"][1]
        f, g, row = _value_and_fd_grad(batched, x, fd_step)
        if "start" not in state:
            state["start"], state["f0"] = row, f
        if not np.isfinite(f):  # the filter failed here: a high wall the line search backs off
            f, g = abs(state["f0"]) * 10.0 + 1e6, np.zeros(n)
        elif f <= state.get("best", (np.inf,))[0]:
            state["best"] = (f, np.array(x), row)
        state["last"] = (key, (f, g))
        return f, g

    history: list[float] = []

    def callback(intermediate_result):
        history.append(float(intermediate_result.fun))
        bar.update(1)
        bar.set_postfix(loss=f"{history[-1]:.8g}")

    fun(x0)  # the start's loss scales the (relative) tolerance SciPy applies
    res = minimize(
        fun,
        x0,
        jac=True,
        method="L-BFGS-B",
        callback=callback,
        bounds=[(a - bound, a + bound) for a in x0],
        options=dict(
            maxiter=int(max_iter),
            maxfun=int(4 * max_iter + 10),
            ftol=float(ftol) / max(1.0, abs(state.get("f0", 1.0))),
            gtol=float(gtol),
            maxls=20,
        ),
    )
    bar.close()
    if "best" not in state:
        raise FloatingPointError("the loss is not finite at the start.")
    fbest, xbest, row = state["best"]
    at_bound = np.abs(xbest - x0) >= bound * (1 - 1e-9)
    return MinimizeResult(
        x=xbest,
        loss=fbest,
        start=state["start"],
        final=row,
        loss_history=[state["f0"]] + history,
        iterations=int(res.nit),
        batches=batched.calls,
        points=batched.points,
        converged=bool(res.success),
        message=str(res.message),
        at_bound=at_bound,
        seconds=time.perf_counter() - t0,
    )


def fd_hessian(
    batch_fn: Callable,
    x,
    *,
    delta: float = 5e-2,
    batch_size: int | None = None,
    min_curvature: float | None = None,
) -> tuple[np.ndarray, dict]:
    """The Hessian ``(n, n)`` of ``loss`` at ``x`` by second differences of step ``delta``
    (module docstring; error O(delta^2)) and the batch function's outputs at ``x``;
    ``batch_fn`` as in :func:`minimize_lbfgs` (called with ``batch_size`` rows, default
    ``n + 1``). ``delta`` large enough that the loss's round-off (for the INS about 1e-6
    absolute: positions in radians of latitude) stays far below ``delta^2`` times the
    curvatures that matter.

    With ``min_curvature``, the diagonal comes first and the off-diagonal entries are computed
    only between parameters whose own curvature exceeds it (the others are set to 0: those
    parameters are not identified, :func:`curvature_uncertainty`), which saves most of the
    evaluations when many are flat."""
    x = np.asarray(x, dtype=float)
    n = len(x)
    E = delta * np.eye(n)
    batched = _Batched(batch_fn, n + 1 if batch_size is None else batch_size)
    out = batched(np.vstack([x[None], x + E, x - E]))
    f = out["loss"]
    f0, fp, fm = f[0], f[1 : n + 1], f[n + 1 : 2 * n + 1]
    H = np.diag((fp - 2 * f0 + fm) / delta**2)
    keep = np.ones(n, bool) if min_curvature is None else np.diag(H) > min_curvature
    pairs = [(i, j) for i in range(n) for j in range(i + 1, n) if keep[i] and keep[j]]
    if pairs:
        ff = batched(
            np.vstack(
                [np.stack([x + E[i] + E[j] for i, j in pairs]), np.stack([x - E[i] - E[j] for i, j in pairs])]
            )
        )["loss"]
        P = len(pairs)
        for (i, j), a, b in zip(pairs, ff[:P], ff[P:]):
            H[i, j] = H[j, i] = (a + b - fp[i] - fm[i] - fp[j] - fm[j] + 2 * f0) / (2 * delta**2)
    return H, {k: v[0] for k, v in out.items()}


def curvature_uncertainty(H, min_curvature: float = 0.25) -> dict:
    """Standard errors from the curvature ``H`` of a negative log-likelihood at its minimum.

    A parameter whose own curvature ``H_ii`` is below ``min_curvature`` is *not identified*
    (for a log-parameter the default 0.25 means a standard error above 2, a 95% interval
    wider than a factor 50 either way; finite-difference noise lies far below it): it gets no
    standard error, and the others get theirs from ``inv`` of the Hessian restricted to them
    (i.e. with the unidentified ones held at their values).

    Returns a dict: ``identified`` ``(n,)`` booleans; ``positive_definite`` (of the restricted
    Hessian); ``eigenvalues`` of the restricted Hessian; ``se`` ``(n,)`` (square roots of the diagonal of the
    restricted inverse, NaN where not identified) and ``cov`` ``(n, n)`` (the same, NaN rows
    and columns), both ``None`` when the restricted Hessian is not positive definite or ``H``
    not finite; ``note``: what was left out and why (``None`` when nothing was).
    """
    H = np.asarray(H, dtype=float)
    n = H.shape[0]
    if not np.all(np.isfinite(H)):
        return dict(
            identified=[False] * n,
            positive_definite=False,
            eigenvalues=None,
            se=None,
            cov=None,
            note="the Hessian has non-finite entries (the filter failed near "
            "the optimum): no standard errors",
        )
    Hs = 0.5 * (H + H.T)
    ok = np.diag(Hs) > min_curvature
    note = None
    if not np.all(ok):
        note = (
            f"{int(np.sum(~ok))} of {n} not identified (curvature <= {min_curvature:g}): no "
            "standard error; the others' from the Hessian restricted to them"
        )
    if not np.any(ok):
        return dict(
            identified=ok.tolist(), positive_definite=False, eigenvalues=[], se=None, cov=None, note=note
        )
    sub = Hs[np.ix_(ok, ok)]
    ev_sub = np.linalg.eigvalsh(sub)
    ev = ev_sub
    if ev_sub[0] <= 1e-12 * max(1.0, abs(ev_sub[-1])):
        return dict(
            identified=ok.tolist(),
            positive_definite=False,
            eigenvalues=ev.tolist(),
            se=None,
            cov=None,
            note=(note + "; " if note else "") + "the Hessian of the identified "
            f"parameters is not positive definite (smallest eigenvalue "
            f"{ev_sub[0]:.3g}): not a strict minimum, no standard errors",
        )
    cov = np.full((n, n), np.nan)
    cov[np.ix_(ok, ok)] = np.linalg.inv(sub)
    return dict(
        identified=ok.tolist(),
        positive_definite=True,
        eigenvalues=ev.tolist(),
        se=np.sqrt(np.diag(cov)),
        cov=cov,
        note=note,
    )


_TRACES = [0]  # how many times _batch_stats has been traced (compilations)


@eqx.filter_jit
def _batch_stats(thetas, tr, fixed, model_fn, filt, data):
    """:func:`jaxnav.learn.sequence_statistics` at each row of ``thetas (B, n)`` (the flattened
    trainable leaves ``tr``), vmapped: one compilation for every batch of the same shape."""
    _TRACES[0] += 1
    _, unravel = ravel_pytree(tr)

    def one(theta):
        return sequence_statistics(eqx.combine(unravel(theta), fixed), model_fn, filt, data)

    return jax.vmap(one)(thetas)


class LbfgsFit(eqx.Module):
    """What :func:`fit_lbfgs` returns.

    Attributes:
        params, values: the learned parameters (fixed leaves bit-identical) and
            ``constrain(params)``.
        se: like ``params`` with each trainable ``Positive``'s ``raw`` replaced by the standard
            error of ``raw`` (log space: the relative uncertainty of the value), NaN where not
            identified; ``None`` when there is no usable Hessian (``uncertainty["note"]``).
        uncertainty: :func:`curvature_uncertainty`'s dict with ``hessian`` (in the order of
            ``ravel_pytree`` of the trainable leaves).
        start, final: :func:`sequence_statistics` at the start and at ``params``.
        result: the :class:`MinimizeResult`. compiles: traces of the batched statistics in
            this call (at most 1). batches: batched evaluations, the Hessian's included.
    """

    params: Any
    values: Any
    se: Any
    uncertainty: dict
    start: dict
    final: dict
    result: Any
    compiles: int
    batches: int
    seconds: float


def fit_lbfgs(
    model_fn: Callable,
    filt: Any,
    params: Any,
    data: Any,
    *,
    trainable: Any = None,
    max_iter: int = 30,
    ftol: float = 1e-3,
    gtol: float = 1e-2,
    fd_step: float = 1e-4,
    hessian_step: float = 5e-2,
    min_curvature: float = 0.25,
    progress: bool = True,
    desc: str = "L-BFGS",
) -> LbfgsFit:
    """Maximum innovation likelihood of a few parameters without reverse mode: L-BFGS-B on
    forward differences (:func:`minimize_lbfgs`) from one ``vmap`` ed forward pass of
    ``n + 1`` parameter sets (:func:`sequence_statistics`), then the Hessian at the optimum
    (:func:`fd_hessian`) and the standard errors (:func:`curvature_uncertainty`). Arguments as
    :func:`negative_log_likelihood` and :func:`fit` (``trainable``: a filter spec, default every
    inexact-array leaf); all evaluations share one compilation."""
    t0, traces0 = time.perf_counter(), _TRACES[0]
    if trainable is None:
        trainable = jax.tree_util.tree_map(eqx.is_inexact_array, params)
    tr, fixed = eqx.partition(params, trainable)
    x0, unravel = ravel_pytree(tr)
    if x0.size == 0:
        raise ValueError("`jaxnav.learn.fit_lbfgs(..., trainable=...)` selects no parameter.")

    def batch_fn(X):
        return _batch_stats(jnp.asarray(X), tr, fixed, model_fn, filt, data)

    res = minimize_lbfgs(
        batch_fn,
        np.asarray(x0),
        max_iter=max_iter,
        ftol=ftol,
        gtol=gtol,
        fd_step=fd_step,
        progress=progress,
        desc=desc,
    )
    n_before = res.batches
    counter = {"calls": 0}

    def counted(X):
        counter["calls"] += 1
        return batch_fn(X)

    H, at_opt = fd_hessian(counted, res.x, delta=hessian_step, min_curvature=min_curvature)
    unc = curvature_uncertainty(H, min_curvature)
    unc["hessian"] = H
    best = eqx.combine(unravel(jnp.asarray(res.x)), fixed)
    se = None if unc["se"] is None else eqx.combine(unravel(jnp.asarray(unc["se"])), fixed)
    return LbfgsFit(
        params=best,
        values=constrain(best),
        se=se,
        uncertainty=unc,
        start=res.start,
        final=at_opt,
        result=res,
        compiles=_TRACES[0] - traces0,
        batches=n_before + counter["calls"],
        seconds=time.perf_counter() - t0,
    )
