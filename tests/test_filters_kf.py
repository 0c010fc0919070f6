"""The linear-Gaussian path (jaxnav.LinearModel, jaxnav.KF) against the exact Kalman filter in
NumPy, and the selected (not branched) updates of dense runs against the branched ones."""

import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxnav
from jaxnav.filters import dense_updates, filter_scan
from tests.helpers import linear_data, linear_model, tree_allclose
from tests.reference import np_filters as ref


@pytest.mark.parametrize("seed", [0, 1])
def test_kf_equals_exact_kalman_filter(seed):
    """KF on a LinearModel with input and noise gain: means, covariances and log-likelihood
    of the NumPy exact KF (steps without a measurement included)."""
    p = linear_model(seed)
    zs, us, has_z = linear_data(p, seed=seed + 10)
    model = jaxnav.LinearModel(p["A"], p["H"], p["Q"], p["R"], B=p["Bu"], G=p["B"])
    n = p["A"].shape[0]
    m0, P0 = np.full(n, 0.3), np.diag(np.linspace(1.0, 2.0, n))
    res = jaxnav.run_filter(jaxnav.KF(), model, m0, P0, zs, us, has_z)
    means, covs, ll = ref.run_kf(
        p["A"], p["B"] @ p["Q"] @ p["B"].T, p["H"], p["R"], m0, P0, zs, has_z, B=p["Bu"], us=us
    )
    tree_allclose(res.mean, means)
    tree_allclose(res.cov, covs)
    assert abs(float(res.log_likelihood) - ll) < 1e-10 * max(1.0, abs(ll))
    # the EKF on the same model runs the same recursion
    ekf = jaxnav.run_filter(jaxnav.EKF(), model, m0, P0, zs, us, has_z)
    tree_allclose(ekf.mean, res.mean, rtol=1e-12, atol=1e-12)


def test_kf_smoother_equals_exact_rts():
    p = linear_model(3)
    zs, us, has_z = linear_data(p, seed=5)
    model = jaxnav.LinearModel(p["A"], p["H"], p["Q"], p["R"], B=p["Bu"], G=p["B"])
    n = p["A"].shape[0]
    m0, P0 = np.zeros(n), np.eye(n)
    sm = jaxnav.rts_smoother(jaxnav.KF(), model, m0, P0, zs, us, has_z)
    # the exact RTS recursion in NumPy over the exact KF's moments
    Qx = p["B"] @ p["Q"] @ p["B"].T
    means, covs, _ = ref.run_kf(p["A"], Qx, p["H"], p["R"], m0, P0, zs, has_z, B=p["Bu"], us=us)
    ms, Ps = means.copy(), covs.copy()
    for k in range(len(zs) - 2, -1, -1):
        mp = p["A"] @ means[k] + p["Bu"] @ us[k + 1]
        Pp = p["A"] @ covs[k] @ p["A"].T + Qx
        G = covs[k] @ p["A"].T @ np.linalg.inv(Pp)
        ms[k] = means[k] + G @ (ms[k + 1] - mp)
        Ps[k] = covs[k] + G @ (Ps[k + 1] - Pp) @ G.T
    tree_allclose(sm.smoothed.mean, ms, rtol=1e-9, atol=1e-9)
    tree_allclose(sm.smoothed.cov, Ps, rtol=1e-9, atol=1e-9)


def test_kf_refuses_a_nonlinear_model():
    model = jaxnav.Model(lambda x, w, u: jnp.sin(x) + w, lambda x: x[:1], np.eye(2), np.eye(1))
    with pytest.raises(TypeError, match="LinearModel"):
        jaxnav.run_filter(jaxnav.KF(), model, np.zeros(2), np.eye(2), np.zeros((3, 1)))


def test_linear_model_shape_errors():
    with pytest.raises(ValueError, match="H"):
        jaxnav.LinearModel(np.eye(3), np.ones((2, 2)), np.eye(3), np.eye(2))


def test_dense_updates_rule():
    """Only the value-free default selects (a given has_z must not change the compiled code)."""
    assert dense_updates(None)
    assert dense_updates((None, None))
    assert not dense_updates((np.ones(4, bool), None))
    assert not dense_updates(np.ones(4, bool))


@pytest.mark.parametrize("name", ["ekf", "ukf", "ackf"])
def test_selected_updates_equal_branched(name):
    """filter_scan(select_updates=True) gives the branched results and gradients (missing
    measurements, NaN in their rows, included)."""
    filt = {"ekf": jaxnav.EKF(), "ukf": jaxnav.UKF(), "ackf": jaxnav.CKF(augmented=True)}[name]
    p = linear_model(4)
    zs, us, has_z = linear_data(p, seed=6)
    zs = np.where(has_z[:, None], zs, np.nan)
    A, Bu, B, H = (jnp.asarray(p[k]) for k in ("A", "Bu", "B", "H"))
    n = p["A"].shape[0]
    m0, P0 = jnp.zeros(n), jnp.eye(n)
    hz = jnp.asarray(has_z)
    z_clean, R_clean = jaxnav.filters.clean_inputs(
        jaxnav.Model(lambda x, w, u: x, lambda x: H @ x, p["Q"], p["R"]), jnp.asarray(zs), hz, None
    )

    def ll(s, select):
        model = jaxnav.Model(lambda x, w, u: A @ x + Bu @ u + B @ w, lambda x: H @ x, s * p["Q"], p["R"])
        out = filter_scan(filt, model, m0, P0, z_clean, jnp.asarray(us), hz, R_clean, select_updates=select)
        return out.log_likelihood, out.saved.mean

    @functools.partial(jax.jit, static_argnums=1)  # one compiled program per form
    def value_and_grad(s, select):
        (lik, m), g = jax.value_and_grad(lambda s: ll(s, select), has_aux=True)(s)
        return lik, m, g

    l0, m_0, g0 = value_and_grad(1.3, False)
    l1, m_1, g1 = value_and_grad(1.3, True)
    tree_allclose(l1, l0, rtol=1e-12, atol=1e-12)
    tree_allclose(m_1, m_0, rtol=1e-12, atol=1e-12)
    assert np.isfinite(float(g1))
    tree_allclose(g1, g0, rtol=1e-10, atol=1e-12)
