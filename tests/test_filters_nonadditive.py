"""Non-additive process noise: plain and augmented filters differ, each matches the NumPy
reference written from the equations (tests/reference/np_filters.py)."""

import equinox as eqx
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
    nonadditive_f_np,
    nonadditive_jacobians,
    range_bearing,
    range_bearing_np,
    tree_allclose,
)
from tests.reference import np_filters as ref

MODEL = jaxnav.Model(nonadditive_f, range_bearing, NONADD_Q, NONADD_R)


def _reference(name, zs, has_z):
    _, rule, augmented = FILTERS[name]
    F, G, H = nonadditive_jacobians()
    args = (NONADD_Q, NONADD_R)
    if rule is None:
        return ref.run_ekf(
            nonadditive_f_np, range_bearing_np, *args, F, G, H, NONADD_M0, NONADD_P0, zs, None, has_z
        )
    return ref.run_sigma(
        rule, augmented, nonadditive_f_np, range_bearing_np, *args, G, NONADD_M0, NONADD_P0, zs, None, has_z
    )


@pytest.mark.parametrize("name", list(FILTERS))
def test_matches_numpy_reference(name):
    zs, has_z = nonadditive_data()
    res = jaxnav.run_filter(FILTERS[name][0], MODEL, NONADD_M0, NONADD_P0, zs, has_z=has_z)
    means, covs, ll = _reference(name, zs, has_z)
    tree_allclose(res.mean, means, rtol=1e-9, atol=1e-9)
    tree_allclose(res.cov, covs, rtol=1e-9, atol=1e-11)
    assert abs(float(res.log_likelihood) - ll) < 1e-8 * abs(ll)


@pytest.mark.parametrize("plain, augmented", [("ckf", "ackf"), ("ukf", "aukf"), ("ckf5", "ackf5")])
def test_plain_and_augmented_differ(plain, augmented):
    zs, has_z = nonadditive_data()
    r1 = jaxnav.run_filter(FILTERS[plain][0], MODEL, NONADD_M0, NONADD_P0, zs, has_z=has_z)
    r2 = jaxnav.run_filter(FILTERS[augmented][0], MODEL, NONADD_M0, NONADD_P0, zs, has_z=has_z)
    # The noise enters through s * w (state-dependent gain), so the two forms must differ
    # by much more than round-off, while both stay sensible.
    assert float(jnp.max(jnp.abs(r1.cov - r2.cov))) > 1e-6
    assert float(jnp.max(jnp.abs(r1.mean - r2.mean))) > 1e-6
    assert float(jnp.max(jnp.abs(r1.mean - r2.mean))) < 1.0


def test_augmented_reuses_points_in_update():
    """A single step: ACKF's update uses the propagated points of N([m;0], blkdiag(P, Q))."""
    zs, _ = nonadditive_data(T=1)
    res = jaxnav.run_filter(jaxnav.CKF(augmented=True), MODEL, NONADD_M0, NONADD_P0, zs)
    X, wm, wc = ref.cubature_points(6)
    L = np.linalg.cholesky(np.block([[NONADD_P0, np.zeros((4, 2))], [np.zeros((2, 4)), NONADD_Q]]))
    pts = np.concatenate([NONADD_M0, [0.0, 0.0]]) + X @ L.T
    Y = np.array([nonadditive_f_np(p[:4], p[4:], None) for p in pts])
    Z = np.array([range_bearing_np(y) for y in Y])
    m_pred, z_hat = wm @ Y, wm @ Z
    Pxz = ((Y - m_pred) * wc[:, None]).T @ (Z - z_hat)
    S = ((Z - z_hat) * wc[:, None]).T @ (Z - z_hat) + NONADD_R
    tree_allclose(res.mean[0], m_pred + Pxz @ np.linalg.solve(S, zs[0] - z_hat), rtol=1e-11)


# In one step w[0] moves only the speed x[2] and w[1] only the heading x[3] (a true scope).
SCOPED = jaxnav.Model(
    nonadditive_f, range_bearing, NONADD_Q, NONADD_R, noise_scope=((0, 1, 2, 3), (1, 2, 3, 4))
)


@pytest.mark.parametrize("name", ["ackf", "aukf", "ackf5", "ekf", "ckf", "ukf"])
def test_noise_scope_gives_the_same_filter(name):
    """With ``Model.noise_scope`` the augmented filters evaluate only the declared components at
    the noise-only points (CKF5's mixed-noise points stay full), and the EKF and the plain
    filters take those noise columns of ``G`` from the declared components alone: the same
    filter as without it; a false scope changes the result, so the declaration is really used."""
    filt = FILTERS[name][0]
    zs, has_z = nonadditive_data()
    full = jaxnav.run_filter(filt, MODEL, NONADD_M0, NONADD_P0, zs, has_z=has_z)
    scoped = jaxnav.run_filter(filt, SCOPED, NONADD_M0, NONADD_P0, zs, has_z=has_z)
    tree_allclose(scoped.mean, full.mean, rtol=1e-12, atol=1e-12)
    tree_allclose(scoped.cov, full.cov, rtol=1e-12, atol=1e-14)
    tree_allclose(scoped.log_likelihood, full.log_likelihood, rtol=1e-12)
    wrong = jaxnav.Model(nonadditive_f, range_bearing, NONADD_Q, NONADD_R, noise_scope=((1, 2, 2, 3),))
    bad = jaxnav.run_filter(filt, wrong, NONADD_M0, NONADD_P0, zs, has_z=has_z)
    assert float(jnp.max(jnp.abs(bad.mean - full.mean))) > 1e-4


@pytest.mark.parametrize("state", [True, False])
@pytest.mark.parametrize("model", [MODEL, SCOPED], ids=["unscoped", "scoped"])
def test_process_jacobians_match_jacfwd(model, state):
    """The EKF's and the plain filters' ``F`` and ``G`` (one shared forward-mode pass; a
    scoped block's columns from its declared components) against ``jax.jacfwd`` of
    ``f(m + e, w, u) - f(m, 0, u)`` and the closed-form Jacobians of the test model."""
    import jax

    from jaxnav.filters._filters import _process_jacobians

    m = jnp.asarray(NONADD_M0) + jnp.array([0.3, -0.2, 0.4, 0.1])
    f0, F, G = jax.jit(lambda m: _process_jacobians(model, m, None, state=state, noise=True))(m)
    J = jax.jacfwd(lambda v: nonadditive_f(m + v[:4], v[4:], None))(jnp.zeros(6))
    np.testing.assert_allclose(np.asarray(f0), np.asarray(nonadditive_f(m, jnp.zeros(2), None)), rtol=1e-15)
    np.testing.assert_allclose(np.asarray(G), np.asarray(J[:, 4:]), rtol=1e-13, atol=1e-15)
    F_cf, G_cf, _ = nonadditive_jacobians()
    np.testing.assert_allclose(np.asarray(G), G_cf(np.asarray(m), None), rtol=1e-12, atol=1e-15)
    if state:
        np.testing.assert_allclose(np.asarray(F), np.asarray(J[:, :4]), rtol=1e-13, atol=1e-15)
        np.testing.assert_allclose(np.asarray(F), F_cf(np.asarray(m), None), rtol=1e-12, atol=1e-15)
    else:
        assert F is None


class _WithPoints(eqx.Module):
    """``nonadditive_f`` with a batch form ``points`` (as ``InsProcess`` has)."""

    def __call__(self, x, w, u):
        return nonadditive_f(x, w, u)

    def points(self, X, W, u):
        return jax.vmap(nonadditive_f, in_axes=(0, 0, None))(X, W, u)


class _WithColumns(_WithPoints):
    """... and a columns form ``columns`` (which then takes precedence)."""

    def columns(self, X, W, u):
        return jax.vmap(nonadditive_f, in_axes=(1, 1, None), out_axes=1)(X, W, u)


@pytest.mark.parametrize(
    "f", [nonadditive_f, _WithPoints(), _WithColumns()], ids=["plain", "points", "columns"]
)
def test_propagate_columns_is_f_at_each_column(f):
    """``Model.propagate_columns`` (the sigma-point filters' call) is ``f`` at each column of the
    points, whichever form the process provides (``columns``, ``points`` or none); and the
    filters give the same result for each."""
    model = jaxnav.Model(f, range_bearing, NONADD_Q, NONADD_R)
    rng = np.random.default_rng(3)
    X = jnp.asarray(NONADD_M0)[:, None] + 0.1 * jnp.asarray(rng.standard_normal((NONADD_M0.shape[0], 9)))
    W = 0.1 * jnp.asarray(rng.standard_normal((NONADD_Q.shape[0], 9)))
    got = model.propagate_columns(X, W, None)
    ref_cols = np.stack([np.asarray(nonadditive_f(X[:, i], W[:, i], None)) for i in range(9)], axis=1)
    np.testing.assert_allclose(np.asarray(got), ref_cols, rtol=1e-14, atol=1e-15)
    zs, has_z = nonadditive_data()
    filt = jaxnav.CKF(augmented=True)
    base = jaxnav.run_filter(filt, MODEL, NONADD_M0, NONADD_P0, zs, has_z=has_z)
    out = jaxnav.run_filter(filt, model, NONADD_M0, NONADD_P0, zs, has_z=has_z)
    tree_allclose(out.mean, base.mean, rtol=1e-12, atol=1e-12)


class _Recording(_WithColumns):
    """``_WithColumns`` that records the number of columns it is called with (at trace time)."""

    seen: list = eqx.field(static=True)

    def columns(self, X, W, u):
        self.seen.append(X.shape[1])
        return super().columns(X, W, u)


def test_padded_point_columns_change_only_round_off():
    """The AUKF's 13 points of this model reach the process as 16 columns (the last three copies
    of the mean with zero noise: ``_filters._padded``); the filter's output is the one without
    padding (``_PAD_MAX = 0``: 13 columns) to round-off, and the NumPy reference's."""
    from unittest import mock

    from jaxnav.filters import _filters

    zs, has_z = nonadditive_data()
    filt = FILTERS["aukf"][0]
    out = {}
    for pad_max in (_filters._PAD_MAX, 0):
        seen = []
        model = jaxnav.Model(_Recording(seen), range_bearing, NONADD_Q, NONADD_R)
        with mock.patch.object(_filters, "_PAD_MAX", pad_max):
            out[pad_max] = jaxnav.run_filter(filt, model, NONADD_M0, NONADD_P0, zs, has_z=has_z)
        assert set(seen) == ({16} if pad_max else {13})
    padded, plain = out[_filters._PAD_MAX], out[0]
    tree_allclose(padded.mean, plain.mean, rtol=1e-12, atol=1e-12)
    tree_allclose(padded.cov, plain.cov, rtol=1e-12, atol=1e-13)
    means, covs, _ = _reference("aukf", zs, has_z)
    tree_allclose(padded.mean, means, rtol=1e-9, atol=1e-9)
