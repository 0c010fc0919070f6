"""The INS model with a position origin (``ins_model(origin=...)``: the state holds ``lat - lat0,
lon - lon0, h``): the same model as the absolute one in float64, and what lets float32 hold the
position to centimetres at the paper's location (docs/design.md, "Position origin (float32)")."""

import jax
import jax.numpy as jnp
import jax.random as jr
import numpy as np
import pytest

import jaxnav  # noqa: F401  (float64)
from jaxnav import ins
from jaxnav._units import DEG
from jaxnav.filters import Save, filter_scan, make_filter
from jaxnav.ins import TANGENT
from tests.helpers import assert_healthy_within_interval

#: The paper's location (28.2 N, 112.9 E), where float32 spaces latitude 3e-8 rad apart (0.19 m).
ORIGIN = (28.2 * DEG, 112.9 * DEG)
#: The absolute form and the offset form of the same states: the offsets are the differences of
#: numbers near 0.5 and 2.0 rad, exact to their own round-off, 2.2e-16 * 2 rad.
ROUND = 1e-15


def _states(key, n=8):
    """Absolute states ``(n, 22)`` within ~1 km of :data:`ORIGIN`."""
    k = jr.split(key, 5)
    pos = jnp.array([[ORIGIN[0], ORIGIN[1], 100.0]]) + jnp.array([[1e-4, 1e-4, 10.0]]) * jr.normal(
        k[0], (n, 3)
    )
    q = jax.vmap(ins.quat_from_euler)(jr.uniform(k[1], (n, 3), minval=-1.0, maxval=1.0))
    return jnp.concatenate([pos, 5.0 * jr.normal(k[2], (n, 3)), q, 1e-3 * jr.normal(k[3], (n, 12))], axis=1)


def _sample(key):
    dth = 0.01 * jr.normal(key, (2, 3))
    dv = 0.2 * jr.normal(jr.fold_in(key, 1), (2, 3)) + jnp.array([[0.0, 0.0, -0.196]])
    return ins.ImuSample(dtheta_prev=dth[0], dvel_prev=dv[0], dtheta=dth[1], dvel=dv[1], dt=jnp.asarray(0.02))


def _models(origin=ORIGIN, observations=()):
    spec = ins.imu_preset("adis16405")
    ref = jnp.array([ORIGIN[0] + 2e-5, ORIGIN[1] - 3e-5, 80.0])
    lever = jnp.array([0.2, -0.1, -0.5])
    return (
        ins.ins_model(spec, lever, ref, observations=observations),
        ins.ins_model(spec, lever, ref, observations=observations, origin=origin),
    )


def test_origin_converters_are_exact_inverses_and_validate():
    x = np.asarray(_states(jr.key(0)))
    off = ins.to_origin(x, ORIGIN)
    np.testing.assert_array_equal(off[:, 2:], x[:, 2:])
    np.testing.assert_allclose(off[:, :2], x[:, :2] - np.array(ORIGIN), rtol=0, atol=0)
    np.testing.assert_allclose(ins.from_origin(off, ORIGIN), x, rtol=0, atol=ROUND)
    np.testing.assert_array_equal(ins.to_origin(x, None), x)
    assert ins.position_origin((0.5, 2.0, 123.0)) == (0.5, 2.0)  # a position: height not used
    for bad in ((0.5,), (0.5, np.nan), (2.0, 0.0), "north"):
        with pytest.raises(ValueError, match="origin"):
            ins.position_origin(bad)
    with pytest.raises(ValueError, match="not a traced value"):
        jax.jit(lambda o: ins.InsSpace(origin=o).origin)(jnp.array(ORIGIN))


def test_process_with_origin_is_the_absolute_process():
    """``f`` (one state, the EKF's path) and ``f.points`` (the sigma points' local Earth
    expansion) on offsets equal the absolute ones, converted, to round-off."""
    m_abs, m_org = _models()
    X = _states(jr.key(1))
    W = 1e-3 * jr.normal(jr.key(2), (X.shape[0], 18))
    u = _sample(jr.key(3))
    Xo = jnp.asarray(ins.to_origin(X, ORIGIN))

    @jax.jit  # one compiled program per form (as the filters run them), not one per primitive
    def both(model, X):
        return jax.vmap(model.f, in_axes=(0, 0, None))(X, W, u), model.f.points(X, W, u)

    one_abs, pts_abs = both(m_abs, X)
    one_org, pts_org = both(m_org, Xo)
    np.testing.assert_allclose(ins.from_origin(one_org, ORIGIN), one_abs, rtol=1e-13, atol=ROUND)
    np.testing.assert_allclose(ins.from_origin(pts_org, ORIGIN), pts_abs, rtol=1e-13, atol=ROUND)
    # The position increments themselves (what float32 loses in absolute form) agree to ~1e-9
    # of their ~1e-7 rad size.
    np.testing.assert_allclose(
        np.asarray(pts_org[:, :2] - Xo[:, :2]), np.asarray(pts_abs[:, :2] - X[:, :2]), rtol=0, atol=1e-16 * 8
    )


def test_zero_origin_changes_nothing():
    """``origin=(0, 0)`` adds exact zeros: bit-for-bit the absolute model."""
    m_abs, m_zero = _models(origin=(0.0, 0.0))
    X = _states(jr.key(4))
    W = 1e-3 * jr.normal(jr.key(5), (X.shape[0], 18))
    u = _sample(jr.key(6))
    np.testing.assert_array_equal(m_zero.f.points(X, W, u), m_abs.f.points(X, W, u))
    np.testing.assert_array_equal(jax.vmap(m_zero.h)(X), jax.vmap(m_abs.h)(X))
    dx = jr.normal(jr.key(7), (21,))
    np.testing.assert_array_equal(m_zero.space.retract(X[0], dx), m_abs.space.retract(X[0], dx))


def test_space_with_origin_is_the_absolute_space():
    """retract, difference and both position means on offsets equal the absolute ones."""
    X = _states(jr.key(8))
    Xo = jnp.asarray(ins.to_origin(X, ORIGIN))
    dX = (
        jr.normal(jr.key(9), (X.shape[0], 21))
        * jnp.concatenate([jnp.full(3, 5.0), jnp.ones(3), jnp.full(3, 0.3), jnp.full(12, 1e-3)])[None]
    )
    w = jnp.full(X.shape[0], 1.0 / X.shape[0])

    @jax.jit  # one compiled program per space, not one per primitive
    def forms(space, X):
        return (
            jax.vmap(space.retract)(X, dX),
            space.retract_points(X[0], dX),
            jax.vmap(space.difference, in_axes=(0, None))(X, X[0]),
            space.difference_points(X, X[0]),
            space.mean(X, w),
            space.mean_difference_columns(X.T, w)[1],
        )

    for mean in ("chart", "ecef"):
        s_abs, s_org = ins.InsSpace(position_mean=mean), ins.InsSpace(position_mean=mean, origin=ORIGIN)
        r_abs, rp_abs, d_abs, _, m_abs, dev_a = forms(s_abs, X)
        r_org, rp_org, d_org, dp_org, m_org, dev_o = forms(s_org, Xo)
        np.testing.assert_allclose(ins.from_origin(r_org, ORIGIN), r_abs, rtol=1e-14, atol=ROUND)
        np.testing.assert_allclose(ins.from_origin(rp_org, ORIGIN), rp_abs, atol=ROUND)
        # Differences of states ~1 km apart: metres from radians near 0.5 and 2.0 (absolute) or
        # near 1e-4 (offsets); the absolute form's own round-off is 2e-16 rad * 6.4e6 m.
        np.testing.assert_allclose(d_org, d_abs, rtol=1e-12, atol=1e-8)
        np.testing.assert_allclose(dp_org, d_abs, rtol=1e-12, atol=1e-8)
        np.testing.assert_allclose(ins.from_origin(m_org, ORIGIN), m_abs, rtol=1e-12, atol=ROUND)
        np.testing.assert_allclose(dev_o, dev_a, rtol=1e-12, atol=1e-8)


def test_rtk_observation_and_aids_with_origin():
    """The RTK fix (metres in the chart of the absolute ``ref``) and the aids that read the
    latitude give the same values on offsets; ``ins_model`` hands the origin to the aids."""
    aids = (
        jaxnav.Observation(
            ins.GnssVelocityObservation(lever_arm=jnp.array([0.3, 0.1, -0.8])), jnp.eye(3), uses_input=True
        ),
        jaxnav.Observation(ins.ZaruObservation(), jnp.eye(3)),
        jaxnav.Observation(
            ins.NhcObservation(C_bv=ins.dcm_from_euler(jnp.array([0.0, 0.02, -0.01])), lever_arm=jnp.ones(3)),
            jnp.eye(2),
            uses_input=True,
        ),
        jaxnav.Observation(ins.ZuptObservation(), jnp.eye(3)),
    )
    m_abs, m_org = _models(observations=aids)
    assert [getattr(o.h, "origin", "n/a") for o in m_org.extra_observations] == [ORIGIN] * 3 + ["n/a"]
    X = _states(jr.key(10))
    Xo = jnp.asarray(ins.to_origin(X, ORIGIN))
    u = _sample(jr.key(11))
    np.testing.assert_allclose(jax.vmap(m_org.h)(Xo), jax.vmap(m_abs.h)(X), rtol=0, atol=1e-8)
    fix = X[:, :3] + jnp.array([[1e-7, -1e-7, 0.3]])
    np.testing.assert_allclose(
        jax.vmap(m_org.h.chart)(jnp.asarray(ins.to_origin(fix, ORIGIN))),
        jax.vmap(m_abs.h.chart)(fix),
        atol=1e-8,
    )
    for oa, oo in zip(m_abs.extra_observations, m_org.extra_observations):
        if oa.uses_input:
            ya, yo = jax.vmap(oa.h, in_axes=(0, None))(X, u), jax.vmap(oo.h, in_axes=(0, None))(Xo, u)
        else:
            ya, yo = jax.vmap(oa.h)(X), jax.vmap(oo.h)(Xo)
        np.testing.assert_allclose(yo, ya, rtol=1e-13, atol=1e-18)
    other = jaxnav.Observation(ins.ZaruObservation(origin=(0.1, 0.2)), jnp.eye(3), name="zaru")
    with pytest.raises(ValueError, match="another position origin"):
        _models(observations=(other,))


# --- filter runs: a few hundred steps of the paper's circle --------------------------------


@pytest.fixture(scope="module")
def circle():
    return _circle()


def _circle():
    """One simulated run of the paper's circle (12 s, 600 steps, 12 fixes): the study's
    inputs (``benchmarks/study_float32.py``'s simulation), the absolute and the origin model."""
    from jaxnav.nav import StudySetup
    from jaxnav.nav import _mc as M
    from jaxnav.nav._study import point_arrays, setup_structure, study_truth

    setup = StudySetup(duration=12.0)
    struct = setup_structure(setup)
    truth, k0 = study_truth(struct)
    params = M.params_array(setup)
    a = point_arrays(struct, params, truth, k0)
    origin = ins.position_origin(np.asarray(truth.pos[k0]))
    ao = point_arrays(struct, params, truth, k0, origin=origin)
    ds = ins.simulate_dataset(
        jr.key(3),
        ins.scenario(setup.scenario),
        a.spec,
        imu_rate=50.0,
        gnss_rate=1.0,
        lever_arm=a.lever_arm,
        rtk_std=a.rtk_std,
        truth=truth,
    )
    n = int(truth.t.shape[0]) - 1 - k0
    us = ins.imu_samples(ds.imu.dtheta[k0:], ds.imu.dvel[k0:], jnp.diff(truth.t)[k0:])
    fix = np.arange(50, n + 1, 50)  # 1 Hz fixes at truth samples (the study's, k0 = 0)
    np.testing.assert_allclose(np.asarray(ds.rtk.t), np.asarray(truth.t)[fix])
    zs = jnp.zeros((n, 3)).at[fix - 1].set(jax.vmap(a.model.h.chart)(ds.rtk.pos))
    has_z = jnp.zeros(n, dtype=bool).at[fix - 1].set(True)
    return dict(a=a, ao=ao, origin=origin, us=us, zs=zs, has_z=has_z, truth=truth, k0=k0)


def _run(case, origin: bool, dtype):
    """The ACKF over the circle in ``dtype``: ``(means (T, 22) absolute, float64; health)``."""
    a = case["ao" if origin else "a"]
    filt = make_filter("ackf")

    def run(model, x0, P0, zs, us, has_z):
        res = filter_scan(filt, model, x0, P0, zs, us, has_z, save=Save(fn=lambda o, _: (o.mean, o.health)))
        return res.saved

    def cast(t):
        return jax.tree_util.tree_map(
            lambda v: (
                jnp.asarray(np.asarray(v), dtype) if jnp.issubdtype(jnp.asarray(v).dtype, jnp.floating) else v
            ),
            t,
        )

    with jax.enable_x64(dtype == jnp.float64):
        args = cast((a.model, a.x0, a.P0, case["zs"], case["us"]))
        mean, health = jax.jit(run)(*args, case["has_z"])
        mean, health = np.asarray(mean), np.asarray(health)
    assert mean.dtype == dtype
    return (ins.from_origin(mean, case["origin"]) if origin else mean.astype(np.float64)), health


def _horizontal_m(m, ref):
    """Horizontal distance [m] of the means ``m`` from ``ref`` (both absolute)."""
    space = ins.InsSpace()
    d = jax.vmap(space.difference)(jnp.asarray(m), jnp.asarray(ref))[:, TANGENT.pos]
    return np.linalg.norm(np.asarray(d)[:, :2], axis=1)


@pytest.mark.slow
def test_filter_run_with_origin_equals_absolute_run_in_float64(circle):
    m_abs, h_abs = _run(circle, False, jnp.float64)
    m_org, h_org = _run(circle, True, jnp.float64)
    assert not h_abs.any() and not h_org.any()
    # Same filter, same data. The difference is the absolute form's own rounding: its latitude
    # and longitude near 0.49 and 1.97 rad are held to an ulp, 5.6e-17 and 2.2e-16 rad (0.35 nm
    # north, 1.2 nm east), and each step's ~1e-8 rad increment is rounded to it (the offsets
    # keep ~1e-20 rad); over the run at most half an ulp a step, which the fixes hand on to
    # the velocity, attitude and sensor errors (gains below 1/s).
    ulp_m = max(np.spacing(ORIGIN[0]) * 6.4e6, np.spacing(ORIGIN[1]) * 6.4e6 * np.cos(ORIGIN[0]))
    bound = 0.5 * ulp_m * len(m_abs)
    assert _horizontal_m(m_org, m_abs).max() < bound
    np.testing.assert_allclose(m_org[:, 2:], m_abs[:, 2:], rtol=0, atol=bound)


@pytest.mark.slow
def test_float32_with_origin_holds_the_position_where_absolute_float32_does_not(circle):
    """At 28.2 N, 112.9 E float32 spaces the absolute latitude 0.19 m and longitude 0.67 m
    apart and loses the steps' increments; offsets from the origin keep the float32 ACKF
    within centimetres of the float64 one."""
    ref, _ = _run(circle, False, jnp.float64)
    m32o, h32o = _run(circle, True, jnp.float32)
    m32a, _ = _run(circle, False, jnp.float32)
    err_origin = _horizontal_m(m32o, ref)
    assert not h32o.any()
    assert err_origin.max() < 2e-3, err_origin.max()  # float32's own round-off: a fraction of a mm
    # Absolute float32: decimetres off from the first seconds (then it fails altogether,
    # non-finite from about 7 s): compared where it is still finite.
    finite = np.all(np.isfinite(m32a), axis=1)
    assert finite[:100].all()
    err_abs = _horizontal_m(m32a[finite], ref[finite])
    assert err_abs[:100].max() > 0.1, err_abs[:100].max()


@pytest.mark.slow
def test_srackf_float32_with_origin_reduced_paper_study_within_float64_interval():
    """``benchmarks/study_float32.py``'s ``paper-origin-prior`` reduced to 6 runs of 60 s: at the
    paper's location, with the origin, the float32 SR-ACKF is healthy and positive definite in
    every run and its RMSE within the absolute float64 ACKF's Monte-Carlo 95% interval."""
    import sys
    from pathlib import Path

    from jaxnav.nav import StudySetup

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
    import study_float32 as S

    setup_kw, traj_kw = S.VARIANTS["paper-origin-prior"]
    cases = (("ackf_float64", "ackf", "float64"), ("srackf_float32_origin", "srackf", "float32"))
    out = S.study(StudySetup(duration=60.0, **setup_kw), traj_kw, np.arange(6), 6, 0, False, cases)
    assert out["float32_spacing_m"]["east"] > 0.5  # absolute float32 could not hold it here
    ref, sr = out["summary"]["ackf_float64"], out["summary"]["srackf_float32_origin"]
    assert ref["unhealthy_runs"] == 0
    assert_healthy_within_interval(sr, ref)
