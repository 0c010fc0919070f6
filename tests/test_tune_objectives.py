"""`jaxnav tune` for what users need (issue 38, part 3): the dead-reckoning objective (its
outages, its weights, and the likelihood it scores against an exact Kalman filter), values that
are not identified kept, the tuned YAML (the user's file, only learned keys changed), the help
text. Cheap: NumPy references and small models."""

from __future__ import annotations

import math
import types

import equinox as eqx
import jax.numpy as jnp
import numpy as np
import pytest

import jaxnav
from jaxnav import io as nio
from jaxnav.learn import Positive, Sequence, negative_log_likelihood
from jaxnav.nav import build_steps
from jaxnav.nav._learn import OutagePlan, outage_sequences


def test_outage_plan_windows_cover_the_window_in_phases():
    plan = OutagePlan(length=20.0, recover=10.0, phases=2, settle=5.0)
    w0 = plan.windows(100.0, 200.0, 0)
    w1 = plan.windows(100.0, 200.0, 1)
    assert w0 == [(105.0, 125.0), (135.0, 155.0), (165.0, 185.0)]
    assert w1 == [(120.0, 140.0), (150.0, 170.0)]  # shifted by half a period; 180-200 does not end inside
    assert all(b - a == 20.0 for a, b in w0 + w1)


def _steps(n_fix=60, vel=True):
    t = np.arange(1, 10 * n_fix + 1) * 0.1
    z3 = np.zeros((len(t), 3))
    tf = np.arange(1.0, n_fix + 0.5, 1.0)
    pos = np.tile([0.7, -1.8, 100.0], (len(tf), 1))
    steps = build_steps(t, z3, z3, np.full(len(t), 0.1), tf, pos, np.full((len(tf), 3), 0.02))
    if vel:
        k = steps.fix_steps()
        steps = steps.with_aid("velocity", k, np.zeros((len(k), 3)), np.full((len(k), 3), 0.1))
        imu = steps.imu_steps()
        steps = steps.with_aid("nhc", imu, np.zeros((len(imu), 2)), np.full((len(imu), 2), 0.1))
    return steps


def test_outage_sequences_cut_the_gnss_keep_the_other_aids_and_score_the_fix_after():
    steps = _steps()
    plan = OutagePlan(length=10.0, recover=5.0, phases=2, settle=5.0)
    seqs = outage_sequences(steps, jnp.zeros(22), jnp.eye(21), None, plan)
    t = np.asarray(steps.t)
    pos, vel, nhc = (np.asarray(h) for h in steps.filter_inputs()[2])
    assert len(seqs) == 2
    for ph, seq in enumerate(seqs):
        hp, hv, hn = (np.asarray(h) for h in seq.has_z)
        w = np.asarray(seq.weight)
        wins = plan.windows(float(t[0]), float(t[-1]), ph)
        inside = np.zeros(len(t), bool)
        for a, b in wins:
            inside |= (t > a) & (t <= b)
        scored = [int(np.flatnonzero((t > b) & pos)[0]) for a, b in wins]
        np.testing.assert_array_equal(hp, pos & ~inside)
        np.testing.assert_array_equal(hn, nhc)  # the NHC stays in the outages
        expect_v = vel & ~inside
        expect_v[scored] = False  # the scored step carries the position only
        np.testing.assert_array_equal(hv, expect_v)
        np.testing.assert_array_equal(np.flatnonzero(w), scored)
        assert np.all(w[scored] == 1.0)
        assert np.all(t[scored] - np.array([b for _, b in wins]) <= 1.0 + 1e-9)


def test_outage_sequences_refuse_a_window_too_short():
    with pytest.raises(ValueError, match="no artificial outage of 20 s"):
        outage_sequences(_steps(n_fix=20), jnp.zeros(22), jnp.eye(21), None, OutagePlan(20.0))


def test_outage_likelihood_is_the_exact_predictive_density_and_differentiable():
    """A scalar random walk measured every step, fixes removed over an outage and only the
    first fix after it scored (the weights of :func:`outage_sequences`): the loss equals
    ``-log N(z_end; m, P + L q + r)`` of an exact Kalman filter (NumPy), and its gradient in
    the log-noise matches central differences."""
    rng = np.random.default_rng(2)
    T, q, r = 40, 0.3, 0.2
    z = np.cumsum(rng.normal(0, math.sqrt(q), T)) + rng.normal(0, math.sqrt(r), T)
    has = np.ones(T, bool)
    has[15:25] = False  # the outage: steps 15..24; the fix at 25 is scored
    w = np.zeros(T)
    w[25] = 1.0

    def model_fn(v):
        return jaxnav.Model(
            lambda x, n, u: x + n,
            lambda x: x,
            Q=jnp.reshape(v["q"] ** 2, (1, 1)),
            R=jnp.reshape(v["r"] ** 2, (1, 1)),
            additive_noise=False,
        )

    seq = Sequence(
        jnp.zeros(1), jnp.eye(1), jnp.asarray(z)[:, None], has_z=jnp.asarray(has), weight=jnp.asarray(w)
    )
    params = dict(q=Positive.of(math.sqrt(q)), r=Positive.of(math.sqrt(r)))
    loss = float(negative_log_likelihood(params, model_fn, jaxnav.EKF(), seq))
    # exact KF (NumPy): filter the first 15 fixes, predict over the outage, score fix 25
    m, P = 0.0, 1.0
    for k in range(T):
        P += q
        if k == 25:
            S = P + r
            ref = 0.5 * ((z[k] - m) ** 2 / S + math.log(2 * math.pi * S))
            break
        if has[k]:
            K = P / (P + r)
            m, P = m + K * (z[k] - m), (1 - K) * P
    assert loss == pytest.approx(ref, rel=1e-9)
    g = eqx.filter_grad(negative_log_likelihood)(params, model_fn, jaxnav.EKF(), seq)
    h = 1e-5
    for k in ("q", "r"):
        up = dict(params)
        dn = dict(params)
        up[k] = Positive(raw=params[k].raw + h)
        dn[k] = Positive(raw=params[k].raw - h)
        fd = (
            float(negative_log_likelihood(up, model_fn, jaxnav.EKF(), seq))
            - float(negative_log_likelihood(dn, model_fn, jaxnav.EKF(), seq))
        ) / (2 * h)
        assert float(g[k].raw) == pytest.approx(fd, rel=1e-5, abs=1e-9)


def test_values_not_identified_keep_their_configured_value_and_are_named():
    """The Hessian's order is the names sorted (ravel_pytree of a dict): vrw's second axis
    flat, arw identified."""
    from jaxnav.pipeline._tune import _keep_unidentified

    H = np.diag([5.0, 5.0, 5.0, 5.0, 0.01, 5.0])  # arw x, y, z, vrw x, y, z
    res = types.SimpleNamespace(uncertainty=dict(identified=[True] * 4 + [False, True], hessian=H.tolist()))
    learned = dict(vrw=[1.1, 0.05, 0.9], arw=[7.0, 8.0, 9.0])
    initial = dict(vrw=[1.0, 1.0, 1.0], arw=[3.0, 3.0, 0.5])
    out, lines = _keep_unidentified(res, ("vrw", "arw"), learned, initial)
    assert out["vrw"] == [1.1, 1.0, 0.9] and out["arw"] == [7.0, 8.0, 9.0]
    assert len(lines) == 1 and lines[0].startswith("vrw[1] not identified")
    assert "0.05" in lines[0] and "configured 1" in lines[0]


_SRC = """\
# my walk config: a comment the tuned file must keep
imupath: "imu.csv"   # raw CSV
imuformat: "rtklib-csv"
imutag: "imu.csv.tag"
imutimeoffset: 0.0
imudatarate: 50
gnsspath: "gnss.pos"
gnssformat: "rtklib-pos"
outputpath: "out"
initpos: [40.0, -105.0, 1600.0]
initvel: [0.0, 0.0, 0.0]
initatt: [0.0, 0.0, 0.0]
initposstd: [0.05, 0.05, 0.1]
initvelstd: [0.05, 0.05, 0.05]
initattstd: [2.0, 2.0, 10.0]
imunoise:
  arw: [3.0, 3.0, 0.5]   # from the data sheet
  vrw: [1.0, 1.0, 1.0]
  gbstd: [5.8, 5.8, 5.8]
  abstd: [291.0, 291.0, 291.0]
  gsstd: [1000.0, 1000.0, 1000.0]
  asstd: [1000.0, 1000.0, 1000.0]
  corrtime: 1.0
antlever: [0.0, -0.05, 0.0]
"""


@pytest.mark.parametrize("elsewhere", [False, True])
def test_tuned_yaml_is_the_users_file_with_only_the_learned_keys_changed(tmp_path, elsewhere):
    from jaxnav.pipeline._tune import tuned_yaml_text

    src = tmp_path / "cfg.yaml"
    src.write_text(_SRC)
    for name in ("imu.csv", "imu.csv.tag", "gnss.pos"):
        (tmp_path / name).write_text("")
    cfg = nio.load_config(src)
    tuned = cfg.replace(
        imunoise=nio.ImuNoise(
            **{
                **{
                    k: getattr(cfg.imunoise, k)
                    for k in ("vrw", "gbstd", "abstd", "gsstd", "asstd", "corrtime")
                },
                "arw": (7.123456789, 8.0, 9.0),
            }
        ),
        imutimeoffset=-0.0312,
    )
    report = dict(objective="outage", window=dict(fixes=40), changed_keys=["imunoise.arw", "imutimeoffset"])
    out = (tmp_path / "sub" / "TUNED.yaml") if elsewhere else (tmp_path / "TUNED.yaml")
    out.parent.mkdir(exist_ok=True)
    text = tuned_yaml_text(src, tuned, report, out)
    out.write_text(text)
    for c in ("# my walk config: a comment the tuned file must keep", "# raw CSV", "# from the data sheet"):
        assert c in text
    assert "KF-GINS IMU text file" not in text
    back = nio.load_config(out)
    assert back.imunoise.arw == pytest.approx((7.12346, 8.0, 9.0), rel=1e-6)
    assert back.imutimeoffset == pytest.approx(-0.0312)
    assert str(back.outputpath) == str(cfg.outputpath) + "_tuned"
    for k in ("imupath", "imutag", "gnsspath", "antlever", "initpos"):
        assert getattr(back, k) == getattr(cfg, k), k
    assert back.imunoise.vrw == cfg.imunoise.vrw
    # every other line is the source's, word for word
    changed = ("arw:", "imutimeoffset:", "outputpath:") + (
        ("imupath:", "imutag:", "gnsspath:") if elsewhere else ()
    )
    keep = [ln for ln in _SRC.splitlines() if not ln.strip().startswith(changed)]
    assert [ln for ln in text.splitlines() if not ln.strip().startswith(changed)] == keep


def test_tune_help_prints_no_doubled_percent():
    from jaxnav.cli import build_parser

    parser = build_parser()
    sub = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    text = sub.choices["tune"].format_help()
    assert "%%" not in text and "--objective" in text and "timeoffset" in text
