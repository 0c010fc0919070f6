"""Rotations: round trips, conventions, small angles, gimbal lock, gradients."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxnav  # noqa: F401
from jaxnav import ins

rng = np.random.default_rng(0)
EULERS = np.column_stack(
    [rng.uniform(-np.pi, np.pi, 50), rng.uniform(-1.5, 1.5, 50), rng.uniform(-np.pi, np.pi, 50)]
)


def test_euler_dcm_quat_round_trips():
    for e in EULERS:
        e = jnp.asarray(e)
        C = ins.dcm_from_euler(e)
        np.testing.assert_allclose(np.asarray(C.T @ C), np.eye(3), atol=1e-14)
        q = ins.quat_from_euler(e)
        np.testing.assert_allclose(np.asarray(ins.dcm_from_quat(q)), np.asarray(C), atol=1e-14)
        np.testing.assert_allclose(np.asarray(ins.quat_from_dcm(C)), np.asarray(q), atol=1e-14)
        np.testing.assert_allclose(np.asarray(ins.euler_from_dcm(C)), np.asarray(e), atol=1e-12)


def test_conventions():
    # Yaw 90 deg: body x (forward) points East.
    C = np.asarray(ins.dcm_from_euler(jnp.array([0.0, 0.0, np.pi / 2])))
    np.testing.assert_allclose(C @ [1, 0, 0], [0, 1, 0], atol=1e-15)
    # Pitch up 90 deg: body x points Up (= -Down).
    C = np.asarray(ins.dcm_from_euler(jnp.array([0.0, np.pi / 2, 0.0])))
    np.testing.assert_allclose(C @ [1, 0, 0], [0, 0, -1], atol=1e-15)
    # Hamilton product composes like DCMs: C(p q) = C(p) C(q).
    p, q = ins.quat_from_euler(jnp.asarray(EULERS[0])), ins.quat_from_euler(jnp.asarray(EULERS[1]))
    np.testing.assert_allclose(
        np.asarray(ins.dcm_from_quat(ins.quat_mul(p, q))),
        np.asarray(ins.dcm_from_quat(p) @ ins.dcm_from_quat(q)),
        atol=1e-14,
    )
    v = jnp.array([0.3, -1.0, 2.0])
    qv = jnp.concatenate([jnp.zeros(1), v])
    rotated = ins.quat_mul(ins.quat_mul(p, qv), ins.quat_conj(p))[1:]
    np.testing.assert_allclose(np.asarray(rotated), np.asarray(ins.quat_rotate(p, v)), atol=1e-14)


@pytest.mark.parametrize("scale", [1e-12, 1e-7, 1e-4, 0.1, 1.0, 3.0])
def test_rotvec_exp_log(scale):
    phi = jnp.asarray(rng.standard_normal(3))
    phi = scale * phi / jnp.linalg.norm(phi)
    q = ins.rotvec_to_quat(phi)
    assert abs(float(jnp.linalg.norm(q)) - 1.0) < 1e-15
    np.testing.assert_allclose(np.asarray(ins.quat_to_rotvec(q)), np.asarray(phi), rtol=1e-12, atol=1e-20)
    # exp(phi) is the DCM exp([phi x]).
    import scipy.linalg

    np.testing.assert_allclose(
        np.asarray(ins.dcm_from_quat(q)), scipy.linalg.expm(np.asarray(ins.skew(phi))), atol=1e-14
    )


def test_gradients_finite_at_identity_and_gimbal_lock():
    g = jax.jacfwd(ins.rotvec_to_quat)(jnp.zeros(3))
    np.testing.assert_allclose(np.asarray(g), np.vstack([np.zeros(3), 0.5 * np.eye(3)]))
    g = jax.jacfwd(ins.quat_to_rotvec)(jnp.array([1.0, 0.0, 0.0, 0.0]))
    np.testing.assert_allclose(np.asarray(g)[:, 1:], 2.0 * np.eye(3))
    C = ins.dcm_from_euler(jnp.array([0.1, np.pi / 2 - 1e-9, 0.2]))
    assert np.all(np.isfinite(np.asarray(jax.jacfwd(ins.quat_from_dcm)(C))))
    # Near +-90 deg pitch, pitch stays accurate (atan2 form), roll - yaw is what is determined.
    e = np.asarray(ins.euler_from_dcm(C))
    assert abs(e[1] - (np.pi / 2 - 1e-9)) < 1e-12


def test_quat_from_dcm_every_branch():
    for q in [
        np.array([1.0, 0, 0, 0]),
        np.array([0, 1.0, 0, 0]),
        np.array([0, 0, 1.0, 0]),
        np.array([0, 0, 0, 1.0]),
        np.array([0.01, 0.7, -0.7, 0.14]),
    ]:
        q = q / np.linalg.norm(q)
        C = ins.dcm_from_quat(jnp.asarray(q))
        back = np.asarray(ins.quat_from_dcm(C))
        assert min(np.abs(back - q).max(), np.abs(back + q).max()) < 1e-14
