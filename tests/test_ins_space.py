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
    """Eq. (29): the mean of positions is taken in ECEF, so it lies below the arc."""
    lat = jnp.array([0.5, 0.5 + 0.01])
    X = jnp.zeros((2, 22)).at[:, 0].set(lat).at[:, 2].set(0.0).at[:, 6].set(1.0)
    m = SPACE.mean(X, jnp.array([0.5, 0.5]))
    r = 0.5 * (ins.geodetic_to_ecef(X[0, :3]) + ins.geodetic_to_ecef(X[1, :3]))
    np.testing.assert_allclose(np.asarray(ins.geodetic_to_ecef(m[:3])), np.asarray(r), atol=1e-8)
    assert float(m[2]) < -10.0  # the chord midpoint is ~ (R * 0.01)^2 / (8 R) = 80 m below
