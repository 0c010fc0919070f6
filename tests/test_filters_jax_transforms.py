"""jit == no-jit, vmap == loop, gradients against central finite differences, no retrace."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxnav
from tests.helpers import (
    FILTERS,
    NONADD_M0,
    NONADD_P0,
    NONADD_Q,
    NONADD_R,
    nonadditive_data,
    nonadditive_f,
    range_bearing,
    tree_allclose,
)

NAMES = ["ekf", "ckf", "ackf", "ukf", "aukf"]


def _model(log_q=None, log_r=None):
    Q = NONADD_Q if log_q is None else jnp.diag(jnp.exp(log_q))
    R = NONADD_R if log_r is None else jnp.diag(jnp.exp(log_r))
    return jaxnav.Model(nonadditive_f, range_bearing, Q, R)


@pytest.mark.parametrize("name", NAMES)
def test_jit_equals_no_jit(name):
    filt = FILTERS[name][0]
    zs, has_z = nonadditive_data(T=30)
    eager = jaxnav.run_filter(filt, _model(), NONADD_M0, NONADD_P0, zs, has_z=has_z)
    jitted = jax.jit(lambda z: jaxnav.run_filter(filt, _model(), NONADD_M0, NONADD_P0, z, has_z=has_z))(zs)
    tree_allclose(
        (eager.mean, eager.cov, eager.log_likelihood),
        (jitted.mean, jitted.cov, jitted.log_likelihood),
        rtol=1e-12,
        atol=1e-12,
    )


@pytest.mark.parametrize("name", NAMES)
def test_vmap_equals_loop(name):
    filt = FILTERS[name][0]
    # T as in the other tests of this file: each ``single`` run below is their compiled program
    batch = [nonadditive_data(T=30, seed=s)[0] for s in range(4)]
    m0s = NONADD_M0 + 0.1 * np.arange(4)[:, None]
    zs = np.stack(batch)

    def run(z, m0):
        return jaxnav.run_filter(filt, _model(), m0, NONADD_P0, z, throw=False)

    batched = jax.vmap(run)(zs, m0s)
    for i in range(4):
        single = run(zs[i], m0s[i])
        tree_allclose(
            (batched.mean[i], batched.cov[i], batched.log_likelihood[i]),
            (single.mean, single.cov, single.log_likelihood),
            rtol=1e-12,
            atol=1e-12,
        )


@pytest.mark.parametrize("name", NAMES)
def test_gradient_matches_central_differences(name):
    filt = FILTERS[name][0]
    zs, has_z = nonadditive_data(T=30)
    theta0 = jnp.log(jnp.concatenate([jnp.diag(jnp.asarray(NONADD_Q)), jnp.diag(jnp.asarray(NONADD_R))]))

    def loglik(theta):
        model = _model(theta[:2], theta[2:])
        return jaxnav.run_filter(filt, model, NONADD_M0, NONADD_P0, zs, has_z=has_z).log_likelihood

    grad = jax.grad(loglik)(theta0)
    eps = 1e-5
    fd = np.array([(loglik(theta0 + eps * e) - loglik(theta0 - eps * e)) / (2 * eps) for e in np.eye(4)])
    np.testing.assert_allclose(np.asarray(grad), fd, rtol=1e-6, atol=1e-6)
    assert np.all(np.abs(fd) > 1e-3)  # every parameter matters: the comparison is not vacuous


def test_gradient_with_respect_to_full_Q_matrix():
    """grad wrt a dense Q and R (symmetric perturbation) against central differences (the data
    of the gradient test above: the same compiled gradient and forward programs)."""
    zs, has_z = nonadditive_data(T=30)
    filt = jaxnav.CKF(augmented=True)

    def loglik(Q, R):
        return jaxnav.run_filter(
            filt, jaxnav.Model(nonadditive_f, range_bearing, Q, R), NONADD_M0, NONADD_P0, zs, has_z=has_z
        ).log_likelihood

    gQ, gR = jax.grad(loglik, argnums=(0, 1))(jnp.asarray(NONADD_Q), jnp.asarray(NONADD_R))
    h = 1e-6
    D = np.array([[0.0, 1.0], [1.0, 0.0]])  # symmetric off-diagonal direction
    fdQ = (loglik(NONADD_Q + h * D, NONADD_R) - loglik(NONADD_Q - h * D, NONADD_R)) / (2 * h)
    np.testing.assert_allclose(float(jnp.sum(gQ * D)), fdQ, rtol=1e-5)
    E = np.diag([1.0, 0.0])
    hr = 1e-8
    fdR = (loglik(NONADD_Q, NONADD_R + hr * E) - loglik(NONADD_Q, NONADD_R - hr * E)) / (2 * hr)
    np.testing.assert_allclose(float(gR[0, 0]), fdR, rtol=1e-5)


def test_no_retrace_on_second_call():
    traces = []

    def f(x, w, u):
        traces.append(1)  # Python side effect: runs only while tracing
        return nonadditive_f(x, w, u)

    model = jaxnav.Model(f, range_bearing, NONADD_Q, NONADD_R)
    zs, has_z = nonadditive_data(T=30)
    filt = jaxnav.CKF(augmented=True)
    jaxnav.run_filter(filt, model, NONADD_M0, NONADD_P0, zs, has_z=has_z)
    n_first = len(traces)
    assert n_first > 0
    model2 = jaxnav.Model(f, range_bearing, 2.0 * NONADD_Q, NONADD_R)  # new values, same shapes
    jaxnav.run_filter(filt, model2, NONADD_M0 + 0.1, NONADD_P0, zs + 0.01, has_z=~has_z)
    assert len(traces) == n_first
