"""jaxnav.learn: the innovation likelihood, its gradient, fitting, the INS layer, `jaxnav tune`."""

from __future__ import annotations

import json
import re

import equinox as eqx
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
    return jnp.stack([x[0] + DT * x[1],
                      x[1] - DT * (jnp.sin(x[0]) + 0.3 * x[1]) + w[0] * (1.0 + 0.5 * jnp.sin(x[0]) ** 2)])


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
    ref = jaxnav.run_filter(filt, _model_fn(learn.constrain(p)), M0, P0, generic.zs,
                            has_z=generic.has_z)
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
        np.asarray(res.params["q"].raw).view(np.uint8), np.asarray(p0["q"].raw).view(np.uint8))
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
    ds = ins.simulate_dataset(jr.key(seed), traj, spec, imu_rate=imu_rate, gnss_rate=gnss_rate,
                              lever_arm=(0.2, -0.1, -0.5), truth=truth)
    t = np.asarray(truth.t)
    steps = build_steps(t[1:], np.asarray(ds.imu.dtheta), np.asarray(ds.imu.dvel), np.diff(t),
                        np.asarray(ds.rtk.t), np.asarray(ds.rtk.pos), np.asarray(ds.rtk.std),
                        ref=np.asarray(truth.pos[0]))
    x0 = jnp.concatenate([truth.pos[0], truth.vel[0], truth.quat[0], jnp.zeros(12)])
    P0_ins = initial_cov(1.0, 0.5, np.radians(15.0), *spec.total_std())
    return spec, steps, x0, P0_ins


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
    grad = eqx.filter_grad(lambda p: learn.negative_log_likelihood(p, noise, filt, data, chunk_size=None))(params)
    # The loss is -run_filter's log-likelihood of the same model (an independent scan).
    ref = jaxnav.run_filter(filt, noise(learn.constrain(params)), x0, P0_ins, steps.zs, steps.us,
                            steps.has_z)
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
    nio.write_gnss_text(path, nio.GnssData(t=gnss.t, lat_rad=gnss.lat_rad, lon_rad=gnss.lon_rad,
                                           h=gnss.h, std_ned=gnss.std_ned * factor))


def test_tune_cli_recovers_gnss_std_from_4x_wrong(tmp_path, capsys):
    """Simulated KF-GINS files whose GNSS std columns claim 4x the real noise: `jaxnav tune`
    (with the EKF, the cheapest likelihood) brings gnssstd within 20% of the truth, lowers the loss, and the filter's RMSE with the
    learned values is no worse than with the file's (wrong) std."""
    from jaxnav import cli
    from jaxnav.pipeline import run_config, simulate_to_files

    true_std = np.array([0.05, 0.05, 0.10])  # simulate_rtk's default (paper Sec. 4)
    simulate_to_files("circle", tmp_path, seed=2, imu_rate=20.0, gnss_rate=2.0, duration=60.0)
    _scale_gnss_std(tmp_path / "gnss.txt", 4.0)
    cfg_path, out = tmp_path / "config.yaml", tmp_path / "tuned.yaml"
    assert cli.main(["tune", str(cfg_path), "--params", "gnssstd", "--steps", "25", "--window", "0",
                      "--filter", "ekf", "--out", str(out)]) == 0
    printed = json.loads(capsys.readouterr().out)
    report = json.loads(out.with_suffix(".json").read_text())
    learned = np.asarray(report["learned"]["gnssstd"])
    np.testing.assert_allclose(report["initial"]["gnssstd"], 4 * true_std, rtol=1e-9)
    assert np.all(np.abs(learned / true_std - 1.0) < 0.20), learned
    assert report["loss_final"] < report["loss_initial"]
    assert len(report["loss_history"]) == 26 and printed["learned"] == report["learned"]
    # The tuned config: same schema, gnssstd set, everything else unchanged.
    cfg, tuned = nio.load_config(cfg_path), nio.load_config(out)
    np.testing.assert_allclose(tuned.gnssstd, learned, rtol=1e-12)
    assert tuned.replace(gnssstd=None) == cfg
    rmse = {}
    for name, c in (("wrong", cfg), ("tuned", tuned)):
        s = run_config(c.replace(outputpath=tmp_path / name), filter_name="ekf",
                       truth_path=tmp_path / "truth.nav", plots=False)
        rmse[name] = s.truth.rmse_after_30s["position_m"]
    assert rmse["tuned"] <= rmse["wrong"], rmse
    # Unknown names: a clear error, nothing written.
    bad = tmp_path / "bad.yaml"
    assert cli.main(["tune", str(cfg_path), "--params", "gnssstd,foo", "--out", str(bad)]) == 1
    assert "unknown --params name(s) 'foo'" in capsys.readouterr().err and not bad.exists()
