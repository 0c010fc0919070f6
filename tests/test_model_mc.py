"""The generic Monte Carlo (:func:`jaxnav.run_model_mc`, :func:`jaxnav.simulate_model`).

The batched per-run metrics are compared with a Python loop of :func:`jaxnav.run_filter` calls
on the same :func:`jaxnav.simulate_model` draws. Tolerances: the batched kernel runs the same
arithmetic vmapped over a chunk of runs (XLA may fuse and order the batched products
differently) and computes the NEES through a Cholesky solve where the reference uses
``np.linalg.solve``; both differ only by round-off, relative 1e-9 at most here.
"""

import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxnav
from jaxnav.filters import _mc
from tests import helpers as H

RTOL, ATOL = 1e-9, 1e-10
T = 30  # one shape (and one cached model per kind) across the tests: fewer compilations


@functools.cache
def _linear():
    """A 4-state linear-Gaussian model with a noise gain and a control input: the EKF on it is
    the exact Kalman filter. Cached, so that the tests share its compiled kernels."""
    p = H.linear_model(seed=0, n=4, q=2, m=2)
    A, B, Bu, Hm = (jnp.asarray(p[k]) for k in ("A", "B", "Bu", "H"))
    model = jaxnav.Model(lambda x, w, u: A @ x + Bu @ u + B @ w, lambda x: Hm @ x, p["Q"], p["R"])
    return model, jnp.zeros(4), 0.5 * jnp.eye(4)


@functools.cache
def _nonlinear(two_obs=False):
    """The coordinated turn with non-additive noise of tests/helpers.py (range and bearing);
    with ``two_obs`` also a position fix on its own schedule."""
    obs = (jaxnav.Observation(lambda x: x[:2], 0.2**2 * np.eye(2), name="pos"),) if two_obs else ()
    model = jaxnav.Model(H.nonadditive_f, H.range_bearing, H.NONADD_Q, H.NONADD_R, observations=obs)
    return model, jnp.asarray(H.NONADD_M0), jnp.asarray(H.NONADD_P0)


def _loop_metrics(filt, model, m0, P0, seeds, us=None, has_z=None):
    """The reference: one simulate_model draw and one run_filter call per seed, metrics in NumPy."""
    out = []
    for s in seeds:
        sim = jaxnav.simulate_model(jax.random.key(int(s)), model, m0, P0, T, us, has_z)
        r = jaxnav.run_filter(filt, model, m0, P0, sim.zs, us, sim.has_z, throw=False)
        e = np.asarray(jax.vmap(model.space.difference)(r.mean, sim.truth))
        nees = np.einsum("ti,ti->t", e, np.linalg.solve(np.asarray(r.cov), e[..., None])[..., 0])
        nis = r.nis if isinstance(r.nis, tuple) else (r.nis,)
        hz = sim.has_z if isinstance(sim.has_z, tuple) else (sim.has_z,)
        out.append(
            dict(
                sq_err_sum=np.sum(e**2, axis=0),
                nees=nees,
                nees_sum=nees.sum(),
                nis_sum=np.array([np.sum(np.where(h, v, 0.0)) for v, h in zip(nis, hz)]),
                nis_count=np.array([int(np.sum(h)) for h in hz]),
                log_likelihood=float(r.log_likelihood),
                healthy=bool(r.ok),
            )
        )
    return {k: np.stack([o[k] for o in out]) for k in out[0]}


US = jnp.asarray(np.sin(0.3 * np.arange(T)))[:, None]
CASES = {  # model, its inputs, the filters
    "linear": (_linear, dict(us=US), {"ekf": jaxnav.EKF(), "ackf": jaxnav.CKF(augmented=True)}),
    "nonlinear": (_nonlinear, dict(has_z=jnp.arange(T) % 3 != 1), {"ackf": jaxnav.CKF(augmented=True)}),
    "two_obs": (
        lambda: _nonlinear(True),
        dict(has_z=(jnp.arange(T) % 3 != 1, jnp.arange(T) % 4 == 0)),
        {"ekf": jaxnav.EKF()},
    ),
}


@pytest.mark.parametrize("case", list(CASES))
def test_batched_equals_a_loop_of_run_filter(case):
    make, kw, filters = CASES[case]
    model, m0, P0 = make()
    runs, seed = 5, 11
    res = jaxnav.run_model_mc(filters, model, m0, P0, T, runs, seed, chunk=2, **kw)  # 3 chunks, padded
    assert res.filters == tuple(filters)
    np.testing.assert_array_equal(res.seeds, np.arange(seed, seed + runs))
    for name, filt in filters.items():
        ref = _loop_metrics(filt, model, m0, P0, res.seeds, **kw)
        got = res.per_filter[name]
        assert got.healthy.all() and ref["healthy"].all()
        for k in ("sq_err_sum", "nees", "nees_sum", "nis_sum", "log_likelihood"):
            np.testing.assert_allclose(getattr(got, k), ref[k], rtol=RTOL, atol=ATOL, err_msg=k)
        np.testing.assert_array_equal(got.nis_count, ref["nis_count"])
        np.testing.assert_allclose(res.rmse(name), np.sqrt(ref["sq_err_sum"] / T), rtol=RTOL)
        np.testing.assert_allclose(res.average_nees(name), ref["nees"].mean(axis=0), rtol=RTOL)


def test_record_every_and_burn_in():
    model, m0, P0 = _linear()
    full = jaxnav.run_model_mc("ekf", model, m0, P0, T, 3, us=US, chunk=2)
    part = jaxnav.run_model_mc("ekf", model, m0, P0, T, 3, us=US, chunk=2, burn_in=10, record_every=7)
    np.testing.assert_array_equal(part.record_steps, [6, 13, 20, 27, 29])
    a, b = full.per_filter["ekf"], part.per_filter["ekf"]
    np.testing.assert_allclose(b.nees, a.nees[:, part.record_steps], rtol=RTOL, atol=ATOL)
    np.testing.assert_allclose(b.nees_sum, a.nees[:, 10:].sum(axis=1), rtol=RTOL)
    np.testing.assert_array_equal(b.nis_count, np.full((3, 1), T - 10))
    assert part.summary()["ekf"]["nis"][0]["count"] == 3 * (T - 10)


def test_exact_kf_nees_lies_in_its_band():
    """The exact KF on draws from its own linear model is consistent (Bar-Shalom et al. 2001,
    Sec. 5.4.2): the N-run average NEES stays inside its chi-square 95% band at most steps
    (expected 95%), and the mean NIS is near its dimension. Can fail: a wrong noise scale in
    simulate_model or a wrong covariance in the filter moves the NEES out of the band."""
    model, m0, P0 = _linear()
    res = jaxnav.run_model_mc("ekf", model, m0, P0, T, 200, us=US, chunk=2)
    s = res.summary()["ekf"]
    assert s["healthy"] == 200
    assert s["nees"]["band95"] == jaxnav.chi2_interval(4, 200)
    assert s["nees"]["fraction_in_band"] >= 0.85
    assert abs(s["nees"]["mean"] / 4 - 1) < 0.1
    assert abs(s["nis"][0]["mean"] / 2 - 1) < 0.05
    # A filter told four times the true Q, on the same draws, is pessimistic: its NEES falls
    # below the band (the check has power).
    model2 = jaxnav.Model(model.f, model.h, 4 * model.Q, model.R)
    sims = jax.vmap(lambda k: jaxnav.simulate_model(k, model, m0, P0, T, US))(
        jax.vmap(jax.random.key)(jnp.arange(200))
    )
    bad = jaxnav.run_model_mc(
        "ekf", model2, m0, P0, T, us=US, truth=sims.truth, zs=sims.zs, chunk=2
    ).summary()["ekf"]
    assert bad["nees"]["mean"] < bad["nees"]["band95"][0]


def test_supplied_runs_equal_sampled_ones():
    model, m0, P0 = _nonlinear(True)
    runs, seed = 4, 3
    hz = (jnp.arange(T) % 2 == 0, jnp.arange(T) % 5 == 0)
    sampled = jaxnav.run_model_mc(["ekf"], model, m0, P0, T, runs, seed, has_z=hz, chunk=2)
    keys = jax.vmap(jax.random.key)(jnp.arange(seed, seed + runs))
    sims = jax.jit(jax.vmap(lambda k: jaxnav.simulate_model(k, model, m0, P0, T, None, hz)))(keys)
    supplied = jaxnav.run_model_mc(["ekf"], model, m0, P0, T, has_z=hz, truth=sims.truth, zs=sims.zs, chunk=2)
    assert supplied.seeds is None
    for name in ("ekf",):
        a, b = sampled.per_filter[name], supplied.per_filter[name]
        for k in ("sq_err_sum", "nees", "nis_sum", "nis_count", "log_likelihood", "healthy"):
            np.testing.assert_allclose(getattr(a, k), getattr(b, k), rtol=RTOL, atol=ATOL, err_msg=k)


def test_simulate_model_is_pure_and_follows_the_model():
    model, m0, P0 = _nonlinear(True)
    key = jax.random.key(5)
    eager = jaxnav.simulate_model(key, model, m0, P0, T)
    jitted = jax.jit(lambda k: jaxnav.simulate_model(k, model, m0, P0, T))(key)
    jax.tree_util.tree_map(lambda a, b: np.testing.assert_allclose(a, b, rtol=1e-12), eager, jitted)
    assert eager.truth.shape == (T, 4) and isinstance(eager.zs, tuple)
    assert [z.shape for z in eager.zs] == [(T, 2), (T, 2)] and all(np.all(h) for h in eager.has_z)
    # Without process noise (Q = 0: allowed, singular) the truth follows f(x, 0, u) exactly.
    quiet = jaxnav.Model(H.nonadditive_f, H.range_bearing, np.zeros((2, 2)), H.NONADD_R)
    sim = jaxnav.simulate_model(key, quiet, m0, P0, T)
    x, xs = sim.x0, []
    for _ in range(T):
        x = H.nonadditive_f(x, jnp.zeros(2), None)
        xs.append(x)
    np.testing.assert_allclose(sim.truth, np.stack(xs), rtol=1e-12, atol=1e-12)


def test_one_compilation_per_filter_and_shape():
    model, m0, P0 = _linear()
    jaxnav.run_model_mc(["ekf", "ackf"], model, m0, P0, T, 5, chunk=2, us=US)
    n = _mc._TRACES[0]
    # The same shapes again (another seed, runs, burn-in; the same chunk): no new trace.
    jaxnav.run_model_mc(["ekf", "ackf"], model, m0, P0, T, 7, seed=4, chunk=2, us=US, burn_in=3)
    assert _mc._TRACES[0] == n


def test_bad_input_gives_clear_errors():
    model, m0, P0 = _linear()
    us = US
    with pytest.raises(ValueError, match="runs"):
        jaxnav.run_model_mc("ekf", model, m0, P0, T, 0, us=us)
    with pytest.raises(ValueError, match="runs"):
        jaxnav.run_model_mc("ekf", model, m0, P0, T, None, us=us)
    with pytest.raises(ValueError, match="unknown filter 'nope'"):
        jaxnav.run_model_mc(["ekf", "nope"], model, m0, P0, T, 2, us=us)
    with pytest.raises(ValueError, match="registry name or a jaxnav filter"):
        jaxnav.run_model_mc([42], model, m0, P0, T, 2, us=us)
    with pytest.raises(ValueError, match=r"P0=.*shape \(4, 4\)"):
        jaxnav.run_model_mc("ekf", model, m0, jnp.eye(3), T, 2, us=us)
    with pytest.raises(ValueError, match="us="):
        jaxnav.run_model_mc("ekf", model, m0, P0, T, 2, us=jnp.zeros((T + 1, 1)))
    with pytest.raises(ValueError, match=r"truth=.*\(runs, 30, 4\)"):
        jaxnav.run_model_mc("ekf", model, m0, P0, T, us=us, truth=np.zeros((3, T, 3)), zs=np.zeros((3, T, 2)))
    with pytest.raises(ValueError, match=r"zs=.*\(3, 30, 2\)"):
        jaxnav.run_model_mc("ekf", model, m0, P0, T, us=us, truth=np.zeros((3, T, 4)), zs=np.zeros((3, T, 1)))
    with pytest.raises(ValueError, match="give both"):
        jaxnav.run_model_mc("ekf", model, m0, P0, T, us=us, truth=np.zeros((3, T, 4)))
    with pytest.raises(ValueError, match="differs"):
        jaxnav.run_model_mc(
            "ekf", model, m0, P0, T, 2, us=us, truth=np.zeros((3, T, 4)), zs=np.zeros((3, T, 2))
        )
    with pytest.raises(ValueError, match="chunk"):
        jaxnav.run_model_mc("ekf", model, m0, P0, T, 2, us=us, chunk=0)
    with pytest.raises(ValueError, match="burn_in"):
        jaxnav.run_model_mc("ekf", model, m0, P0, T, 2, us=us, burn_in=T)
    with pytest.raises(ValueError, match="record_every"):
        jaxnav.run_model_mc("ekf", model, m0, P0, T, 2, us=us, record_every=0)
