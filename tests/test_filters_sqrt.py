"""Square-root filters (jaxnav/filters/_sqrt.py): the factor algebra against NumPy, every
square-root filter against the exact Kalman filter and against its covariance form, the
negative-weight rules, jit / vmap / grad, the smoother and the registry names."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxnav
from jaxnav.filters._sqrt import chol_downdate, tria, weighted_tria
from tests.helpers import (
    NONADD_M0,
    NONADD_P0,
    NONADD_Q,
    NONADD_R,
    linear_data,
    linear_model,
    nonadditive_data,
    nonadditive_f,
    range_bearing,
    tree_allclose,
)
from tests.reference import np_filters as ref

# (square-root filter, its covariance form); "ukf_small_alpha" and the fifth-degree rules have
# negative covariance weights in the dimensions used below (checked in _negative_weights).
PAIRS = {
    "ekf": (jaxnav.SqrtEKF(), jaxnav.EKF()),
    "ckf": (jaxnav.CKF(sqrt=True), jaxnav.CKF()),
    "ackf": (jaxnav.CKF(augmented=True, sqrt=True), jaxnav.CKF(augmented=True)),
    "ukf": (jaxnav.UKF(kappa=0.5, sqrt=True), jaxnav.UKF(kappa=0.5)),
    "ukf_small_alpha": (jaxnav.UKF(alpha=0.5, sqrt=True), jaxnav.UKF(alpha=0.5)),
    "aukf_small_alpha": (
        jaxnav.UKF(alpha=0.5, augmented=True, sqrt=True),
        jaxnav.UKF(alpha=0.5, augmented=True),
    ),
    "ckf5": (jaxnav.CKF5(sqrt=True), jaxnav.CKF5()),
    "ackf5": (jaxnav.CKF5(augmented=True, sqrt=True), jaxnav.CKF5(augmented=True)),
}
NEGATIVE = ["ukf_small_alpha", "aukf_small_alpha", "ckf5", "ackf5"]


def _negative_weights(filt, d, q):
    """Whether ``filt``'s rule has a negative covariance weight in its point dimension."""
    dim = filt.sigma_point_dim(d, q)
    return dim is not None and bool(np.min(filt.rule.unit_points(dim)[2]) < 0)


# ---- the factor algebra ------------------------------------------------------------------
def test_tria_is_the_cholesky_factor_of_the_gram_matrix():
    rng = np.random.default_rng(0)
    A = rng.standard_normal((4, 9))
    L = np.asarray(tria(jnp.asarray(A)))
    np.testing.assert_allclose(L, np.linalg.cholesky(A @ A.T), rtol=1e-12, atol=1e-12)
    assert np.all(np.triu(L, 1) == 0)


def test_downdate_and_signed_weights_against_numpy():
    rng = np.random.default_rng(1)
    D = rng.standard_normal((3, 8))
    w = np.array([0.3, 0.2, 0.2, 0.2, 0.1, 0.1, -0.05, -0.02])
    E = rng.standard_normal((3, 2))
    P = (D * w) @ D.T + E @ E.T
    assert np.all(np.linalg.eigvalsh(P) > 0)
    L = np.asarray(weighted_tria(jnp.asarray(D), w, jnp.asarray(E)))
    np.testing.assert_allclose(L, np.linalg.cholesky(P), rtol=1e-12, atol=1e-12)
    # A downdate to a matrix that is not positive definite gives NaN, not a wrong factor.
    L0 = jnp.asarray(np.linalg.cholesky(np.eye(3)))
    bad = chol_downdate(L0, jnp.asarray([[0.0, 1.5, 0.0]]))
    assert not bool(jnp.all(jnp.isfinite(jnp.diagonal(bad))))


# ---- linear-Gaussian: the exact Kalman filter --------------------------------------------
@pytest.mark.parametrize("name", list(PAIRS))
def test_linear_model_equals_exact_kalman_filter(name):
    p = linear_model(3, n=5, q=2, m=2)  # n = 5 (5 + 2 augmented): the fifth-degree weights < 0
    zs, us, has_z = linear_data(p, T=50, seed=13)
    A, B, Bu, H = (jnp.asarray(p[k]) for k in ("A", "B", "Bu", "H"))
    model = jaxnav.Model(lambda x, w, u: A @ x + Bu @ u + B @ w, lambda x: H @ x, p["Q"], p["R"])
    m0, P0 = np.full(5, 0.3), np.diag(np.linspace(1.0, 2.0, 5))
    filt = PAIRS[name][0]
    assert filt.carries_factor()
    assert _negative_weights(filt, 5, 2) == (name in NEGATIVE)
    res = jaxnav.run_filter(filt, model, m0, P0, zs, us, has_z)
    means, covs, ll = ref.run_kf(
        p["A"], p["B"] @ p["Q"] @ p["B"].T, p["H"], p["R"], m0, P0, zs, has_z, B=p["Bu"], us=us
    )
    tree_allclose(res.mean, means, rtol=1e-10, atol=1e-10)
    tree_allclose(res.cov, covs, rtol=1e-10, atol=1e-10)
    assert abs(float(res.log_likelihood) - ll) < 1e-10 * max(1.0, abs(ll))
    assert bool(res.ok)


# ---- nonlinear, non-additive noise: the covariance form to round-off ----------------------
def _nonadd_model(Q=NONADD_Q, R=NONADD_R):
    return jaxnav.Model(nonadditive_f, range_bearing, Q, R)


# The negative-weight rules and the EKF in the default tier (the ACKF is in the float32, jit /
# grad and Monte-Carlo tests); the others slow.
_DEFAULT = ["ekf", *NEGATIVE]


@pytest.mark.parametrize(
    "name", [n if n in _DEFAULT else pytest.param(n, marks=pytest.mark.slow) for n in PAIRS]
)
def test_equals_covariance_form_on_a_nonlinear_model(name):
    sq, cov = PAIRS[name]
    zs, has_z = nonadditive_data(T=50)
    a = jaxnav.run_filter(sq, _nonadd_model(), NONADD_M0, NONADD_P0, zs, has_z=has_z)
    b = jaxnav.run_filter(cov, _nonadd_model(), NONADD_M0, NONADD_P0, zs, has_z=has_z)
    tree_allclose(
        (a.mean, a.cov, a.pred_mean, a.pred_cov, a.innovation, a.innovation_cov, a.nis),
        (b.mean, b.cov, b.pred_mean, b.pred_cov, b.innovation, b.innovation_cov, b.nis),
        rtol=1e-10,
        atol=1e-12,
    )
    assert abs(float(a.log_likelihood - b.log_likelihood)) < 1e-10 * abs(float(b.log_likelihood))
    assert bool(a.ok)


# ---- transformations ---------------------------------------------------------------------
def test_jit_vmap_and_gradient():
    filt = jaxnav.CKF(augmented=True, sqrt=True)
    batch = np.stack([nonadditive_data(T=30, seed=s)[0] for s in range(3)])
    _, has_z = nonadditive_data(T=30)

    def loglik(log_q0, z):
        Q = jnp.diag(jnp.stack([jnp.exp(log_q0), jnp.asarray(NONADD_Q[1, 1])]))
        return jaxnav.run_filter(
            filt, _nonadd_model(Q=Q), NONADD_M0, NONADD_P0, z, has_z=has_z, throw=False
        ).log_likelihood

    x0 = jnp.log(jnp.asarray(NONADD_Q[0, 0]))
    eager = [float(loglik(x0, z)) for z in batch]
    jitted = jax.jit(jax.vmap(loglik, in_axes=(None, 0)))(x0, batch)
    np.testing.assert_allclose(np.asarray(jitted), eager, rtol=1e-12)
    g = float(jax.grad(loglik)(x0, batch[0]))
    eps = 1e-5
    fd = float(loglik(x0 + eps, batch[0]) - loglik(x0 - eps, batch[0])) / (2 * eps)
    assert abs(fd) > 1e-3  # the parameter matters: the comparison is not vacuous
    np.testing.assert_allclose(g, fd, rtol=1e-6)


# ---- smoother ----------------------------------------------------------------------------
@pytest.mark.parametrize(
    "name, block",
    [
        ("ukf_small_alpha", 7),
        ("ekf", None),
        pytest.param("ukf_small_alpha", None, marks=pytest.mark.slow),
        pytest.param("ackf", 7, marks=pytest.mark.slow),
        pytest.param("ackf5", None, marks=pytest.mark.slow),
    ],
)
def test_square_root_smoother_equals_the_covariance_form(name, block):
    """The square-root RTS smoother (factor recursion, negative weights by downdates) against
    the covariance-form smoother, unblocked and blocked."""
    sq, cov = PAIRS[name]
    zs, has_z = nonadditive_data(T=40)
    args = (_nonadd_model(), NONADD_M0, NONADD_P0, zs)
    a = jaxnav.rts_smoother(sq, *args, has_z=has_z, block=block)
    b = jaxnav.rts_smoother(cov, *args, has_z=has_z, block=block)
    tree_allclose(
        (a.smoothed.mean, a.smoothed.cov, a.filtered.cov, a.log_likelihood),
        (b.smoothed.mean, b.smoothed.cov, b.filtered.cov, b.log_likelihood),
        rtol=1e-10,
        atol=1e-12,
    )
    assert bool(a.ok)
    assert float(jnp.max(jnp.abs(b.smoothed.cov - b.filtered.cov))) > 1e-2  # smoothing matters


# ---- selection ---------------------------------------------------------------------------
def test_registry_names_and_carry_conversions():
    from jaxnav.filters import FILTER_NAMES, SQRT_FILTER_NAMES, display_name, make_filter

    assert SQRT_FILTER_NAMES == tuple("sr" + n for n in FILTER_NAMES)
    assert not set(SQRT_FILTER_NAMES) & set(FILTER_NAMES)  # the studies' defaults unchanged
    f = make_filter("srackf")
    assert isinstance(f, jaxnav.SqrtSigmaPointFilter) and f.augmented
    assert f == jaxnav.CKF(augmented=True, sqrt=True)
    assert make_filter("srukf") == jaxnav.UKF(sqrt=True)
    assert isinstance(make_filter("srekf"), jaxnav.SqrtEKF)
    assert display_name("sraukf") == "SR-AUKF"
    assert not jaxnav.CKF().carries_factor()
    with pytest.raises(ValueError, match="srackf"):
        make_filter("sr-ackf")
    P = jnp.asarray([[2.0, 0.3], [0.3, 1.0]])
    L = f.carry_from_cov(P)
    np.testing.assert_allclose(np.asarray(L), np.linalg.cholesky(np.asarray(P)), rtol=1e-14)
    np.testing.assert_allclose(
        np.asarray(f.cov_from_carry(f.scale_carry(L, 3.0))), 3.0 * np.asarray(P), rtol=1e-14
    )


# ---- float32 on an ill-conditioned model -------------------------------------------------
def _ill_conditioned(T=50):
    """Constant velocity, the position measured to 1e-3 from a prior of variance 1e6: the
    covariance update ``P - K S K^T`` cancels about 12 digits on the first steps."""
    A = np.array([[1.0, 1.0], [0.0, 1.0]])
    H = np.array([[1.0, 0.0]])
    Q = 1e-6 * np.array([[1 / 3, 1 / 2], [1 / 2, 1.0]])
    R = np.array([[1e-6]])
    rng = np.random.default_rng(0)
    x, zs = np.zeros(2), []
    for _ in range(T):
        x = A @ x + rng.multivariate_normal(np.zeros(2), Q)
        zs.append(H @ x + rng.normal(0.0, 1e-3, 1))
    return A, H, Q, R, np.diag([1e6, 1e6]), np.array(zs)


@pytest.mark.parametrize(
    "sq, cov",
    [(jaxnav.SqrtEKF(), jaxnav.EKF()), (jaxnav.CKF(augmented=True, sqrt=True), jaxnav.CKF(augmented=True))],
    ids=["ekf", "ackf"],
)
def test_float32_square_root_stays_healthy_where_the_covariance_form_fails(sq, cov):
    A, H, Q, R, P0, zs = _ill_conditioned()
    means, covs, ll = ref.run_kf(A, Q, H, R, np.zeros(2), P0, zs, np.ones(len(zs), bool))
    f32 = np.float32
    with jax.enable_x64(False):
        Aj, Hj = jnp.asarray(A, f32), jnp.asarray(H, f32)
        model = jaxnav.Model(
            lambda x, w, u: Aj @ x + w, lambda x: Hj @ x, Q.astype(f32), R.astype(f32), additive_noise=True
        )
        args = (model, np.zeros(2, f32), P0.astype(f32), zs.astype(f32))
        a = jaxnav.run_filter(sq, *args, throw=False)
        b = jaxnav.run_filter(cov, *args, throw=False)
    assert a.mean.dtype == jnp.float32 and a.cov.dtype == jnp.float32
    assert not bool(b.ok)  # the covariance form loses positive definiteness in float32
    assert bool(a.ok)
    assert np.all(np.linalg.eigvalsh(np.asarray(a.cov, np.float64)) > 0)
    # within a few percent of a standard deviation of the exact float64 filter at every step
    err = (np.asarray(a.mean, np.float64) - means) / np.sqrt(np.diagonal(covs, axis1=1, axis2=2))
    assert np.max(np.abs(err)) < 0.05
    assert abs(float(a.log_likelihood) - ll) < 2.5e-4 * abs(ll)


def test_gate_reset_inflation_equals_the_covariance_form():
    """A forced acceptance after ``gate_reset`` rejections inflates the prior by NIS / threshold
    (``scale_carry``: ``sqrt(s) L`` for a factor); a 5 m jump of a random walk."""
    obs = jaxnav.Observation(lambda x: x[:1], jnp.eye(1) * 0.01, gate=0.9999, gate_reset=3)
    model = jaxnav.Model(lambda x, w, u: x + w, Q=jnp.eye(2) * 1e-4, observations=(obs,))
    zs = np.where(np.arange(30) < 10, 0.0, 5.0)[:, None]
    P0 = np.array([[0.01, 0.002], [0.002, 0.02]])
    a = jaxnav.run_filter(jaxnav.CKF(sqrt=True), model, np.zeros(2), P0, (zs,))
    b = jaxnav.run_filter(jaxnav.CKF(), model, np.zeros(2), P0, (zs,))
    np.testing.assert_array_equal(np.flatnonzero(np.asarray(a.rejected[0])), [10, 11, 12])
    tree_allclose(
        (a.mean, a.cov, a.log_likelihood), (b.mean, b.cov, b.log_likelihood), rtol=1e-10, atol=1e-12
    )
    assert abs(float(a.mean[-1, 0]) - 5.0) < 0.05


@pytest.mark.slow  # two vmapped compilations of the Monte-Carlo engine
def test_monte_carlo_engine_by_name_equals_the_covariance_form():
    """``run_model_mc`` with a square-root registry name: the NEES / NIS it accumulates from the
    kept covariances (``L L^T``) and its recorded steps equal the covariance form's."""
    res = jaxnav.run_model_mc(
        ["ackf", "srackf"], _nonadd_model(), NONADD_M0, NONADD_P0, T=30, runs=3, record_every=5
    )
    a, b = res.per_filter["srackf"], res.per_filter["ackf"]
    assert np.all(a.healthy)
    tree_allclose(
        (a.sq_err_sum, a.nees, a.nees_sum, a.nis_sum, a.log_likelihood),
        (b.sq_err_sum, b.nees, b.nees_sum, b.nis_sum, b.log_likelihood),
        rtol=1e-9,
        atol=1e-12,
    )


def test_float32_square_root_smoother_stays_healthy():
    """The square-root RTS smoother in float32 on the ill-conditioned model: healthy at every
    step, with positive definite covariances, and from step 1 on within a few percent of a
    standard deviation of the float64 smoother (covariance form, which the smoother tests check
    against the exact RTS smoother). Step 0 is left out of the accuracy check: there the
    prior's velocity variance 1e6 meets the 1e-6 position variance, the gain's solve with
    ``P-_1`` is conditioned near 1e12, and no float32 arithmetic resolves it (measured: 260
    standard deviations off in one component; the float64 square-root form is within 1e-4)."""
    A, H, Q, R, P0, zs = _ill_conditioned()

    def smooth(filt, dtype):
        Aj, Hj = jnp.asarray(A, dtype), jnp.asarray(H, dtype)
        model = jaxnav.Model(
            lambda x, w, u: Aj @ x + w,
            lambda x: Hj @ x,
            Q.astype(dtype),
            R.astype(dtype),
            additive_noise=True,
        )
        return jaxnav.rts_smoother(
            filt, model, np.zeros(2, dtype), P0.astype(dtype), zs.astype(dtype), throw=False
        )

    ref64 = smooth(jaxnav.EKF(), np.float64)
    with jax.enable_x64(False):
        a = smooth(jaxnav.SqrtEKF(), np.float32)
    assert a.smoothed.cov.dtype == jnp.float32 and bool(a.ok)
    std = np.sqrt(np.diagonal(np.asarray(ref64.smoothed.cov), axis1=1, axis2=2))
    err = (np.asarray(a.smoothed.mean, np.float64) - np.asarray(ref64.smoothed.mean)) / std
    assert np.max(np.abs(err[1:])) < 0.05
    assert np.all(np.linalg.eigvalsh(np.asarray(a.smoothed.cov, np.float64)) > 0)
