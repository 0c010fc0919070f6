"""The independent NumPy ACKF predict (tests/reference/np_ins_ackf.py, the baseline of
benchmarks/bench_mc_cli.py) against ``jaxnav.make_filter("ackf").predict`` on the 22-state INS
model, each step from the same input.

Measured (NumPy 2.4.6, JAX 0.10.2, x86-64 CPU), three predicts (the first two steps from the
study's x0 and P0, one from a state off the prior with a dense covariance):

* mean position: <= 2.5e-9 m (a few units in the last place of the ECEF coordinates that
  Eq. (29) sums, 2^-30 m = 9.3e-10 m each; the two sum in different orders): 4e-16 of the Earth
  radius, 2.5e-9 of the 1 m position sigma;
* every other mean component: <= 1.8e-14 of its predicted standard deviation (largest: the
  10 m/s east velocity, 5 ulp);
* covariance: <= 3.3e-15 relative, ``max |dP_ij| / sqrt(P_ii P_jj)``;
* process alone, 78 points of a bridged step: position 0 m, velocity and attitude <= 5.5e-15
  relative; the Gauss-Markov states 5e-14 absolute (XLA rewrites ``exp(-dt/T)^2`` as
  ``exp(-2 dt/T)``, and ``1 - phi^2 ~ 1e-5`` amplifies that ulp);
* mean alone with 1 and 5 quaternion iterations: position 1.1e-9 m, attitude <= 6e-17 rad, the
  rest <= 1.4e-15 relative.

The tolerances below are a few times these round-off levels.
"""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxnav.filters import make_filter
from jaxnav.ins import InsSpace, imu_samples
from jaxnav.nav import StudySetup, study_problem
from jaxnav.nav._problem import limit_attitude_spread
from tests.reference import np_ins_ackf as ref

POS_ATOL_M = 1e-8  # ~10 ulp of an ECEF coordinate (ulp 2^-30 m at ~5e6 m)
REL_TOL = 1e-13  # other mean components (/ sigma) and covariance entries (/ sqrt(P_ii P_jj))


@pytest.fixture(scope="module")
def problem():
    """The study's model, x0 and limited P0, the circle's first ideal IMU samples and ONE
    compiled jaxnav predict (shared: a compile costs seconds)."""
    prob = study_problem(StudySetup(duration=4.0, burn_in=0.0))
    filt = make_filter("ackf")
    P0, _ = limit_attitude_spread(filt, prob.P0)
    dt = jnp.diff(prob.truth.t)
    us = imu_samples(prob.truth.dtheta[:4], prob.truth.dvel[:4], dt[:4])
    # The paper's forms of the means (ECEF position, iterative quaternion mean), which the NumPy
    # reference implements; the defaults are checked in test_default_means_match_the_reference.
    paper = eqx.tree_at(
        lambda mo: mo.space, prob.model, InsSpace(position_mean="ecef", quat_mean="iterative")
    )
    predict = jax.jit(lambda m, P, u: filt.predict(paper, m, P, u)[:2])
    npf = ref.NumpyAckf(np.asarray(prob.model.Q), np.asarray(prob.model.f.corr_time))
    return prob, P0, us, predict, npf


def _sample(us, k):
    return jax.tree_util.tree_map(lambda a: a[k], us)


def _np_step(u):
    return ref.ImuStep(
        *(
            None if a is None else np.asarray(a)
            for a in (u.dtheta_prev, u.dvel_prev, u.dtheta, u.dvel, u.dt, u.noise_scale)
        )
    )


def _off_prior(prob, P0):
    """A state away from the prior (position, velocity, attitude, sensor errors: one sigma of
    P0 drawn) and a dense covariance with P0's standard deviations."""
    rng = np.random.default_rng(7)
    sd = np.sqrt(np.diag(np.asarray(P0)))
    m = ref.retract(np.asarray(prob.x0), rng.standard_normal(21) * sd)
    C = rng.standard_normal((21, 21))
    A = C @ C.T + 21.0 * np.eye(21)
    a = np.sqrt(np.diag(A))
    return m, A / np.outer(a, a) * np.outer(sd, sd)


def _check(m_np, P_np, m_jx, P_jx):
    m_jx, P_jx = np.asarray(m_jx), np.asarray(P_jx)
    dm = ref.difference(m_np, m_jx)  # metres, m/s, rad, sensor units
    sd = np.sqrt(np.diag(P_jx))
    assert np.max(np.abs(dm[:3])) <= POS_ATOL_M, dm[:3]
    assert np.max(np.abs(dm[3:] / sd[3:])) <= REL_TOL, dm[3:] / sd[3:]
    rel = np.abs(P_np - P_jx) / np.sqrt(np.outer(np.diag(P_jx), np.diag(P_jx)))
    assert np.max(rel) <= REL_TOL, np.max(rel)


def test_predict_matches_jaxnav(problem):
    """Two predicts from the study's x0 and limited P0 (each from jaxnav's previous output), and
    one from a state off the prior with a dense covariance."""
    prob, P0, us, predict, npf = problem
    m, P = prob.x0, P0
    for k in (1, 2):
        u = _sample(us, k)
        m_np, P_np = npf.predict(np.asarray(m), np.asarray(P), _np_step(u))
        m, P = predict(m, P, u)
        _check(m_np, P_np, m, P)
    m, P = _off_prior(prob, P0)
    u = _sample(us, 3)
    _check(*npf.predict(m, P, _np_step(u)), *predict(jnp.asarray(m), jnp.asarray(P), u))


def test_default_means_match_the_reference(problem):
    """jaxnav's default means (chart position, one Newton step for the attitude) against the
    reference's chart position mean with 5 quaternion iterations, from the state off the prior:
    the same to round-off (the Newton step and the iterations both reach the intrinsic mean
    here)."""
    prob, P0, us, _, _ = problem
    filt = make_filter("ackf")
    npf = ref.NumpyAckf(
        np.asarray(prob.model.Q), np.asarray(prob.model.f.corr_time), position_mean="chart", quat_iterations=5
    )
    m, P = _off_prior(prob, P0)
    u = _sample(us, 3)
    m_jx, P_jx = jax.jit(lambda m, P, u: filt.predict(prob.model, m, P, u)[:2])(
        jnp.asarray(m), jnp.asarray(P), u
    )
    _check(*npf.predict(m, P, _np_step(u)), m_jx, P_jx)


def test_process_with_noise_scale_and_mean_iterations(problem):
    """The parts that the predict above runs with their defaults: the process on the 78 points
    of a bridged step (``noise_scale`` 2.5), and the mean with 1 and 5 quaternion iterations."""
    prob, P0, us, _, npf = problem
    m, P = _off_prior(prob, P0)
    X, w = npf.points
    chi = ref.retract(m, X[:, :21] @ np.linalg.cholesky(P).T)
    W = X[:, 21:] @ np.linalg.cholesky(npf.Q).T
    u = eqx.tree_at(lambda s: s.noise_scale, _sample(us, 3), jnp.asarray(2.5), is_leaf=lambda x: x is None)
    Y = ref.process(chi, W, _np_step(u), npf.corr_time)

    @jax.jit  # one compile for the three
    def jaxnav_parts(chi, W, u, Y, w):
        return (
            jax.vmap(prob.model.f, in_axes=(0, 0, None))(chi, W, u),
            {
                k: InsSpace(position_mean="ecef", quat_mean="iterative", quat_iterations=k).mean(Y, w)
                for k in (1, 5)
            },
        )

    Y_jx, means = jaxnav_parts(chi, W, u, Y, w)
    Y_jx = np.asarray(Y_jx)
    pos_err = ref.difference(Y, Y_jx)[:, :3]  # metres; no ECEF sum here: lat ulp 1.1e-16 = 0.7 nm
    assert np.max(np.abs(pos_err)) <= 3e-9, np.max(np.abs(pos_err))
    np.testing.assert_allclose(Y[:, 3:10], Y_jx[:, 3:10], rtol=1e-13, atol=1e-17)
    # Sensor errors e phi + w sqrt(1 - phi^2): 1 - phi^2 ~ 1e-5 cancels, and XLA rewrites
    # phi^2 = exp(-dt/T)^2 as exp(-2 dt/T), so the gain carries ~eps / (1 - phi^2) ~ 2e-11.
    phi = np.exp(-float(u.dt) / npf.corr_time[0])
    gain_err = 4.0 * np.finfo(float).eps / (1.0 - phi**2) * np.sqrt(1.0 - phi**2)
    np.testing.assert_allclose(Y[:, 10:], Y_jx[:, 10:], rtol=1e-13, atol=gain_err * np.max(np.abs(W[:, 6:])))
    for iters in (1, 5):
        m_np = ref.mean(Y, w, quat_iterations=iters)
        m_jx = np.asarray(means[iters])
        dm = ref.difference(m_np, m_jx)
        assert np.max(np.abs(dm[:3])) <= POS_ATOL_M, dm[:3]
        assert np.max(np.abs(dm[6:9])) <= 1e-15, dm[6:9]
        np.testing.assert_allclose(m_np[3:], m_jx[3:], rtol=1e-13, atol=1e-17)


def test_chart_position_mean_option(problem):
    """``position_mean="chart"`` (plain weighted sums of lat, lon, h) differs from the ECEF mean
    by the curvature term only (measured 1.6e-7 m for the metre-level spread), and changes
    nothing else."""
    prob, P0, us, _, _ = problem
    u = _np_step(_sample(us, 1))
    Q, T = np.asarray(prob.model.Q), np.asarray(prob.model.f.corr_time)
    m_e, P_e = ref.NumpyAckf(Q, T).predict(np.asarray(prob.x0), np.asarray(P0), u)
    m_c, P_c = ref.NumpyAckf(Q, T, position_mean="chart").predict(np.asarray(prob.x0), np.asarray(P0), u)
    d = ref.difference(m_c, m_e)
    assert 0.0 < np.max(np.abs(d[:3])) < 1e-6
    np.testing.assert_array_equal(m_c[3:], m_e[3:])
    assert np.max(np.abs(P_c - P_e) / np.sqrt(np.outer(np.diag(P_e), np.diag(P_e)))) < 1e-10
    with pytest.raises(ValueError, match="position_mean"):
        ref.mean(np.tile(np.asarray(prob.x0), (2, 1)), np.full(2, 0.5), position_mean="enu")
