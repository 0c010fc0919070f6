"""Several observation models per step, and the one filtering loop (``filter_scan``)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxnav
from jaxnav.filters import Save, filter_scan, filter_step
from tests.helpers import (
    FILTERS,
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


def _two_sensor_linear(seed=0):
    """A linear model seen by two sensors (rows 0-1 and row 2 of a 3 x n H), the second at a
    third of the steps."""
    p = linear_model(seed, n=3, q=2, m=3)
    zs, us, has1 = linear_data(p, T=45, seed=seed + 20, frac_missing=0.2)
    has2 = (np.arange(45) % 3 == 0) & (np.arange(45) > 0)
    return p, zs, us, has1, has2


@pytest.mark.parametrize("name", ["ekf", "ckf", "ackf", "ukf", "aukf", "ckf5", "ackf5"])
def test_two_observations_equal_exact_kalman_filter(name):
    """Sequential updates of a linear model are the joint update: every filter, with the two
    sensors at their own epochs, equals the exact KF of the stacked measurement."""
    p, zs, us, has1, has2 = _two_sensor_linear()
    A, B, Bu, H = (jnp.asarray(p[k]) for k in ("A", "B", "Bu", "H"))
    R = p["R"]
    obs1 = jaxnav.Observation(lambda x: H[:2] @ x, R[:2, :2], name="pair")
    obs2 = jaxnav.Observation(lambda x: H[2:] @ x, R[2:, 2:], name="single")
    model = jaxnav.Model(lambda x, w, u: A @ x + Bu @ u + B @ w, Q=p["Q"], observations=(obs1, obs2))
    m0, P0 = np.full(3, 0.3), np.diag([1.0, 1.5, 2.0])
    res = jaxnav.run_filter(FILTERS[name][0], model, m0, P0, (zs[:, :2], zs[:, 2:]), us, (has1, has2))

    # Reference: the exact KF, one step at a time, with the rows that are present stacked.
    Qx = p["B"] @ p["Q"] @ p["B"].T
    m, P, ll = m0.copy(), P0.copy(), 0.0
    means = []
    for k in range(len(zs)):
        m, P = p["A"] @ m + p["Bu"] @ us[k], p["A"] @ P @ p["A"].T + Qx
        rows = [i for i, on in ((0, has1[k]), (1, has1[k]), (2, has2[k])) if on]
        if rows:
            Hk, Rk = p["H"][rows], R[np.ix_(rows, rows)]
            S = Hk @ P @ Hk.T + Rk
            nu = zs[k, rows] - Hk @ m
            K = np.linalg.solve(S, Hk @ P).T
            m, P = m + K @ nu, P - K @ S @ K.T
            ll += -0.5 * (nu @ np.linalg.solve(S, nu) + np.linalg.slogdet(2 * np.pi * S)[1])
        means.append(m)
    tree_allclose(res.mean, np.array(means), rtol=1e-10, atol=1e-10)
    tree_allclose(res.cov[-1], P, rtol=1e-10, atol=1e-10)
    assert abs(float(res.log_likelihood) - ll) < 1e-9 * abs(ll)
    assert isinstance(res.innovation, tuple) and res.innovation[1].shape == (45, 1)
    assert res.innovation_cov[0].shape == (45, 2, 2)
    # Steps without the second sensor carry a zero innovation for it.
    assert np.all(np.asarray(res.innovation[1])[~has2] == 0)


def test_single_observation_forms_agree():
    """``Model(f, h, Q, R)`` and ``Model(f, Q=Q, observations=(Observation(h, R),))`` with
    one-entry tuples give the same filter."""
    zs, has_z = nonadditive_data(T=30)
    filt = jaxnav.CKF(augmented=True)
    a = jaxnav.run_filter(
        filt,
        jaxnav.Model(nonadditive_f, range_bearing, NONADD_Q, NONADD_R),
        NONADD_M0,
        NONADD_P0,
        zs,
        has_z=has_z,
    )
    model_b = jaxnav.Model(
        nonadditive_f, Q=NONADD_Q, observations=(jaxnav.Observation(range_bearing, NONADD_R),)
    )
    b = jaxnav.run_filter(filt, model_b, NONADD_M0, NONADD_P0, (zs,), has_z=(has_z,))
    tree_allclose(a.mean, b.mean, rtol=0, atol=0)
    tree_allclose(a.innovation, b.innovation[0], rtol=0, atol=0)
    assert a.log_likelihood == b.log_likelihood


def test_augmented_second_update_draws_fresh_points():
    """ACKF with two observations in one step: the first update reuses the propagated points;
    the second draws fresh points from the updated moments. Where the first is absent, the
    second reuses the propagated points itself."""
    filt = jaxnav.CKF(augmented=True)
    h2 = lambda x: jnp.stack([x[2] * jnp.cos(x[3])])  # noqa: E731  (a speed-like sensor)
    R2 = np.array([[0.05**2]])
    model = jaxnav.Model(
        nonadditive_f,
        range_bearing,
        NONADD_Q,
        NONADD_R,
        observations=(jaxnav.Observation(h2, R2, name="speed"),),
    )
    obs1, obs2 = model.observations
    m, P = jnp.asarray(NONADD_M0), jnp.asarray(NONADD_P0)
    z1, z2 = jnp.array([11.0, -0.4]), jnp.array([4.8])

    @jax.jit
    def by_hand(m, P):
        m_p, P_p, cache, _ = filt.predict(model, m, P, None)
        m1, P1, *_ = filt.update(model, obs1, m_p, P_p, cache, z1, obs1.R)
        m2, P2, *_ = filt.update(model, obs2, m1, P1, None, z2, obs2.R)
        m_stale, *_ = filt.update(model, obs2, m1, P1, cache, z2, obs2.R)
        m_only, P_only, *_ = filt.update(model, obs2, m_p, P_p, cache, z2, obs2.R)
        return m2, P2, m_stale, m_only, P_only

    step = jax.jit(lambda m, P, h1: filter_step(filt, model, m, P, (z1, z2), None, (h1, jnp.array(True))))
    m2, P2, m_stale, m_only, P_only = by_hand(m, P)
    out = step(m, P, jnp.array(True))
    tree_allclose(out.mean, m2, rtol=1e-13, atol=1e-13)
    tree_allclose(out.cov, P2, rtol=1e-13, atol=1e-13)
    # Reusing the stale points for the second update would give another answer.
    assert float(jnp.max(jnp.abs(m_stale - m2))) > 1e-6
    # Only the second sensor: it reuses the propagated points.
    out = step(m, P, jnp.array(False))
    tree_allclose(out.mean, m_only, rtol=1e-13, atol=1e-13)
    tree_allclose(out.cov, P_only, rtol=1e-13, atol=1e-13)


def test_multi_observation_errors_name_the_entry():
    p, zs, us, has1, has2 = _two_sensor_linear()
    H = jnp.asarray(p["H"])
    model = jaxnav.Model(
        lambda x, w, u: x + jnp.asarray(p["B"]) @ w,
        Q=p["Q"],
        observations=(
            jaxnav.Observation(lambda x: H[:2] @ x, p["R"][:2, :2]),
            jaxnav.Observation(lambda x: H[2:] @ x, p["R"][2:, 2:], "b"),
        ),
    )
    m0, P0 = np.zeros(3), np.eye(3)
    with pytest.raises(ValueError, match="the model has 2 observations; pass zs, has_z"):
        jaxnav.run_filter(jaxnav.EKF(), model, m0, P0, zs[:, :2])
    with pytest.raises(ValueError, match=r"zs\[1\]=...\)` must have shape \(45, 1\)"):
        jaxnav.run_filter(jaxnav.EKF(), model, m0, P0, (zs[:, :2], zs[:, :2]))
    bad = zs[:, 2:].copy()
    bad[0] = np.nan
    with pytest.raises(
        ValueError,
        match=r"zs\[1\]=...\)` has non-finite entries on steps where "
        r"`has_z\[1\]` is True",
    ):
        jaxnav.run_filter(jaxnav.EKF(), model, m0, P0, (zs[:, :2], bad), has_z=(has1, np.ones(45, bool)))
    res = jaxnav.run_filter(
        jaxnav.EKF(), model, m0, P0, (zs[:, :2], bad), has_z=(has1, has2 & (np.arange(45) > 0))
    )
    assert bool(res.ok)


def test_save_every_and_accumulate_match_the_full_run():
    """``Save(every=k)`` keeps steps k-1, 2k-1, ... (and the last) of the full run; an
    accumulator equals the sum of the saved per-step values."""
    zs, has_z = nonadditive_data(T=47)
    model = jaxnav.Model(nonadditive_f, range_bearing, NONADD_Q, NONADD_R)
    filt = jaxnav.UKF(augmented=True)
    full = jaxnav.run_filter(filt, model, NONADD_M0, NONADD_P0, zs, has_z=has_z)
    m0, P0 = jnp.asarray(NONADD_M0), jnp.asarray(NONADD_P0)
    zc = jnp.where(jnp.asarray(has_z)[:, None], jnp.asarray(zs), 0.0)
    sq = lambda acc, out, a: acc + jnp.sum(out.mean**2) * a  # noqa: E731
    res = jax.jit(
        lambda z: filter_scan(
            filt,
            model,
            m0,
            P0,
            z,
            None,
            jnp.asarray(has_z),
            aux=jnp.ones(47),
            save=Save(fn=lambda out, a: out.mean, every=5),
            accumulate=sq,
            acc0=jnp.zeros(()),
        )
    )(zc)
    keep = list(range(4, 47, 5)) + [46]
    tree_allclose(res.saved, full.mean[np.array(keep)], rtol=1e-12, atol=1e-12)
    tree_allclose(res.acc, jnp.sum(full.mean**2), rtol=1e-12, atol=1e-12)
    tree_allclose(res.log_likelihood, full.log_likelihood, rtol=1e-12, atol=1e-12)
    tree_allclose(res.mean, full.mean[-1], rtol=1e-12, atol=1e-12)
    assert int(res.health) == 0


def test_save_every_traces_the_step_once():
    """Keeping every k-th step (a scan over blocks of k steps) traces the filter step as often as
    keeping every step: the kept output's shape comes from the same trace as the step itself
    (a second trace per block doubled the tracing of the Monte-Carlo engine)."""
    zs, has_z = nonadditive_data(T=45)
    zc = jnp.where(jnp.asarray(has_z)[:, None], jnp.asarray(zs), 0.0)
    filt = jaxnav.UKF(augmented=True)

    def traces(every):
        calls = []

        def f(x, w, u):
            calls.append(1)  # Python runs only while JAX traces
            return nonadditive_f(x, w, u)

        model = jaxnav.Model(f, range_bearing, NONADD_Q, NONADD_R)
        jax.jit(
            lambda z: filter_scan(
                filt,
                model,
                jnp.asarray(NONADD_M0),
                jnp.asarray(NONADD_P0),
                z,
                None,
                jnp.asarray(has_z),
                save=Save(fn=lambda out, a: out.mean, every=every),
            )
        ).lower(zc)
        return len(calls)

    assert traces(1) >= 1
    assert traces(5) == traces(1)  # 45 steps: 9 blocks of 5, no shorter final block


@pytest.mark.parametrize("checkpoint", [None, 8, 47])
def test_checkpointed_scan_same_value_and_gradient(checkpoint):
    """Checkpointing changes the memory, not the value or the gradient of the likelihood."""
    zs, has_z = nonadditive_data(T=47)
    filt = jaxnav.CKF(augmented=True)
    zc = jnp.where(jnp.asarray(has_z)[:, None], jnp.asarray(zs), 0.0)

    @jax.jit
    def ll(r):
        model = jaxnav.Model(nonadditive_f, range_bearing, NONADD_Q, jnp.diag(r**2))
        return filter_scan(
            filt,
            model,
            jnp.asarray(NONADD_M0),
            jnp.asarray(NONADD_P0),
            zc,
            None,
            jnp.asarray(has_z),
            save=None,
            checkpoint=checkpoint,
        ).log_likelihood

    r0 = jnp.sqrt(jnp.diag(jnp.asarray(NONADD_R)))
    v, g = jax.value_and_grad(ll)(r0)
    model = jaxnav.Model(nonadditive_f, range_bearing, NONADD_Q, NONADD_R)
    ref_ll = jaxnav.run_filter(filt, model, NONADD_M0, NONADD_P0, zs, has_z=has_z).log_likelihood
    tree_allclose(v, ref_ll, rtol=1e-12, atol=1e-12)
    eps = 1e-6
    fd = [(ll(r0.at[i].add(eps)) - ll(r0.at[i].add(-eps))) / (2 * eps) for i in range(2)]
    tree_allclose(g, jnp.stack(fd), rtol=1e-5, atol=1e-6)


def test_learning_loss_accepts_several_observations():
    """The noise-learning loss of a two-observation model is minus ``run_filter``'s
    log-likelihood."""
    from jaxnav import learn

    p, zs, us, has1, has2 = _two_sensor_linear(1)
    A, B, Bu, H = (jnp.asarray(p[k]) for k in ("A", "B", "Bu", "H"))

    def model_fn(v):
        return jaxnav.Model(
            lambda x, w, u: A @ x + Bu @ u + B @ w,
            Q=p["Q"],
            observations=(
                jaxnav.Observation(lambda x: H[:2] @ x, jnp.diag(v["r"] ** 2)),
                jaxnav.Observation(lambda x: H[2:] @ x, p["R"][2:, 2:]),
            ),
        )

    params = {"r": learn.Positive.of(jnp.array([0.4, 0.5]))}
    seq = learn.Sequence(np.zeros(3), np.eye(3), (zs[:, :2], zs[:, 2:]), us, (has1, has2))
    nll = learn.negative_log_likelihood(params, model_fn, jaxnav.CKF(augmented=True), seq, chunk_size=10)
    res = jaxnav.run_filter(
        jaxnav.CKF(augmented=True),
        model_fn({"r": jnp.array([0.4, 0.5])}),
        np.zeros(3),
        np.eye(3),
        (zs[:, :2], zs[:, 2:]),
        us,
        (has1, has2),
    )
    tree_allclose(nll, -res.log_likelihood, rtol=1e-11, atol=1e-11)
