"""The Rauch-Tung-Striebel smoother (``jaxnav.rts_smoother``): on linear-Gaussian models every
filter is the exact RTS smoother (a NumPy one written here, itself checked against the batch
Gaussian posterior); blocks and decimation change nothing; gradients match finite differences;
on a nonlinear model the smoother beats the filter; each filter's cross-covariance matches the
NumPy sigma-point moments."""

import functools

import jax
import jax.numpy as jnp
import jaxtyping
import numpy as np
import pytest

import jaxnav
from tests.helpers import (
    FILTERS,
    NONADD_M0,
    NONADD_P0,
    NONADD_Q,
    NONADD_R,
    linear_data,
    linear_model,
    nonadditive_f,
    nonadditive_f_np,
    nonadditive_jacobians,
    range_bearing,
    range_bearing_np,
    tree_allclose,
)
from tests.reference import np_filters as ref

TYPE_ERRORS = (ValueError, jaxtyping.TypeCheckError)
SEVEN = ["ekf", "ckf", "ackf", "ukf", "aukf", "ckf5", "ackf5"]
AUGMENTED = ["ackf", "aukf", "ackf5"]


def test_the_seven_filters_cover_the_registry():
    assert set(jaxnav.filters.FILTER_NAMES) <= set(SEVEN)


# ---- the NumPy reference ------------------------------------------------------------------
def np_rts(A, Bu, Qx, obs, m0, P0, zs, us, has, Rs):
    """Exact KF (sequential updates of the observations ``obs = [(H_j, D_j, R_j)]``, z_j =
    H_j x + D_j u + v, per-step ``Rs[j]`` where not None) and the RTS smoother (Rauch, Tung &
    Striebel 1965). Returns smoothed means, covs, filtered means, covs, log-likelihood."""
    T = len(us)
    m, P, ll = np.asarray(m0, float), np.asarray(P0, float), 0.0
    mf, Pf, mp, Pp = [], [], [], []
    for k in range(T):
        m, P = A @ m + Bu @ us[k], A @ P @ A.T + Qx
        mp.append(m)
        Pp.append(P)
        for j, (H, D, R) in enumerate(obs):
            if has[j][k]:
                Rk = R if Rs[j] is None else Rs[j][k]
                S = H @ P @ H.T + Rk
                nu = zs[j][k] - H @ m - D @ us[k]
                K = P @ H.T @ np.linalg.inv(S)
                m, P = m + K @ nu, P - K @ S @ K.T
                ll += -0.5 * (nu @ np.linalg.solve(S, nu) + np.linalg.slogdet(2 * np.pi * S)[1])
        mf.append(m)
        Pf.append(P)
    ms, Ps = [mf[-1]], [Pf[-1]]
    for k in range(T - 2, -1, -1):
        G = Pf[k] @ A.T @ np.linalg.inv(Pp[k + 1])
        ms.insert(0, mf[k] + G @ (ms[0] - mp[k + 1]))
        Ps.insert(0, Pf[k] + G @ (Ps[0] - Pp[k + 1]) @ G.T)
    return np.array(ms), np.array(Ps), np.array(mf), np.array(Pf), ll


def test_numpy_rts_equals_the_batch_posterior():
    """The reference itself: the smoothed marginals are those of the joint Gaussian posterior
    of x_0..x_{T-1} given every measurement (stacked, one solve)."""
    rng = np.random.default_rng(5)
    n, T = 3, 9
    A = np.eye(n) + 0.2 * rng.standard_normal((n, n))
    Bu = rng.standard_normal((n, 1))
    Qx = np.diag(rng.uniform(0.05, 0.3, n))
    H, D, R = rng.standard_normal((2, n)), rng.standard_normal((2, 1)), np.diag([0.2, 0.4])
    us = rng.standard_normal((T, 1))
    zs = rng.standard_normal((T, 2))
    has = rng.uniform(size=T) > 0.3
    m0, P0 = rng.standard_normal(n), np.diag([1.0, 2.0, 0.5])
    ms, Ps, _, _, _ = np_rts(A, Bu, Qx, [(H, D, R)], m0, P0, [zs], us, [has], [None])
    # Prior of X = (x_0, ..., x_{T-1}): x_k = A x_{k-1} + Bu u_k + w_k, x_{-1} ~ N(m0, P0).
    mean, cov = [], np.zeros((n * T, n * T))
    Ak = [np.linalg.matrix_power(A, k) for k in range(T + 1)]
    x = m0
    for k in range(T):
        x = A @ x + Bu @ us[k]
        mean.append(x)
        for i in range(k + 1):
            C = Ak[k + 1] @ P0 @ Ak[i + 1].T + sum(Ak[k - j] @ Qx @ Ak[i - j].T for j in range(i + 1))
            cov[n * k : n * k + n, n * i : n * i + n] = C
            cov[n * i : n * i + n, n * k : n * k + n] = C.T
    mean = np.concatenate(mean)
    rows = [k for k in range(T) if has[k]]
    Hs = np.zeros((2 * len(rows), n * T))
    for r, k in enumerate(rows):
        Hs[2 * r : 2 * r + 2, n * k : n * k + n] = H
    z = np.concatenate([zs[k] - D @ us[k] for k in rows])
    S = Hs @ cov @ Hs.T + np.kron(np.eye(len(rows)), R)
    K = cov @ Hs.T @ np.linalg.inv(S)
    post_m = mean + K @ (z - Hs @ mean)
    post_P = cov - K @ S @ K.T
    for k in range(T):
        np.testing.assert_allclose(ms[k], post_m[n * k : n * k + n], rtol=1e-10, atol=1e-10)
        np.testing.assert_allclose(
            Ps[k], post_P[n * k : n * k + n, n * k : n * k + n], rtol=1e-10, atol=1e-10
        )


# ---- linear-Gaussian models: every filter is the exact RTS smoother ----------------------
def _additive_problem(T=17):
    """Additive noise, full Q, two observations at their own epochs (the second uses the step
    input, h(x, u) = H x + D u, and has per-step R), missing measurements."""
    rng = np.random.default_rng(11)
    n = 3
    A = np.eye(n) + 0.15 * rng.standard_normal((n, n))
    A = A / max(1.0, 1.05 * np.max(np.abs(np.linalg.eigvals(A))))  # stable
    Bu = rng.standard_normal((n, 1))
    L = 0.3 * rng.standard_normal((n, n))
    Q = L @ L.T + 0.05 * np.eye(n)
    H1, R1 = rng.standard_normal((2, n)), np.diag([0.3, 0.2])
    H2, D2, R2 = rng.standard_normal((1, n)), np.array([[0.7]]), np.array([[0.25]])
    us = rng.standard_normal((T, 1))
    x = np.zeros(n)
    z1, z2 = np.zeros((T, 2)), np.zeros((T, 1))
    Rs2 = rng.uniform(0.1, 0.6, (T, 1, 1))
    for k in range(T):
        x = A @ x + Bu @ us[k] + rng.multivariate_normal(np.zeros(n), Q)
        z1[k] = H1 @ x + rng.multivariate_normal(np.zeros(2), R1)
        z2[k] = H2 @ x + D2 @ us[k] + np.sqrt(Rs2[k, 0]) * rng.standard_normal(1)
    has1 = rng.uniform(size=T) > 0.3
    has2 = np.arange(T) % 3 == 1
    has1[-1] = False  # the last step only predicts (smoothed = filtered there)
    return dict(
        A=A,
        Bu=Bu,
        Q=Q,
        H1=H1,
        R1=R1,
        H2=H2,
        D2=D2,
        R2=R2,
        us=us,
        z1=z1,
        z2=z2,
        has1=has1,
        has2=has2,
        Rs2=Rs2,
        m0=np.array([0.2, -0.1, 0.4]),
        P0=np.diag([1.0, 0.5, 2.0]),
    )


def _additive_model(p):
    A, Bu, H1, H2, D2 = (jnp.asarray(p[k]) for k in ("A", "Bu", "H1", "H2", "D2"))
    o1 = jaxnav.Observation(lambda x: H1 @ x, p["R1"], name="pair")
    o2 = jaxnav.Observation(lambda x, u: H2 @ x + D2 @ u, p["R2"], name="with_input", uses_input=True)
    return jaxnav.Model(
        lambda x, w, u: A @ x + Bu @ u + w, Q=p["Q"], observations=(o1, o2), additive_noise=True
    )


@pytest.mark.parametrize("name", SEVEN)
def test_linear_additive_equals_exact_rts(name):
    p = _additive_problem()
    res = jaxnav.rts_smoother(
        FILTERS[name][0],
        _additive_model(p),
        p["m0"],
        p["P0"],
        (p["z1"], p["z2"]),
        p["us"],
        (p["has1"], p["has2"]),
        Rs=(None, p["Rs2"]),
    )
    ms, Ps, mf, Pf, ll = np_rts(
        p["A"],
        p["Bu"],
        p["Q"],
        [(p["H1"], np.zeros((2, 1)), p["R1"]), (p["H2"], p["D2"], p["R2"])],
        p["m0"],
        p["P0"],
        [p["z1"], p["z2"]],
        p["us"],
        [p["has1"], p["has2"]],
        [None, p["Rs2"]],
    )
    tree_allclose(res.smoothed.mean, ms, rtol=1e-10, atol=1e-10)
    tree_allclose(res.smoothed.cov, Ps, rtol=1e-10, atol=1e-10)
    tree_allclose(res.filtered.mean, mf, rtol=1e-10, atol=1e-10)
    tree_allclose(res.filtered.cov, Pf, rtol=1e-10, atol=1e-10)
    assert abs(float(res.log_likelihood) - ll) < 1e-10 * abs(ll)
    assert bool(res.ok) and res.steps.tolist() == list(range(17))
    # Smoothing uses the later measurements: the smoothed covariance is smaller everywhere but
    # at the end, where it is the filter's.
    tr_s, tr_f = np.trace(Ps, axis1=1, axis2=2), np.trace(Pf, axis1=1, axis2=2)
    assert np.all(tr_s[:-1] < tr_f[:-1]) and tr_s[-1] == pytest.approx(tr_f[-1])


@pytest.mark.parametrize("name", AUGMENTED)
def test_linear_nonadditive_equals_exact_rts(name):
    """x' = A x + Bu u + B w with q < n (the helpers' linear model): the augmented filters draw
    points of N([m; 0], blkdiag(P, Q)) and smooth exactly."""
    p = linear_model(1, n=3, q=2, m=2)
    zs, us, has_z = linear_data(p, T=15, seed=4)
    A, B, Bu, H = (jnp.asarray(p[k]) for k in ("A", "B", "Bu", "H"))
    model = jaxnav.Model(lambda x, w, u: A @ x + Bu @ u + B @ w, lambda x: H @ x, p["Q"], p["R"])
    m0, P0 = np.full(3, 0.3), np.diag([1.0, 1.5, 2.0])
    res = jaxnav.rts_smoother(FILTERS[name][0], model, m0, P0, zs, us, has_z)
    ms, Ps, _, _, ll = np_rts(
        p["A"],
        p["Bu"],
        p["B"] @ p["Q"] @ p["B"].T,
        [(p["H"], np.zeros((2, 1)), p["R"])],
        m0,
        P0,
        [zs],
        us,
        [has_z],
        [None],
    )
    tree_allclose(res.smoothed.mean, ms, rtol=1e-10, atol=1e-10)
    tree_allclose(res.smoothed.cov, Ps, rtol=1e-10, atol=1e-10)
    assert abs(float(res.log_likelihood) - ll) < 1e-10 * abs(ll)


# ---- the cross-covariance of each filter --------------------------------------------------
@pytest.mark.parametrize("name", SEVEN)
def test_smoothing_predict_is_predict_plus_the_cross_covariance(name):
    """On the nonlinear non-additive model: the predicted moments are predict's, bit for bit,
    and C equals the NumPy reference's (P F^T for the EKF, the rule's Cov(x, f(x, w)) for the
    sigma-point filters)."""
    filt, rule, augmented = FILTERS[name]
    model = jaxnav.Model(nonadditive_f, range_bearing, NONADD_Q, NONADD_R)
    m, P = jnp.asarray(NONADD_M0), jnp.asarray(NONADD_P0)
    both = jax.jit(lambda m, P: (filt.predict(model, m, P, None), filt.smoothing_predict(model, m, P, None)))
    (m_p, P_p, _, ok), (m_s, P_s, C, ok_s) = both(m, P)
    np.testing.assert_array_equal(m_s, m_p)
    np.testing.assert_array_equal(P_s, P_p)
    assert bool(ok) and bool(ok_s)
    m0, P0, Q = NONADD_M0, NONADD_P0, NONADD_Q
    if rule is None:
        F, _, _ = nonadditive_jacobians()
        want = P0 @ F(m0, None).T
    elif augmented:
        ma = np.concatenate([m0, np.zeros(2)])
        Pa = np.block([[P0, np.zeros((4, 2))], [np.zeros((2, 4)), Q]])
        want = ref.moments(rule(6), lambda xa: nonadditive_f_np(xa[:4], xa[4:], None), ma, Pa)[2][:4]
    else:
        want = ref.moments(rule(4), lambda x: nonadditive_f_np(x, np.zeros(2), None), m0, P0)[2]
    tree_allclose(C, want, rtol=1e-10, atol=1e-12)


def test_a_filter_without_smoothing_predict_is_refused():
    class Bare(jaxnav.AbstractFilter):
        def predict(self, model, m, P, u):
            return jaxnav.EKF().predict(model, m, P, u)

        def update(self, model, obs, m, P, cache, z, R):
            return jaxnav.EKF().update(model, obs, m, P, cache, z, R)

    model = jaxnav.Model(nonadditive_f, range_bearing, NONADD_Q, NONADD_R)
    zs = np.zeros((3, 2))
    with pytest.raises(TypeError, match="Bare has no smoothing_predict"):
        jaxnav.rts_smoother(Bare(), model, NONADD_M0, NONADD_P0, zs, has_z=np.zeros(3, bool))


# ---- blocks, decimation, gating -----------------------------------------------------------
@functools.cache
def _gated_problem(T=24):
    """The additive problem with a gated first observation: outliers at steps 4-6 and 13;
    4 and 5 are rejected and 6 is forced (gate_reset 2), so the gate count crosses the block
    boundaries 4|5 (B = 5) and 5|6 (B = 6)."""
    p = _additive_problem(T)
    z1 = p["z1"].copy()
    out = np.zeros(T, bool)
    out[[4, 5, 6, 13]] = True
    has1 = p["has1"] | out
    z1[out] += 6.0
    A, Bu, H1, H2, D2 = (jnp.asarray(p[k]) for k in ("A", "Bu", "H1", "H2", "D2"))
    o1 = jaxnav.Observation(lambda x: H1 @ x, p["R1"], name="pair", gate=0.99, gate_reset=2)
    o2 = jaxnav.Observation(lambda x, u: H2 @ x + D2 @ u, p["R2"], uses_input=True)
    model = jaxnav.Model(lambda x, w, u: A @ x + Bu @ u + w, Q=p["Q"], observations=(o1, o2))
    args = (model, p["m0"], p["P0"], (z1, p["z2"]), p["us"], (has1, p["has2"]))
    return args, dict(Rs=(None, p["Rs2"]))


@pytest.mark.parametrize("name", ["ackf", "ekf"])
def test_blocks_equal_the_full_smoother(name):
    """T = 24 with B = 5 (a last block of 4), 6 (none shorter), 23 (a last block of one step)
    and 1: the same
    smoothed and filtered moments (to 1e-12), likelihood, gate counts, as without blocks; the
    gate rejected and forced measurements (the gating decisions are made again per block)."""
    args, kw = _gated_problem()
    filt = FILTERS[name][0]
    full = jaxnav.rts_smoother(filt, *args, **kw)
    if name == "ekf":
        run = jaxnav.run_filter(filt, *args, **kw)
        rej = np.asarray(run.rejected[0])
        assert rej[4] and rej[5] and not rej[6]  # rejections, then a forced acceptance
        tree_allclose(full.filtered.mean, run.mean, rtol=1e-12, atol=1e-12)
        tree_allclose(full.filtered.cov, run.cov, rtol=1e-12, atol=1e-12)
    for B in [5, 6] if name == "ackf" else [1, 23]:
        res = jaxnav.rts_smoother(filt, *args, block=B, **kw)
        tree_allclose(res.smoothed, full.smoothed, rtol=1e-12, atol=1e-12)
        tree_allclose(res.filtered, full.filtered, rtol=1e-12, atol=1e-12)
        assert float(res.log_likelihood) == pytest.approx(float(full.log_likelihood), abs=1e-12)
        assert res.gate_count.tolist() == full.gate_count.tolist()
        assert int(res.health) == int(full.health) == 0


def test_save_and_every_keep_the_asked_steps():
    """``save(mean, cov)`` on the kept steps (2, 5, ..., 20 and the last, 23), with and without
    blocks, equals the full result sliced there."""
    args, kw = _gated_problem()  # the same model as above: the full run is compiled once
    filt = FILTERS["ekf"][0]
    full = jaxnav.rts_smoother(filt, *args, **kw)

    def save(m, P):
        return {"mean": m, "std": jnp.sqrt(jnp.diag(P))}

    steps = [2, 5, 8, 11, 14, 17, 20, 23]
    for block in (None, 6):
        res = jaxnav.rts_smoother(filt, *args, save=save, every=3, block=block, **kw)
        assert res.steps.tolist() == steps
        for got, want in ((res.smoothed, full.smoothed), (res.filtered, full.filtered)):
            assert got["mean"].shape == (8, 3) and got["std"].shape == (8, 3)
            tree_allclose(got["mean"], np.asarray(want.mean)[steps], rtol=1e-12, atol=1e-12)
            std = np.sqrt(np.diagonal(np.asarray(want.cov)[steps], axis1=1, axis2=2))
            tree_allclose(got["std"], std, rtol=1e-12, atol=1e-12)


# ---- differentiability ---------------------------------------------------------------------
@pytest.mark.parametrize("name, block", [("ackf", None), ("ekf", 4)])
def test_gradient_matches_finite_differences(name, block):
    """d/d(log q, log r) of a weighted sum of the smoothed means and variances of the nonlinear
    model (Q = q Q0, R = r R0), by reverse mode under jit, against central differences."""
    rng = np.random.default_rng(2)
    T = 13
    x, zs = NONADD_M0.copy(), np.zeros((T, 2))
    for k in range(T):
        x = nonadditive_f_np(x, rng.multivariate_normal(np.zeros(2), NONADD_Q), None)
        zs[k] = range_bearing_np(x) + rng.multivariate_normal(np.zeros(2), NONADD_R)
    has_z = np.arange(T) % 2 == 0
    wts = jnp.asarray(rng.standard_normal((T, 4)))

    def loss(theta):
        model = jaxnav.Model(
            nonadditive_f, range_bearing, jnp.exp(theta[0]) * NONADD_Q, jnp.exp(theta[1]) * NONADD_R
        )
        res = jaxnav.rts_smoother(
            FILTERS[name][0], model, NONADD_M0, NONADD_P0, zs, has_z=has_z, block=block, throw=False
        )
        var = jnp.diagonal(res.smoothed.cov, axis1=1, axis2=2)
        return jnp.sum(wts * res.smoothed.mean) + jnp.sum(var)

    value_and_grad = jax.jit(jax.value_and_grad(loss))
    theta = jnp.array([0.3, -0.2])
    _, g = value_and_grad(theta)
    h = 1e-5
    for i in range(2):
        e = jnp.zeros(2).at[i].set(h)
        fd = (value_and_grad(theta + e)[0] - value_and_grad(theta - e)[0]) / (2 * h)
        assert abs(float(g[i]) - float(fd)) < 1e-6 * max(1.0, abs(float(fd)))
    assert abs(float(g[0])) > 1e-3 and abs(float(g[1])) > 1e-3  # not vacuous


# ---- nonlinear model -----------------------------------------------------------------------
def test_smoothing_beats_filtering_on_a_nonlinear_model():
    """Coordinated turn seen by range and bearing (non-additive noise), 30 simulated runs of
    60 steps: the smoothed position RMSE is well below the filtered one for each filter."""
    rng = np.random.default_rng(7)
    N, T = 30, 60
    truth, zs = np.zeros((N, T, 4)), np.zeros((N, T, 2))
    for i in range(N):
        x = NONADD_M0 + rng.multivariate_normal(np.zeros(4), NONADD_P0)
        for k in range(T):
            x = nonadditive_f_np(x, rng.multivariate_normal(np.zeros(2), NONADD_Q), None)
            truth[i, k] = x
            zs[i, k] = range_bearing_np(x) + rng.multivariate_normal(np.zeros(2), 16 * NONADD_R)
    model = jaxnav.Model(nonadditive_f, range_bearing, NONADD_Q, 16 * NONADD_R)
    for filt in (jaxnav.EKF(), jaxnav.UKF(augmented=True)):
        run = jax.jit(
            jax.vmap(
                lambda z, filt=filt: jaxnav.rts_smoother(filt, model, NONADD_M0, NONADD_P0, z, throw=False)
            )
        )
        res = run(jnp.asarray(zs))
        assert np.all(np.asarray(res.health) == 0)
        err_f = np.asarray(res.filtered.mean)[..., :2] - truth[..., :2]
        err_s = np.asarray(res.smoothed.mean)[..., :2] - truth[..., :2]
        rmse_f, rmse_s = np.sqrt(np.mean(err_f**2)), np.sqrt(np.mean(err_s**2))
        assert rmse_s < 0.8 * rmse_f, (type(filt).__name__, rmse_s, rmse_f)


# ---- a manifold ----------------------------------------------------------------------------
class Circle(jaxnav.AbstractStateSpace):
    """Unit vectors (cos t, sin t); tangent: the angle step."""

    def tangent_dim(self, n):
        return 1

    def retract(self, x, dx):
        c, s = jnp.cos(dx[0]), jnp.sin(dx[0])
        return jnp.stack([c * x[0] - s * x[1], s * x[0] + c * x[1]])

    def difference(self, y, x):
        return jnp.arctan2(x[0] * y[1] - x[1] * y[0], x[0] * y[0] + x[1] * y[1])[None]

    def mean(self, X, w):
        v = w @ X
        return v / jnp.linalg.norm(v)


def test_ekf_smoother_on_a_manifold_is_the_angle_smoother():
    """A rotating unit vector, turned by u + w and seen through its angle: the error-state EKF
    is the linear KF of the angle, so its smoother (retract / difference in the recursion)
    equals the exact RTS smoother of the angle; the smoothed means stay unit vectors."""
    rng = np.random.default_rng(3)
    T, q, r = 20, 0.02, 0.05
    us = 0.1 * np.sin(np.arange(T) / 3.0)[:, None]
    th = np.cumsum(us[:, 0] + np.sqrt(q) * rng.standard_normal(T)) + 0.1
    zs = (th + np.sqrt(r) * rng.standard_normal(T))[:, None]
    has_z = rng.uniform(size=T) > 0.4

    def f(x, w, u):
        return Circle().retract(x, u + w)

    model = jaxnav.Model(f, lambda x: jnp.arctan2(x[1:], x[:1]), [[q]], [[r]], space=Circle())
    th0, P0 = 0.05, np.array([[0.3]])
    res = jaxnav.rts_smoother(
        jaxnav.EKF(), model, np.array([np.cos(th0), np.sin(th0)]), P0, zs, us, has_z, block=6
    )
    ms, Ps, _, _, _ = np_rts(
        np.eye(1),
        np.eye(1),
        np.array([[q]]),
        [(np.eye(1), np.zeros((1, 1)), np.array([[r]]))],
        np.array([th0]),
        P0,
        [zs],
        us,
        [has_z],
        [None],
    )
    mean = np.asarray(res.smoothed.mean)
    tree_allclose(np.arctan2(mean[:, 1], mean[:, 0]), ms[:, 0], rtol=1e-10, atol=1e-10)
    tree_allclose(res.smoothed.cov, Ps, rtol=1e-10, atol=1e-10)
    tree_allclose(np.linalg.norm(mean, axis=1), np.ones(T), rtol=1e-12, atol=1e-12)


# ---- input validation ----------------------------------------------------------------------
def test_bad_arguments_are_refused():
    model = jaxnav.Model(nonadditive_f, range_bearing, NONADD_Q, NONADD_R)
    call = functools.partial(jaxnav.rts_smoother, jaxnav.EKF(), model, NONADD_M0, NONADD_P0, np.zeros((6, 2)))
    for bad in (0, -3, True):
        with pytest.raises(
            ValueError, match=r"rts_smoother\(block=\.\.\.\)` must be None or an integer >= 1"
        ):
            call(block=bad)
    for bad in (0, False):
        with pytest.raises(ValueError, match=r"rts_smoother\(every=\.\.\.\)` must be an integer >= 1"):
            call(every=bad)
    with pytest.raises(ValueError, match="must be a multiple of every = 3; got 4"):
        call(block=4, every=3)
    # A wrong type: jaxnav's ValueError, or first the annotation check of the test suite's
    # jaxtyping/beartype import hook (pyproject addopts).
    for kw in (dict(block=2.5), dict(block="4"), dict(every=1.0), dict(save="std")):
        with pytest.raises(TYPE_ERRORS, match="block|every|save"):
            call(**kw)
    with pytest.raises(ValueError, match=r"zs=\.\.\.\)` must have shape \(T, 2\)"):
        jaxnav.rts_smoother(jaxnav.EKF(), model, NONADD_M0, NONADD_P0, np.zeros((6, 3)))
