"""Innovation gating (``jaxnav.Observation(gate=, gate_reset=)``): a chi-square test of each
update's NIS, against a brute-force NumPy Kalman filter with the same rule, and recovery."""

import jax.numpy as jnp
import numpy as np
import pytest
from scipy import stats

import jaxnav
from tests.helpers import linear_data, linear_model, tree_allclose


def _gated_kf(A, Qx, H, R, m0, P0, zs, has_z, B, us, thr, reset):
    """Brute force: the exact KF; a measurement whose NIS exceeds ``thr`` is skipped unless
    ``reset`` rejections in a row came before it, and then applied with the prior covariance
    scaled by NIS / thr."""
    m, P, count = m0.copy(), P0.copy(), 0
    means, rejected = [], []
    for k in range(len(zs)):
        m, P = A @ m + B @ us[k], A @ P @ A.T + Qx
        rej = False
        if has_z[k]:
            S = H @ P @ H.T + R
            nu = zs[k] - H @ m
            nis = nu @ np.linalg.solve(S, nu)
            if nis <= thr or (reset is not None and count >= reset):
                if nis > thr:  # forced: inflate the prior
                    P = P * nis / thr
                    S = H @ P @ H.T + R
                K = np.linalg.solve(S, H @ P).T
                m, P = m + K @ nu, P - K @ S @ K.T
                count = 0
            else:
                rej, count = True, count + 1
        means.append(m)
        rejected.append(rej)
    return np.array(means), np.array(rejected)


@pytest.mark.parametrize("name", ["ekf", "ckf", "ackf", "ukf"])
@pytest.mark.parametrize("reset", [None, 2])
def test_gate_equals_brute_force_reference(name, reset):
    """Outliers in 15% of the measurements: every filter rejects exactly those the reference
    rejects and gives the same means."""
    p = linear_model(3, n=3, q=2, m=2)
    zs, us, has_z = linear_data(p, T=60, seed=7, frac_missing=0.1)
    rng = np.random.default_rng(1)
    out = rng.uniform(size=60) < 0.15
    zs = zs + out[:, None] * rng.choice([-1, 1], (60, 2)) * 8.0
    A, B, Bu, H = (jnp.asarray(p[k]) for k in ("A", "B", "Bu", "H"))
    gate = 0.999
    obs = jaxnav.Observation(lambda x: H @ x, p["R"], gate=gate, gate_reset=reset)
    model = jaxnav.Model(lambda x, w, u: A @ x + Bu @ u + B @ w, Q=p["Q"], observations=(obs,))
    filt = {
        "ekf": jaxnav.EKF(),
        "ckf": jaxnav.CKF(),
        "ackf": jaxnav.CKF(augmented=True),
        "ukf": jaxnav.UKF(),
    }[name]
    m0, P0 = np.zeros(3), np.eye(3)
    res = jaxnav.run_filter(filt, model, m0, P0, (zs,), us, (has_z,))
    thr = stats.chi2.ppf(gate, 2)
    ref_m, ref_rej = _gated_kf(
        p["A"], p["B"] @ p["Q"] @ p["B"].T, p["H"], p["R"], m0, P0, zs, has_z, p["Bu"], us, thr, reset
    )
    np.testing.assert_array_equal(np.asarray(res.rejected[0]), ref_rej)
    assert ref_rej.sum() >= 3  # the outliers are there and caught
    tree_allclose(res.mean, ref_m, rtol=1e-9, atol=1e-9)
    # A rejected measurement contributes nothing to the likelihood.
    assert np.all(np.asarray(res.step_log_likelihood)[ref_rej] == 0.0)


def _jump_model(gate, reset):
    """A random walk observed directly: x_k = x_{k-1} + w, z = x + v (scalar)."""
    obs = jaxnav.Observation(lambda x: x, jnp.eye(1) * 0.01, gate=gate, gate_reset=reset)
    return jaxnav.Model(lambda x, w, u: x + w, Q=jnp.eye(1) * 1e-4, observations=(obs,))


def test_recovers_after_a_true_jump():
    """The measured quantity jumps by 5 m (500 sigma): the gate rejects ``gate_reset`` updates,
    then accepts the next one and follows; without a reset it locks itself out."""
    T, k_jump = 40, 10
    zs = np.where(np.arange(T) < k_jump, 0.0, 5.0)[:, None]
    res = jaxnav.run_filter(jaxnav.EKF(), _jump_model(0.9999, 3), np.zeros(1), np.eye(1) * 0.01, (zs,))
    rej = np.asarray(res.rejected[0])
    np.testing.assert_array_equal(np.flatnonzero(rej), [k_jump, k_jump + 1, k_jump + 2])
    assert abs(float(res.mean[-1, 0]) - 5.0) < 0.05
    locked = jaxnav.run_filter(jaxnav.EKF(), _jump_model(0.9999, None), np.zeros(1), np.eye(1) * 0.01, (zs,))
    assert np.all(np.asarray(locked.rejected[0])[k_jump:]) and abs(float(locked.mean[-1, 0])) < 0.05


def test_accepts_after_a_long_outage():
    """After a long stretch without measurements the covariance has grown, so a measurement
    far from the old estimate is consistent and accepted at once."""
    T = 400
    has = np.zeros(T, bool)
    has[:5] = True
    has[-1] = True
    zs = np.zeros((T, 1))
    zs[-1] = 0.5  # 0.5 m after 395 steps of a random walk with sigma 0.01 per step (0.2 m)
    res = jaxnav.run_filter(
        jaxnav.CKF(), _jump_model(0.999, None), np.zeros(1), np.eye(1) * 0.01, (zs,), has_z=(has,)
    )
    assert not np.asarray(res.rejected[0]).any()
    assert float(res.mean[-1, 0]) > 0.3


def test_gate_arguments_checked():
    with pytest.raises(ValueError, match=r"gate=...\)` must be a probability in \(0, 1\)"):
        jaxnav.Observation(lambda x: x, jnp.eye(1), gate=1.5)
    with pytest.raises(ValueError, match=r"gate_reset=...\)` must be an integer >= 1"):
        jaxnav.Observation(lambda x: x, jnp.eye(1), gate=0.99, gate_reset=0)


@pytest.mark.parametrize("dim,gate", [(1, 0.99), (2, 0.999), (3, 0.95), (6, 0.9999)])
def test_gate_threshold_and_chi2_interval_are_scipy_chi2_quantiles(dim, gate):
    """The gate's NIS threshold and the NEES/NIS bands of an N-run average are chi-square
    quantiles, taken through ``scipy.special`` (cheaper to import): the values of
    ``scipy.stats.chi2.ppf``, to the last bit or two (the same ``gammaincinv``)."""
    obs = jaxnav.Observation(lambda x: x[:dim], jnp.eye(dim), gate=gate)
    assert obs.gate_threshold() == pytest.approx(float(stats.chi2.ppf(gate, dim)), rel=1e-14)
    n = 137
    lo, hi = jaxnav.chi2_interval(dim, n)
    assert lo == pytest.approx(float(stats.chi2.ppf(0.025, dim * n) / n), rel=1e-14)
    assert hi == pytest.approx(float(stats.chi2.ppf(0.975, dim * n) / n), rel=1e-14)
    assert lo < dim < hi
