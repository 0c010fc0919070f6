"""Linear-Gaussian model: every filter equals the exact Kalman filter."""

import jax.numpy as jnp
import numpy as np
import pytest

import jaxnav
from tests.helpers import FILTERS, linear_data, linear_model, tree_allclose
from tests.reference import np_filters as ref


@pytest.mark.parametrize("name", list(FILTERS))
@pytest.mark.parametrize("seed", [0, 1])
def test_linear_model_equals_exact_kalman_filter(name, seed):
    p = linear_model(seed)
    zs, us, has_z = linear_data(p, seed=seed + 10)
    A, B, Bu, H = (jnp.asarray(p[k]) for k in ("A", "B", "Bu", "H"))
    model = jaxnav.Model(lambda x, w, u: A @ x + Bu @ u + B @ w, lambda x: H @ x, p["Q"], p["R"])
    n = A.shape[0]
    m0, P0 = np.full(n, 0.3), np.diag(np.linspace(1.0, 2.0, n))
    res = jaxnav.run_filter(FILTERS[name][0], model, m0, P0, zs, us, has_z)

    means, covs, ll = ref.run_kf(
        p["A"], p["B"] @ p["Q"] @ p["B"].T, p["H"], p["R"], m0, P0, zs, has_z, B=p["Bu"], us=us
    )
    tree_allclose(res.mean, means, rtol=1e-10, atol=1e-10)
    tree_allclose(res.cov, covs, rtol=1e-10, atol=1e-10)
    assert abs(float(res.log_likelihood) - ll) < 1e-10 * max(1.0, abs(ll))
    assert bool(res.ok)


def test_log_likelihood_matches_joint_gaussian_density():
    """The innovation log-likelihood of a linear model is log p(z_1:T), a joint Gaussian."""
    p = linear_model(2, n=2, q=2, m=1)
    T = 6
    zs, _, _ = linear_data(p, T=T, seed=4, frac_missing=0.0)
    A, B, H, Q, R = p["A"], p["B"], p["H"], p["Q"], p["R"]
    m0, P0 = np.array([0.5, -0.2]), np.eye(2)
    # Stack x_1..x_T: x_k = A^k x_0 + sum_j A^(k-j) B w_j.  z = H x + v.
    Qx = B @ Q @ B.T
    mean_x = []
    Ak = [np.linalg.matrix_power(A, k) for k in range(T + 1)]
    for k in range(1, T + 1):
        mean_x.append(Ak[k] @ m0)
    cov = np.zeros((T, T))
    for i in range(1, T + 1):
        for j in range(1, T + 1):
            C = Ak[i] @ P0 @ Ak[j].T
            for s in range(1, min(i, j) + 1):
                C = C + Ak[i - s] @ Qx @ Ak[j - s].T
            cov[i - 1, j - 1] = (H @ C @ H.T)[0, 0] + (R[0, 0] if i == j else 0.0)
    mu = np.array([(H @ mx)[0] for mx in mean_x])
    d = zs[:, 0] - mu
    sign, logdet = np.linalg.slogdet(cov)
    expected = -0.5 * (d @ np.linalg.solve(cov, d) + logdet + T * np.log(2 * np.pi))
    Hj = jnp.asarray(H)
    Aj, Bj = jnp.asarray(A), jnp.asarray(B)
    model = jaxnav.Model(lambda x, w, u: Aj @ x + Bj @ w, lambda x: Hj @ x, Q, R)
    for filt in (jaxnav.EKF(), jaxnav.CKF(augmented=True), jaxnav.UKF()):
        res = jaxnav.run_filter(filt, model, m0, P0, zs)
        assert abs(float(res.log_likelihood) - expected) < 1e-10


def test_time_varying_R_equals_reference():
    """Per-step ``Rs``: the exact KF with R_k at each update (reference stepped by hand)."""
    p = linear_model(3)
    zs, us, has_z = linear_data(p, seed=5)
    T, m = zs.shape
    rng = np.random.default_rng(7)
    Rs = np.stack([np.diag(rng.uniform(0.05, 1.0, m)) for _ in range(T)])
    A, B, Bu, H = (jnp.asarray(p[k]) for k in ("A", "B", "Bu", "H"))
    model = jaxnav.Model(lambda x, w, u: A @ x + Bu @ u + B @ w, lambda x: H @ x, p["Q"], p["R"])
    m0, P0 = np.zeros(3), np.eye(3)
    for filt in (jaxnav.EKF(), jaxnav.CKF(augmented=True), jaxnav.UKF()):
        res = jaxnav.run_filter(filt, model, m0, P0, zs, us, has_z, Rs=Rs)
        mk, Pk, ll = m0, P0, 0.0
        for k in range(T):
            mk, Pk, dll = ref.kf_step(
                mk,
                Pk,
                zs[k] if has_z[k] else None,
                us[k],
                p["A"],
                p["Bu"],
                p["B"] @ p["Q"] @ p["B"].T,
                p["H"],
                Rs[k],
            )
            ll += dll
            tree_allclose(res.mean[k], mk, rtol=1e-10, atol=1e-10)
        assert abs(float(res.log_likelihood) - ll) < 1e-9
    with pytest.raises(ValueError, match=r"Rs=\.\.\.\)` must have shape \(40, 2, 2\)"):
        jaxnav.run_filter(jaxnav.EKF(), model, m0, P0, zs, us, has_z, Rs=Rs[:-1])
    bad = Rs.copy()
    bad[np.nonzero(has_z)[0][0]] *= -1
    with pytest.raises(ValueError, match="positive definite on steps where `has_z` is True"):
        jaxnav.run_filter(jaxnav.EKF(), model, m0, P0, zs, us, has_z, Rs=bad)
