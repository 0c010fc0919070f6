"""The IMU-GNSS time offset as a tuning parameter (issue 38, part 2): the observation it enters
(closed form) and its recovery on a simulated log with a known offset (slow: the INS filter end
to end)."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxnav import ins
from jaxnav import io as nio


def test_time_offset_observation_is_the_position_a_moment_earlier():
    """``h_tau(x) = h(x) - tau v``: for a state moving at ``v`` the fix at ``t`` sees the
    position of ``t - tau`` (the chart is NED metres); ``None`` is the plain observation."""
    ref = jnp.array([0.7, -1.8, 100.0])
    v = jnp.array([3.0, -4.0, 0.5])
    x = jnp.concatenate([ref + jnp.array([1e-6, 2e-6, 1.0]), v, jnp.array([1.0, 0, 0, 0]), jnp.zeros(12)])
    plain = ins.RtkObservation(lever_arm=jnp.zeros(3), ref=ref)
    tau = 0.04
    shifted = ins.RtkObservation(lever_arm=jnp.zeros(3), ref=ref, time_offset=jnp.asarray(tau))
    np.testing.assert_allclose(np.asarray(shifted(x)), np.asarray(plain(x) - tau * v), atol=1e-12)
    # against the chart of the position integrated back by tau (flat Earth over 0.2 m)
    rm, rn = ins.radii(ref[0])
    back = (
        x.at[0]
        .add(-tau * v[0] / (rm + x[2]))
        .at[1]
        .add(-tau * v[1] / ((rn + x[2]) * jnp.cos(x[0])))
        .at[2]
        .add(tau * v[2])
    )
    np.testing.assert_allclose(np.asarray(shifted(x)), np.asarray(plain(back)), atol=1e-6)


@pytest.mark.slow
def test_tune_recovers_a_known_time_offset_on_a_simulated_log(tmp_path):
    """RTK fixes (2 cm) tagged 40 ms late (the fix of true time t carries t + 0.04 s): `timeoffset`, the
    correction of the IMU times, comes out as +0.04 s within two standard errors (a 95% check;
    EKF, L-BFGS, standard error from the curvature at the optimum)."""
    from jaxnav import EKF
    from jaxnav.nav import tune_ins
    from jaxnav.pipeline import build_problem, imu_error_spec
    from jaxnav.pipeline._simulate import simulate_to_files

    simulate_to_files("uav", tmp_path, seed=3, duration=120.0)  # climbing to 28 m/s
    d0 = 0.04
    # RTK-grade fixes (2 cm) of the truth at the fix times, tagged d0 late
    g = nio.read_gnss_text(tmp_path / "gnss.txt")
    nav = nio.read_nav(tmp_path / "truth.nav")
    k = np.searchsorted(nav.t, g.t - 1e-6)
    assert np.allclose(nav.t[k], g.t, atol=1e-6)
    rng = np.random.default_rng(0)
    rm, rn = (np.asarray(v) for v in jax.vmap(ins.radii)(jnp.asarray(nav.lat_rad[k])))
    e = rng.normal(0, 0.02, (len(k), 3))
    nio.write_gnss_text(
        tmp_path / "gnss.txt",
        nio.GnssData(
            t=g.t + d0,
            lat_rad=nav.lat_rad[k] + e[:, 0] / (rm + nav.h[k]),
            lon_rad=nav.lon_rad[k] + e[:, 1] / ((rn + nav.h[k]) * np.cos(nav.lat_rad[k])),
            h=nav.h[k] - e[:, 2],
            std_ned=np.full((len(k), 3), 0.02),
        ),
    )
    # the simulated start is the truth: a tight attitude prior keeps a heading error from
    # standing in for the offset (on a turn the two look alike)
    cfg = nio.load_config(tmp_path / "config.yaml").replace(initattstd=(1.0, 1.0, 1.0))
    p = build_problem(cfg, filter_name="ekf")
    res = tune_ins(
        p.steps,
        p.x0,
        p.P0,
        p.si.antlever,
        imu_error_spec(p.si),
        p.fixes.std[0],
        ("timeoffset",),
        EKF(),
        use_step_rs=True,
        method="lbfgs",
        progress=False,
    )
    d = float(res.values["timeoffset"])
    se = float(res.se_log["timeoffset"])
    assert 0 < se < d0 / 4, (d, se)  # identified, and a few ms at most
    assert abs(d - d0) < 2 * se, (d, se)
    # the untuned offset fits worse: the loss fell
    assert float(res.stats_final["loss"]) < float(np.asarray(res.loss_history)[0])
