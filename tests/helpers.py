"""Shared test helpers: tolerance-aware comparison and the test models."""

from __future__ import annotations

import functools

import chex
import jax.numpy as jnp
import numpy as np

import jaxnav
from tests.reference import np_filters as ref


def tree_allclose(a, b, *, rtol=1e-10, atol=1e-10):
    """The one comparison helper (chex stays behind this seam)."""
    chex.assert_trees_all_close(a, b, rtol=rtol, atol=atol)


# Filters under test, and the matching NumPy reference rule (None for the EKF).
FILTERS = {
    "ekf": (jaxnav.EKF(), None, False),
    "ckf": (jaxnav.CKF(), ref.cubature_points, False),
    "ackf": (jaxnav.CKF(augmented=True), ref.cubature_points, True),
    "ukf": (
        jaxnav.UKF(alpha=1.0, beta=2.0, kappa=0.5),
        functools.partial(ref.unscented_points, alpha=1.0, beta=2.0, kappa=0.5),
        False,
    ),
    "aukf": (
        jaxnav.UKF(alpha=1.0, beta=2.0, kappa=0.5, augmented=True),
        functools.partial(ref.unscented_points, alpha=1.0, beta=2.0, kappa=0.5),
        True,
    ),
    "ukf_small_alpha": (
        jaxnav.UKF(alpha=0.5, beta=2.0, kappa=0.0),
        functools.partial(ref.unscented_points, alpha=0.5, beta=2.0, kappa=0.0),
        False,
    ),
    "ckf5": (jaxnav.CKF5(), ref.cubature5_points, False),
    "ackf5": (jaxnav.CKF5(augmented=True), ref.cubature5_points, True),
}


# ---- a linear-Gaussian model with non-identity noise gain and a control input -------------
def linear_model(seed=0, n=3, q=2, m=2):
    rng = np.random.default_rng(seed)
    A = np.eye(n) + 0.1 * rng.standard_normal((n, n))
    B = rng.standard_normal((n, q))
    Bu = rng.standard_normal((n, 1))
    H = rng.standard_normal((m, n))
    Q = np.diag(rng.uniform(0.05, 0.2, q))
    R = np.diag(rng.uniform(0.1, 0.5, m))
    return dict(A=A, B=B, Bu=Bu, H=H, Q=Q, R=R)


def linear_data(p, T=40, seed=1, frac_missing=0.3):
    rng = np.random.default_rng(seed)
    n, q = p["B"].shape
    us = rng.standard_normal((T, 1))
    x = np.zeros(n)
    zs = np.zeros((T, p["H"].shape[0]))
    for k in range(T):
        x = p["A"] @ x + p["Bu"] @ us[k] + p["B"] @ rng.multivariate_normal(np.zeros(q), p["Q"])
        zs[k] = p["H"] @ x + rng.multivariate_normal(np.zeros(len(zs[k])), p["R"])
    has_z = rng.uniform(size=T) > frac_missing
    return zs, us, has_z


# ---- a nonlinear model with NON-additive noise: coordinated turn with noisy rate -----------
DT = 0.1


def nonadditive_f_np(x, w, u):
    """State [px, py, speed, heading]; w = [accel noise, turn-rate noise]; u = [turn rate]."""
    del u
    px, py, s, th = x
    om = 0.3 + w[1]
    s_new = s + DT * w[0]
    return np.array(
        [px + DT * s * np.cos(th), py + DT * s * np.sin(th), s_new, th + DT * om + 0.5 * DT * s * w[1]]
    )


def nonadditive_f(x, w, u):
    del u
    px, py, s, th = x
    om = 0.3 + w[1]
    return jnp.stack(
        [
            px + DT * s * jnp.cos(th),
            py + DT * s * jnp.sin(th),
            s + DT * w[0],
            th + DT * om + 0.5 * DT * s * w[1],
        ]
    )


def range_bearing_np(x):
    return np.array([np.hypot(x[0] - 10.0, x[1] + 5.0), np.arctan2(x[1] + 5.0, x[0] - 10.0)])


def range_bearing(x):
    return jnp.stack([jnp.hypot(x[0] - 10.0, x[1] + 5.0), jnp.arctan2(x[1] + 5.0, x[0] - 10.0)])


def nonadditive_jacobians():
    """Analytic F, G, H for the NumPy reference."""

    def F(x, u):
        _, _, s, th = x
        return np.array(
            [
                [1, 0, DT * np.cos(th), -DT * s * np.sin(th)],
                [0, 1, DT * np.sin(th), DT * s * np.cos(th)],
                [0, 0, 1, 0],
                [0, 0, 0, 1.0],
            ]
        )

    def G(x, u):
        s = x[2]
        return np.array([[0, 0], [0, 0], [DT, 0], [0, DT + 0.5 * DT * s]])

    def H(x):
        dx, dy = x[0] - 10.0, x[1] + 5.0
        r2 = dx * dx + dy * dy
        r = np.sqrt(r2)
        return np.array([[dx / r, dy / r, 0, 0], [-dy / r2, dx / r2, 0, 0]])

    return F, G, H


NONADD_Q = np.diag([0.5, 0.05]) ** 2
NONADD_R = np.diag([0.1, 0.01]) ** 2
NONADD_M0 = np.array([0.0, 0.0, 5.0, 0.2])
NONADD_P0 = np.diag([0.5, 0.5, 0.3, 0.1]) ** 2


def nonadditive_data(T=60, seed=3):
    rng = np.random.default_rng(seed)
    x = NONADD_M0 + rng.multivariate_normal(np.zeros(4), NONADD_P0)
    zs = np.zeros((T, 2))
    for k in range(T):
        x = nonadditive_f_np(x, rng.multivariate_normal(np.zeros(2), NONADD_Q), None)
        zs[k] = range_bearing_np(x) + rng.multivariate_normal(np.zeros(2), NONADD_R)
    has_z = np.arange(T) % 3 != 1
    return zs, has_z


def assert_healthy_within_interval(sr: dict, ref: dict) -> None:
    """A float32 case of ``benchmarks/study_float32.py`` (``summary[case]``) is healthy in every run
    (no divergence, no unhealthy or non-finite run, every recorded covariance positive definite)
    and its mean position, velocity and attitude RMSE lie within the float64 reference case's
    Monte-Carlo 95% interval."""
    assert sr["diverged"] == 0 and sr["unhealthy_runs"] == 0 and sr["nonfinite_runs"] == 0
    assert sr["records_not_pd"] == 0 and sr["min_eig_ratio_nav_cov"] > 0
    for key in ("position_m", "velocity_mps", "attitude_deg"):
        m, h = ref[key]["mean"], ref[key]["ci95"]
        assert np.isfinite(h) and h > 0
        assert abs(sr[key]["mean"] - m) <= h, (key, sr[key], ref[key])
