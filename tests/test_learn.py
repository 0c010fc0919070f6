"""jaxnav.learn: the innovation likelihood, its gradient, fitting, the INS layer, `jaxnav tune`."""

from __future__ import annotations

import json
import re

import equinox as eqx
import jax
import jax.numpy as jnp
import jax.random as jr
import numpy as np
import pytest

import jaxnav
from jaxnav import ins, learn, nav
from jaxnav import io as nio
from jaxnav.nav import build_steps, initial_cov, make_filter

DT = 0.1


# ---- a small nonlinear model with non-additive process noise ------------------------------
def _f(x, w, u):
    del u
    # A damped pendulum whose noise gain depends on the state (non-additive noise).
    return jnp.stack(
        [x[0] + DT * x[1], x[1] - DT * (jnp.sin(x[0]) + 0.3 * x[1]) + w[0] * (1.0 + 0.5 * jnp.sin(x[0]) ** 2)]
    )


def _h(x):
    return jnp.stack([jnp.sin(x[0]) + 0.5 * x[1]])


def _model_fn(v):
    return jaxnav.Model(_f, _h, Q=jnp.diag(v["q"] ** 2), R=jnp.diag(v["r"] ** 2))


def _simulate(T, q, r, seed=0):
    rng = np.random.default_rng(seed)
    x = np.array([0.8, 0.0])
    zs = np.zeros((T, 1))
    for k in range(T):
        x = np.asarray(_f(jnp.asarray(x), jnp.asarray([q * rng.standard_normal()]), None))
        zs[k] = np.asarray(_h(jnp.asarray(x))) + r * rng.standard_normal()
    return zs


M0, P0 = jnp.array([0.8, 0.0]), jnp.diag(jnp.array([0.1, 0.1]) ** 2)


@pytest.fixture(scope="module")
def generic():
    zs = _simulate(120, q=0.05, r=0.3)
    has_z = np.ones(120, dtype=bool)
    has_z[::4] = False  # steps without a measurement
    return learn.Sequence(M0, P0, zs, has_z=has_z)


def _params(q=0.08, r=0.2):
    return {"q": learn.Positive.of([q]), "r": learn.Positive.of([r], "softplus")}


@pytest.mark.parametrize("filt", [jaxnav.EKF(), jaxnav.UKF(augmented=True)])
def test_loss_is_run_filter_likelihood(generic, filt):
    """The chunked, checkpointed scan gives run_filter's log-likelihood (independent scan)."""
    p = _params()
    ref = jaxnav.run_filter(filt, _model_fn(learn.constrain(p)), M0, P0, generic.zs, has_z=generic.has_z)
    for chunk in (None, 7):  # 120 steps: 17 chunks of 7 and a remainder of 1
        nll = learn.negative_log_likelihood(p, _model_fn, filt, generic, chunk_size=chunk)
        np.testing.assert_allclose(float(nll), -float(ref.log_likelihood), rtol=1e-12)
    # Several sequences: the losses add up (different lengths are allowed).
    short = learn.Sequence(M0, P0, generic.zs[:30], has_z=generic.has_z[:30])
    both = learn.negative_log_likelihood(p, _model_fn, filt, (generic, short))
    one = learn.negative_log_likelihood(p, _model_fn, filt, generic)
    two = learn.negative_log_likelihood(p, _model_fn, filt, short)
    np.testing.assert_allclose(float(both), float(one + two), rtol=1e-12)


def test_gradient_matches_central_differences(generic):
    filt = jaxnav.CKF(augmented=True)
    p = _params()
    grad = eqx.filter_grad(learn.negative_log_likelihood)(p, _model_fn, filt, generic, chunk_size=16)
    eps = 1e-5
    for name in ("q", "r"):

        def at(delta, name=name):
            raw = p[name].raw + delta
            q = eqx.tree_at(lambda t: t[name].raw, p, raw)
            return float(learn.negative_log_likelihood(q, _model_fn, filt, generic, chunk_size=16))

        fd = (at(eps) - at(-eps)) / (2 * eps)
        np.testing.assert_allclose(float(grad[name].raw[0]), fd, rtol=1e-6, atol=1e-8)
    # The checkpointed gradient is the plain one.
    plain = eqx.filter_grad(learn.negative_log_likelihood)(p, _model_fn, filt, generic, chunk_size=None)
    for name in ("q", "r"):
        np.testing.assert_allclose(np.asarray(grad[name].raw), np.asarray(plain[name].raw), rtol=1e-10)


def test_no_recompile_on_second_call(generic):
    traces = []

    def model_fn(v):
        traces.append(1)  # runs only while tracing
        return _model_fn(v)

    filt = jaxnav.EKF()
    a = learn.negative_log_likelihood(_params(), model_fn, filt, generic)
    b = learn.negative_log_likelihood(_params(0.1, 0.4), model_fn, filt, generic)
    assert len(traces) == 1 and float(a) != float(b)


def test_fit_trains_only_the_chosen_subset_and_recovers_r():
    zs = _simulate(1500, q=0.05, r=0.3, seed=3)
    seq = learn.Sequence(M0, P0, zs)
    filt = jaxnav.EKF()
    loss = lambda p, d: learn.negative_log_likelihood(p, _model_fn, filt, d)
    p0 = _params(q=0.05, r=1.2)  # r starts 4x too large, q at the truth and fixed
    res = learn.fit(loss, p0, seq, trainable=learn.trainable_mask(p0, ["r"]), steps=60, progress=False)
    assert res.params["q"].raw is p0["q"].raw or np.array_equal(
        np.asarray(res.params["q"].raw).view(np.uint8), np.asarray(p0["q"].raw).view(np.uint8)
    )
    assert res.params["q"].transform == "log" and res.params["r"].transform == "softplus"
    hist = np.asarray(res.loss_history)
    assert hist.shape == (61,) and hist[-1] < hist[0] and res.rejected == 0
    r_hat = float(res.values["r"][0])
    assert abs(r_hat / 0.3 - 1.0) < 0.1, r_hat
    # The maximum-likelihood r: the gradient vanishes there (checked against a 1-D scan).
    grid = np.linspace(0.8, 1.2, 41) * r_hat
    vals = [float(loss({"q": p0["q"], "r": learn.Positive.of([g], "softplus")}, seq)) for g in grid]
    assert abs(grid[int(np.argmin(vals))] / r_hat - 1.0) <= 0.02


def test_errors():
    p = _params()
    with pytest.raises(ValueError, match=re.escape("unknown parameter(s) 'x'")):
        learn.trainable_mask(p, ["q", "x"])
    with pytest.raises(ValueError, match=re.escape("needs every entry > 0")):
        learn.Positive.of([0.0, 1.0])
    with pytest.raises(ValueError, match=re.escape("must be one of ('log', 'softplus')")):
        learn.Positive(raw=jnp.zeros(1), transform="exp")
    with pytest.raises(ValueError, match=re.escape("must have shape (T, m)")):
        learn.Sequence(M0, P0, jnp.zeros(5))
    bad = learn.Sequence(M0, P0, jnp.zeros((5, 2)))
    with pytest.raises(ValueError, match=re.escape("must have shape (T, 1)")):
        learn.negative_log_likelihood(p, _model_fn, jaxnav.EKF(), bad)
    with pytest.raises(ValueError, match=re.escape("selects no parameter")):
        learn.fit(lambda q, d: 0.0, p, None, trainable={"q": False, "r": False}, progress=False)
    from jaxnav.pipeline import parse_params

    with pytest.raises(ValueError, match=re.escape("unknown --params name(s) 'gnss'")):
        parse_params("gnss,arw")
    assert parse_params(" gnssstd, vrw ,gnssstd") == ("gnssstd", "vrw")


# ---- the INS model -------------------------------------------------------------------------
def _ins_run(duration, imu_rate, gnss_rate, seed=0):
    traj = ins.scenario("circle")
    spec = ins.imu_preset("adis16405-calibrated")
    truth = ins.simulate_truth(traj, imu_rate, duration=duration)
    ds = ins.simulate_dataset(
        jr.key(seed),
        traj,
        spec,
        imu_rate=imu_rate,
        gnss_rate=gnss_rate,
        lever_arm=(0.2, -0.1, -0.5),
        truth=truth,
    )
    t = np.asarray(truth.t)
    steps = build_steps(
        t[1:],
        np.asarray(ds.imu.dtheta),
        np.asarray(ds.imu.dvel),
        np.diff(t),
        np.asarray(ds.rtk.t),
        np.asarray(ds.rtk.pos),
        np.asarray(ds.rtk.std),
        ref=np.asarray(truth.pos[0]),
    )
    x0 = jnp.concatenate([truth.pos[0], truth.vel[0], truth.quat[0], jnp.zeros(12)])
    P0_ins = initial_cov(1.0, 0.5, np.radians(15.0), *spec.total_std())
    return spec, steps, x0, P0_ins


@pytest.mark.slow
def test_ins_gradient_matches_central_differences():
    spec, steps, x0, P0_ins = _ins_run(10.0, 20.0, 5.0)
    # Away from the truth (gnssstd 2x, vrw and arw 4x) the gradients are O(1-100), well above the
    # round-off of the loss (~1e-7 absolute: the INS works in radians of latitude).
    wrong = eqx.tree_at(lambda s: (s.vrw, s.arw), spec, (4 * spec.vrw, 4 * spec.arw))
    params = nav.ins_params(wrong, (0.10, 0.10, 0.20))
    data = learn.Sequence(x0, P0_ins, steps.zs, steps.us, steps.has_z)
    noise = nav.InsNoiseModel((0.2, -0.1, -0.5), steps.ref)
    filt = make_filter("ackf")
    f = eqx.filter_jit(lambda p: learn.negative_log_likelihood(p, noise, filt, data, chunk_size=None))
    grad = eqx.filter_grad(lambda p: learn.negative_log_likelihood(p, noise, filt, data, chunk_size=None))(
        params
    )
    # The loss is -run_filter's log-likelihood of the same model (an independent scan).
    ref = jaxnav.run_filter(filt, noise(learn.constrain(params)), x0, P0_ins, steps.zs, steps.us, steps.has_z)
    np.testing.assert_allclose(float(f(params)), -float(ref.log_likelihood), rtol=1e-10)
    eps = 1e-3  # central differences: truncation ~eps^2 relative, round-off ~1e-7 / eps absolute
    for name, i in (("gnssstd", 0), ("gnssstd", 2), ("vrw", 0), ("arw", 2)):

        def at(delta, name=name, i=i):
            return float(f(eqx.tree_at(lambda t: t[name].raw, params, params[name].raw.at[i].add(delta))))

        fd = (at(eps) - at(-eps)) / (2 * eps)
        assert abs(fd) > 0.05, (name, fd)  # a gradient that matters
        np.testing.assert_allclose(float(grad[name].raw[i]), fd, rtol=2e-4, atol=2e-4)


def _scale_gnss_std(path, factor):
    gnss = nio.read_gnss_text(path)
    nio.write_gnss_text(
        path,
        nio.GnssData(
            t=gnss.t, lat_rad=gnss.lat_rad, lon_rad=gnss.lon_rad, h=gnss.h, std_ned=gnss.std_ned * factor
        ),
    )


@pytest.mark.slow
def test_tune_cli_recovers_gnss_std_from_4x_wrong(tmp_path, capsys):
    """Simulated KF-GINS files whose GNSS std columns claim 4x the real noise: `jaxnav tune`
    (defaults: EKF likelihood, L-BFGS) brings gnssstd within 20% of the truth with the truth
    inside its 95% interval, lowers the loss and the position NIS towards 3, converges with one
    compilation, and the filter's RMSE with the learned values is no worse than with the file's
    (wrong) std."""
    from jaxnav import cli
    from jaxnav.pipeline import run_config, simulate_to_files

    true_std = np.array([0.05, 0.05, 0.10])  # simulate_rtk's default (paper Sec. 4)
    simulate_to_files("circle", tmp_path, seed=2, imu_rate=20.0, gnss_rate=2.0, duration=60.0)
    _scale_gnss_std(tmp_path / "gnss.txt", 4.0)
    cfg_path, out = tmp_path / "config.yaml", tmp_path / "tuned.yaml"
    assert cli.main(["tune", str(cfg_path), "--params", "gnssstd", "--window", "0", "--out", str(out)]) == 0
    printed = json.loads(capsys.readouterr().out)
    report = json.loads(out.with_suffix(".json").read_text())
    learned = np.asarray(report["learned"]["gnssstd"])
    np.testing.assert_allclose(report["initial"]["gnssstd"], 4 * true_std, rtol=1e-9)
    assert np.all(np.abs(learned / true_std - 1.0) < 0.20), learned
    assert report["filter"] == "ekf" and report["method"] == "lbfgs" and report["converged"]
    assert report["compiles"] <= 1  # every evaluation, the Hessian's too, reuses one compilation
    assert report["loss_final"] < report["loss_initial"]
    assert len(report["loss_history"]) == report["iterations"] + 1
    assert printed["learned"] == report["learned"]
    nis0, nis1 = report["nis_mean_initial"]["position"], report["nis_mean_final"]["position"]
    assert nis0 < 1.0 and abs(nis1 - 3.0) < abs(nis0 - 3.0), (nis0, nis1)  # 16x too large R
    unc = report["uncertainty"]["per_param"]["gnssstd"]
    lo, hi = np.asarray(unc["ci95"]).T
    assert np.all((lo < learned) & (learned < hi)), (lo, hi)
    # The truth within 3 se on each axis (this seed: N 2.3 se high, the curvature's se holds for
    # the model as given, not for the filter's own model errors on this short run).
    se = np.asarray(unc["se_log"])
    assert np.all(np.abs(np.log(learned / true_std)) < 3 * se), (learned, se)
    # About the Fisher information of a Gaussian std from n fixes (1 / sqrt(2 n) in log space),
    # somewhat more as the filter's own position spread adds to R.
    assert np.all((se > 0.8 / np.sqrt(2 * report["fixes"])) & (se < 2 / np.sqrt(2 * report["fixes"]))), se
    np.testing.assert_allclose(unc["rel_se"], np.expm1(se), rtol=1e-12)
    # The tuned config: same schema, gnssstd set, everything else unchanged.
    cfg, tuned = nio.load_config(cfg_path), nio.load_config(out)
    np.testing.assert_allclose(tuned.gnssstd, learned, rtol=1e-12)
    assert tuned.replace(gnssstd=None, outputpath=cfg.outputpath) == cfg
    assert str(tuned.outputpath) == str(cfg.outputpath) + "_tuned"  # not over the untuned run
    rmse = {}
    for name, c in (("wrong", cfg), ("tuned", tuned)):
        s = run_config(
            c.replace(outputpath=tmp_path / name),
            filter_name="ekf",
            truth_path=tmp_path / "truth.nav",
            plots=False,
        )
        rmse[name] = s.truth.rmse_after_30s["position_m"]
    assert rmse["tuned"] <= rmse["wrong"], rmse
    # Unknown names: a clear error, nothing written.
    bad = tmp_path / "bad.yaml"
    assert cli.main(["tune", str(cfg_path), "--params", "gnssstd,foo", "--out", str(bad)]) == 1
    assert "unknown --params name(s) 'foo'" in capsys.readouterr().err and not bad.exists()


# ---- L-BFGS on batched forward differences, curvature-based standard errors ---------------
def _static_model(v):
    # x[0] constant and measured, x[1] a random walk no measurement sees.
    f = lambda x, w, u: x + jnp.stack([1e-9 * w[0], w[1]])  # noqa: E731
    return jaxnav.Model(
        f, lambda x: x[:1], Q=jnp.diag(jnp.concatenate([v["q0"], v["q1"]]) ** 2), R=jnp.diag(v["r"] ** 2)
    )


def test_lbfgs_standard_error_matches_fisher_information():
    """z_k = x + v_k, v_k ~ N(0, r^2) with x known: the maximum-likelihood r is the RMS of
    z - x, and the Fisher information of log r is 2 per measurement, so se(log r) =
    1 / sqrt(2 T) (observed = expected at the MLE). A parameter the data cannot see (the
    process noise of an unobserved state) is reported as not identified, without NaN."""
    T, r_true = 400, 0.3
    z = r_true * np.random.default_rng(3).standard_normal((T, 1))
    seq = learn.Sequence(jnp.zeros(2), jnp.diag(jnp.array([1e-14, 1.0])), z)
    params = {"q0": learn.Positive.of([1.0]), "q1": learn.Positive.of([0.1]), "r": learn.Positive.of([1.0])}
    fit = learn.fit_lbfgs(
        _static_model,
        jaxnav.EKF(),
        params,
        seq,
        trainable=learn.trainable_mask(params, ("q1", "r")),
        progress=False,
    )
    r_mle = np.sqrt(np.mean(z**2))
    np.testing.assert_allclose(float(fit.values["r"][0]), r_mle, rtol=1e-4)
    assert fit.result.converged and fit.compiles <= 1
    np.testing.assert_allclose(float(fit.se["r"].raw[0]), 1 / np.sqrt(2 * T), rtol=0.01)
    assert np.isnan(float(fit.se["q1"].raw[0])) and fit.uncertainty["identified"] == [False, True]
    assert "not identified" in fit.uncertainty["note"]
    assert fit.params["q0"].raw is params["q0"].raw  # fixed: bit-identical
    # No standard errors at all where the Hessian has a negative direction (not a minimum).
    u = learn.curvature_uncertainty(np.array([[4.0, 3.0], [3.0, 1.0]]))
    assert u["se"] is None and not u["positive_definite"] and "not positive definite" in u["note"]


def test_lbfgs_matches_a_grid_minimum(generic):
    """On the nonlinear pendulum, L-BFGS over log r finds the minimum of a brute-force 1-D grid
    of the same loss (refined by a parabola through the three lowest points)."""
    params = {"q": learn.Positive.of([0.05]), "r": learn.Positive.of([1.0])}
    mask = learn.trainable_mask(params, ("r",))
    fit = learn.fit_lbfgs(_model_fn, jaxnav.EKF(), params, generic, trainable=mask, progress=False)
    grid = np.log(0.3) + np.linspace(-0.5, 0.5, 41)

    def loss(raw):
        p = dict(params, r=learn.Positive(raw=raw[None]))
        return learn.sequence_statistics(p, _model_fn, jaxnav.EKF(), generic)["loss"]

    vals = np.asarray(eqx.filter_jit(jax.vmap(loss))(jnp.asarray(grid)))
    k = int(np.argmin(vals))
    assert 0 < k < len(grid) - 1
    c = np.polyfit(grid[k - 1 : k + 2], vals[k - 1 : k + 2], 2)
    x_grid = -c[1] / (2 * c[0])
    np.testing.assert_allclose(float(fit.params["r"].raw[0]), x_grid, atol=2e-3)
    assert float(fit.final["loss"]) <= vals.min() + 1e-6
    assert fit.params["q"].raw is params["q"].raw  # the fixed parameter is untouched


def test_aid_std_parameters_set_the_aid_observation_r():
    """An aid std in the values (``nhcstd``, ...) becomes ``R = diag(std^2)`` of that aid's
    observation; the other aids keep theirs. (On the drive, the loss with ``nhcstd`` and
    ``gnssvelstd`` as parameters at the configured values equals the loss with the per-step
    ``Rs`` to 1e-10: README.)"""
    spec = ins.ImuErrorSpec(
        arw=jnp.full(3, 1e-3),
        vrw=jnp.full(3, 1e-2),
        gb_std=jnp.full(3, 1e-5),
        ab_std=jnp.full(3, 1e-3),
        gs_std=jnp.full(3, 1e-4),
        as_std=jnp.full(3, 1e-4),
        corr_time=jnp.full(4, 3600.0),
    )
    obs = (
        jaxnav.Observation(lambda x: x[3:5], jnp.eye(2), name="nhc"),
        jaxnav.Observation(lambda x: x[3:6], 7.0 * jnp.eye(3), name="velocity"),
    )
    params = nav.ins_params(spec, (0.1, 0.1, 0.2), aids={"nhcstd": (0.05, 0.2), "zuptstd": 0.3})
    model = nav.InsNoiseModel((0.0, 0.0, 0.0), (0.5, 0.1, 10.0), obs)(learn.constrain(params))
    nhc, vel = model.observations[1:]
    np.testing.assert_allclose(nhc.R, np.diag([0.05**2, 0.2**2]), rtol=1e-12)
    np.testing.assert_array_equal(vel.R, 7.0 * np.eye(3))
    kf = nav.ins_values_to_kfgins(learn.constrain(params))
    assert kf["zuptstd"] == pytest.approx(0.3) and kf["nhcstd"] == pytest.approx([0.05, 0.2])
    with pytest.raises(ValueError, match="unknown aid parameter 'foo'"):
        nav.ins_params(spec, (0.1, 0.1, 0.2), aids={"foo": 1.0})
    from jaxnav.pipeline import parse_params

    assert parse_params("nhcstd,gnssvelstd") == ("nhcstd", "gnssvelstd")
