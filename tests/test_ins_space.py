"""The INS manifold: retract/difference round trip, weighted means (paper Eqs. 29-30)."""

import jax
import jax.numpy as jnp
import jax.random as jr
import numpy as np

import jaxnav
from jaxnav import ins

SPACE = ins.InsSpace()


def _state(key):
    k = jr.split(key, 4)
    pos = jnp.array([0.5, 2.0, 100.0]) + jnp.array([1e-4, 1e-4, 10.0]) * jr.normal(k[0], (3,))
    q = ins.quat_from_euler(jr.uniform(k[1], (3,), minval=-1.0, maxval=1.0))
    return jnp.concatenate([pos, jr.normal(k[2], (3,)), q, 1e-3 * jr.normal(k[3], (12,))])


def test_retract_difference_round_trip():
    for i in range(10):
        x = _state(jr.key(i))
        dx = jr.normal(jr.key(100 + i), (21,)) * jnp.concatenate(
            [jnp.full(3, 5.0), jnp.ones(3), jnp.full(3, 0.3), jnp.full(12, 1e-3)])
        y = SPACE.retract(x, dx)
        assert abs(float(jnp.linalg.norm(y[6:10])) - 1.0) < 1e-14
        np.testing.assert_allclose(np.asarray(SPACE.difference(y, x)), np.asarray(dx), atol=1e-10)
        np.testing.assert_allclose(np.asarray(SPACE.retract(x, SPACE.difference(y, x))),
                                   np.asarray(y), atol=1e-12)
    assert SPACE.tangent_dim(22) == 21


def test_position_step_is_metres_in_ned():
    x = _state(jr.key(0))
    y = SPACE.retract(x, jnp.zeros(21).at[0:3].set(jnp.array([3.0, -4.0, 2.0])))
    np.testing.assert_allclose(np.asarray(ins.ned_offset(y[0:3], x[0:3])), [3.0, -4.0, 2.0],
                               atol=1e-9)


def test_quaternion_mean_recovers_known_mean():
    """Points placed symmetrically about a rotation: the iterative mean returns it."""
    q0 = ins.quat_from_euler(jnp.array([0.4, -0.3, 2.5]))
    X, w, _ = jaxnav.Cubature().unit_points(3)
    Q = jnp.stack([ins.quat_mul(ins.rotvec_to_quat(0.4 * jnp.asarray(p)), q0) for p in X])
    qm = ins.quaternion_mean(Q, jnp.asarray(w))
    assert float(jnp.linalg.norm(ins.quat_to_rotvec(ins.quat_mul(qm, ins.quat_conj(q0))))) < 1e-13
    # Sign flips of individual quaternions (same rotations) do not change the mean.
    qm2 = ins.quaternion_mean(Q * jnp.array([1, -1, 1, -1, 1, -1.0])[:, None], jnp.asarray(w))
    np.testing.assert_allclose(np.asarray(qm2), np.asarray(qm), atol=1e-14)


def test_quaternion_mean_satisfies_fixed_point():
    """Steps 1-7 of the paper: at the mean, the weighted rotation-vector residuals vanish
    (below the paper's 1e-7 threshold, with the default fixed iteration count, for a 0.5 rad
    spread; convergence is linear)."""
    Q = jax.vmap(lambda k: ins.quat_from_euler(jr.uniform(k, (3,), minval=-0.5, maxval=0.5)))(
        jr.split(jr.key(1), 9))
    w = jnp.asarray(np.random.default_rng(0).dirichlet(np.ones(9)))
    qm = ins.quaternion_mean(Q, w)
    phis = jax.vmap(lambda q: ins.quat_to_rotvec(ins.quat_mul(q, ins.quat_conj(qm))))(Q)
    assert float(jnp.linalg.norm(w @ phis)) < 1e-10


def test_position_mean_in_ecef():
    """Eq. (29) (``position_mean="ecef"``): the mean of positions is taken in ECEF, so it lies
    below the arc."""
    lat = jnp.array([0.5, 0.5 + 0.01])
    X = jnp.zeros((2, 22)).at[:, 0].set(lat).at[:, 2].set(0.0).at[:, 6].set(1.0)
    m = ins.InsSpace(position_mean="ecef").mean(X, jnp.array([0.5, 0.5]))
    r = 0.5 * (ins.geodetic_to_ecef(X[0, :3]) + ins.geodetic_to_ecef(X[1, :3]))
    np.testing.assert_allclose(np.asarray(ins.geodetic_to_ecef(m[:3])), np.asarray(r), atol=1e-8)
    assert float(m[2]) < -10.0  # the chord midpoint is ~ (R * 0.01)^2 / (8 R) = 80 m below


def _points(key, n=30, att_spread=0.5, skew=0.3):
    """An asymmetric weighted point set about a random state: Gaussian tangent offsets, some
    squared (skewed) so that the chordal mean is not the intrinsic one; weights from a
    Dirichlet draw (positive) or cubature-like with a negative one."""
    k = jr.split(key, 3)
    x = _state(k[0])
    scale = jnp.concatenate([jnp.full(3, 5.0), jnp.ones(3), jnp.full(3, att_spread),
                             jnp.full(12, 1e-3)])
    e = jr.normal(k[1], (n, 21))
    dx = (e + skew * (e**2 - 1.0)) * scale[None, :]
    X = jax.vmap(SPACE.retract, in_axes=(None, 0))(x, dx)
    w = jnp.asarray(np.random.default_rng(int(jr.randint(k[2], (), 0, 1000))).dirichlet(np.ones(n)))
    return X, w


def test_newton_quaternion_mean_is_the_intrinsic_mean():
    """The default attitude mean (one Newton step from the chordal mean) against the paper's
    iteration run to convergence (60 steps), on skewed point sets with Dirichlet weights: it is
    as close to the intrinsic mean as the paper's 3 iterations (the former default; measured
    worst gaps over 5 sets, Newton vs 3 iterations: 5e-6 vs 1e-5 rad at 0.5 rad spread, 2e-9
    vs 3e-9 at 0.2, 3e-14 vs 1e-14 at 0.05)."""
    it = jax.jit(ins.InsSpace(position_mean="chart", quat_mean="iterative", quat_iterations=60).mean)
    it3 = jax.jit(ins.InsSpace(position_mean="chart", quat_mean="iterative", quat_iterations=3).mean)
    mean = jax.jit(SPACE.mean)

    def gap(a, b):
        return float(jnp.linalg.norm(ins.quat_to_rotvec(ins.quat_mul(a[6:10], ins.quat_conj(b[6:10])))))

    for i, (spread, tol) in enumerate(((0.5, 2e-5), (0.2, 1e-8), (0.05, 1e-13))):
        X, w = _points(jr.key(10 + i), att_spread=spread)
        m = mean(X, w)
        m_it = it(X, w)
        assert gap(m, m_it) < max(tol, 2.0 * gap(it3(X, w), m_it)), spread
        np.testing.assert_allclose(np.asarray(m[:6]), np.asarray(m_it[:6]), rtol=1e-15, atol=1e-12)


def test_chart_position_mean_is_the_tangent_mean():
    """The default position mean zeroes the weighted position differences of the space's own
    chart (sum w_i (x_i [-] m) = 0 exactly, unlike the ECEF mean), across +-180 deg longitude
    too; with ``position_mean="ecef"`` the two differ by the Earth's curvature only
    (micrometres for points metres apart)."""
    X, w = _points(jr.key(3))
    m = SPACE.mean(X, w)
    dX = jax.vmap(SPACE.difference, in_axes=(0, None))(X, m)
    assert float(jnp.max(jnp.abs(w @ dX[:, 0:3]))) < 1e-9
    m_e = ins.InsSpace(position_mean="ecef").mean(X, w)
    assert 0 < float(jnp.max(jnp.abs(ins.ned_offset(m_e[:3], m[:3])))) < 1e-4
    # Points straddling the antimeridian: the mean stays beside them, not at longitude 0.
    Xw = X.at[:, 1].set(jnp.pi - 1e-6 + (X[:, 1] - X[0, 1]))
    Xw = Xw.at[::2, 1].add(-2.0 * jnp.pi)  # the same places, half written as negative longitudes
    mw = SPACE.mean(Xw, w)
    dXw = jax.vmap(SPACE.difference, in_axes=(0, None))(Xw, mw)
    assert abs(abs(float(mw[1])) - jnp.pi) < 1e-5
    np.testing.assert_allclose(np.asarray(dXw[:, :3]), np.asarray(dX[:, :3]), atol=1e-6)


def test_space_options_are_validated():
    import pytest

    with pytest.raises(ValueError, match="position_mean"):
        ins.InsSpace(position_mean="ECEF!")
    with pytest.raises(ValueError, match="quat_mean"):
        ins.InsSpace(quat_mean="slerp")


def test_batched_retract_and_difference_equal_the_per_point_forms():
    """``retract_points``/``difference_points`` (written on rows for the sigma points) equal
    ``vmap`` of ``retract``/``difference`` to round-off, at metre and radian spreads."""
    x = _state(jr.key(7))
    scale = jnp.concatenate([jnp.full(3, 5.0), jnp.ones(3), jnp.full(3, 0.5), jnp.full(12, 1e-3)])
    dX = jr.normal(jr.key(8), (40, 21)) * scale[None, :]
    got = SPACE.retract_points(x, dX)
    ref = jax.vmap(SPACE.retract, in_axes=(None, 0))(x, dX)
    np.testing.assert_allclose(np.asarray(got), np.asarray(ref), rtol=1e-15, atol=1e-15)
    Y = ref
    got = SPACE.difference_points(Y, x)
    ref = jax.vmap(SPACE.difference, in_axes=(0, None))(Y, x)
    np.testing.assert_allclose(np.asarray(got), np.asarray(ref), rtol=1e-13, atol=1e-13)
    np.testing.assert_allclose(np.asarray(got), np.asarray(dX), atol=1e-9)  # the round trip
    # the default (generic) forms are the vmapped ones
    eu = jaxnav.Euclidean()
    np.testing.assert_array_equal(np.asarray(eu.retract_points(x, Y)), np.asarray(x[None, :] + Y))
