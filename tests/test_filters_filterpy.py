"""Nonlinear additive-noise model: CKF and UKF match FilterPy."""

import jax.numpy as jnp
import numpy as np
import pytest
from filterpy.kalman import CubatureKalmanFilter, MerweScaledSigmaPoints, UnscentedKalmanFilter
from filterpy.kalman.CubatureKalmanFilter import spherical_radial_sigmas
from scipy.stats import multivariate_normal

import jaxnav
from tests.helpers import tree_allclose

DT = 0.1
Q = np.diag([0.01, 0.01, 0.05, 0.02])
R = np.diag([0.2, 0.01])
M0 = np.array([1.0, 0.5, 2.0, -1.0])
P0 = np.diag([0.5, 0.5, 0.2, 0.2])


def a_np(x):
    return np.array(
        [
            x[0] + DT * x[2],
            x[1] + DT * x[3],
            x[2] - DT * np.sin(x[0]),
            x[3] - DT * 0.5 * x[2] * x[3] / (1 + x[2] ** 2),
        ]
    )


def a_jnp(x):
    return jnp.stack(
        [
            x[0] + DT * x[2],
            x[1] + DT * x[3],
            x[2] - DT * jnp.sin(x[0]),
            x[3] - DT * 0.5 * x[2] * x[3] / (1 + x[2] ** 2),
        ]
    )


def h_np(x):
    return np.array([np.hypot(x[0] + 3.0, x[1] + 4.0), np.arctan2(x[1] + 4.0, x[0] + 3.0)])


def h_jnp(x):
    return jnp.stack([jnp.hypot(x[0] + 3.0, x[1] + 4.0), jnp.arctan2(x[1] + 4.0, x[0] + 3.0)])


def _data(T=50, seed=0):
    rng = np.random.default_rng(seed)
    x = M0.copy()
    zs = np.zeros((T, 2))
    for k in range(T):
        x = a_np(x) + rng.multivariate_normal(np.zeros(4), Q)
        zs[k] = h_np(x) + rng.multivariate_normal(np.zeros(2), R)
    return zs


MODEL = jaxnav.Model(lambda x, w, u: a_jnp(x) + w, h_jnp, Q, R)


def _run_filterpy(kf, zs, redraw):
    # FilterPy's CKF keeps column vectors (its transform returns (n, 1) means).
    column = isinstance(kf, CubatureKalmanFilter)
    kf.x, kf.P = (M0[:, None] if column else M0.copy()), P0.copy()
    kf.Q, kf.R = Q.copy(), R.copy()
    means, covs, ll = [], [], 0.0
    for z in zs:
        kf.predict()
        if redraw:  # FilterPy's CKF reuses the propagated points; jaxnav's plain CKF redraws.
            kf.sigmas_f = spherical_radial_sigmas(kf.x, kf.P)
        kf.update(z[:, None] if column else z)
        means.append(kf.x.ravel().copy())
        covs.append(kf.P.copy())
        # FilterPy 2.0's CKF.log_likelihood mis-broadcasts; score its own innovation and S.
        y = kf.y.ravel()
        ll += multivariate_normal.logpdf(y, mean=np.zeros(len(y)), cov=kf.S)
    return np.array(means), np.array(covs), ll


def test_ckf_matches_filterpy():
    zs = _data()
    kf = CubatureKalmanFilter(4, 2, DT, hx=h_np, fx=lambda x, dt: a_np(x))
    means, covs, ll = _run_filterpy(kf, zs, redraw=True)
    res = jaxnav.run_filter(jaxnav.CKF(), MODEL, M0, P0, zs)
    tree_allclose(res.mean, means, rtol=1e-8, atol=1e-8)
    tree_allclose(res.cov, covs, rtol=1e-8, atol=1e-8)
    assert abs(float(res.log_likelihood) - ll) < 1e-8 * abs(ll)


@pytest.mark.parametrize("alpha, beta, kappa", [(1.0, 2.0, 0.0), (0.5, 2.0, 1.0), (1.0, 0.0, -1.0)])
def test_ukf_matches_filterpy(alpha, beta, kappa):
    zs = _data(seed=1)
    pts = MerweScaledSigmaPoints(4, alpha=alpha, beta=beta, kappa=kappa)
    kf = UnscentedKalmanFilter(4, 2, DT, hx=h_np, fx=lambda x, dt: a_np(x), points=pts)
    means, covs, ll = _run_filterpy(kf, zs, redraw=False)  # FilterPy's UKF redraws itself
    res = jaxnav.run_filter(jaxnav.UKF(alpha=alpha, beta=beta, kappa=kappa), MODEL, M0, P0, zs)
    tree_allclose(res.mean, means, rtol=1e-8, atol=1e-8)
    tree_allclose(res.cov, covs, rtol=1e-8, atol=1e-8)
    assert abs(float(res.log_likelihood) - ll) < 1e-8 * abs(ll)


@pytest.mark.parametrize("filt", [jaxnav.EKF(), jaxnav.CKF(), jaxnav.UKF(), jaxnav.CKF(augmented=True)])
def test_additive_noise_flag_changes_nothing_but_the_work(filt):
    zs = _data(T=30, seed=2)
    flagged = jaxnav.Model(lambda x, w, u: a_jnp(x) + w, h_jnp, Q, R, additive_noise=True)
    r1 = jaxnav.run_filter(filt, MODEL, M0, P0, zs)
    r2 = jaxnav.run_filter(filt, flagged, M0, P0, zs)
    tree_allclose(
        (r1.mean, r1.cov, r1.log_likelihood), (r2.mean, r2.cov, r2.log_likelihood), rtol=1e-12, atol=1e-12
    )
    bad = jaxnav.Model(
        lambda x, w, u: a_jnp(x) + jnp.concatenate([w, w]), h_jnp, Q[:2, :2], R, additive_noise=True
    )
    with pytest.raises(ValueError, match=r"additive_noise=True\)` needs Q of the tangent size \(4, 4\)"):
        jaxnav.run_filter(filt, bad, M0, P0, zs)
