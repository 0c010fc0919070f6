"""Simulated studies of the paper: one scenario, several filters, the same data, P0, Q and R.

``run_study`` simulates a scenario (jaxnav.ins), builds the filter steps, runs each filter and
scores it against the truth; ``reproduce_table1`` repeats it over seeds (Sec. 4 / Table 1) and
``reproduce_flight`` runs the SHU/LHU segments of the simulated UAV flight (Sec. 5 / Tables 4-7).
All of it is simulation and labelled so: the paper's flight data are not available.
"""

from __future__ import annotations

import dataclasses

import equinox as eqx
import jax.numpy as jnp
import jax.random as jr
import numpy as np
from jaxtyping import Array

from .. import ins
from ._metrics import chi2_interval, nav_errors, rmse_after
from ._metrics import nees as nees_of
from ._problem import (
    build_steps,
    initial_cov,
    ins_model,
    limit_attitude_spread,
    make_filter,
    run_navigation,
)

__all__ = ["StudySetup", "StudyProblem", "study_problem", "run_study", "PAPER_TABLE1",
           "PAPER_TABLES_FLIGHT", "FLIGHT_CASES", "reproduce_flight"]

from .._units import DEG  # noqa: E402

# Wang, Lv & Wu (2016) Table 1 (inclined circle, simulation): RMSE position m, velocity m/s,
# attitude deg.
PAPER_TABLE1 = {
    "ekf": (0.0852, 0.0514, 3.6017), "ckf": (0.1035, 0.0537, 2.2424),
    "ukf": (0.1036, 0.0537, 2.2441), "ackf": (0.0753, 0.0274, 1.8218),
    "aukf": (0.0757, 0.0277, 1.8065),
}
# Tables 6 and 7 (real flight; Table 4/5 repeat the CKF columns): roll, pitch, yaw deg,
# position m, velocity m/s, RMSE after 30 s.
PAPER_TABLES_FLIGHT = {
    "shu": {"ekf": (0.6340, 1.0564, 1.5488, 0.6520, 0.4296),
            "ckf": (1.0490, 2.0328, 3.8618, 0.2996, 0.3519),
            "ukf": (1.0490, 2.0325, 3.8623, 0.2988, 0.3520),
            "aukf": (0.6014, 0.9596, 1.3037, 0.2074, 0.2556),
            "ackf": (0.6021, 0.9959, 1.3415, 0.2102, 0.2579)},
    "lhu": {"ekf": (0.7941, 1.1255, 1.4961, 0.6816, 0.4720),
            "ckf": (1.1563, 1.9625, 3.6820, 0.3072, 0.3629),
            "ukf": (1.1565, 1.9622, 3.6829, 0.3073, 0.3630),
            "aukf": (0.7304, 1.0109, 1.3564, 0.2192, 0.2758),
            "ackf": (0.7236, 1.0505, 1.3889, 0.2217, 0.2780)},
}
# Table 3: start time in the flight [s] and initial attitude errors (yaw, pitch, roll) [deg].
FLIGHT_CASES = {"shu": (374.0, (2.3185, 1.0559, 1.2606)), "lhu": (304.0, (33.2472, 2.9161, -2.4738))}


@dataclasses.dataclass(frozen=True)
class StudySetup:
    """A simulated study: scenario, sensor preset, rates, initial errors and uncertainties.

    Defaults are the paper's Sec. 4: inclined circle, 400 s, 50 Hz IMU, 1 Hz RTK with
    0.05/0.05/0.10 m, P0 with 1.0 m, 0.5 m/s and 15 deg (and the preset's bias/scale-factor
    spread), ``Q`` from the preset and ``R`` from the RTK noise, identical for every filter.
    """

    scenario: str = "circle"
    preset: str = "adis16405"
    duration: float | None = None
    start: float = 0.0  # seconds into the trajectory where the filter starts
    imu_rate: float = 50.0
    gnss_rate: float = 1.0
    lever_arm: tuple = (0.2, -0.1, -0.5)
    rtk_std: tuple = (0.05, 0.05, 0.10)
    pos_std: float = 1.0
    vel_std: float = 0.5
    att_std_deg: float = 15.0
    att_error_deg: tuple = (0.0, 0.0, 0.0)  # initial (roll, pitch, yaw) error [deg]
    burn_in: float = 30.0  # RMSE from this many seconds after the start
    # Filter's Gauss-Markov sigma for the biases: including the turn-on constant (True, the
    # default), or the in-run instability only (False, KF-GINS style). The simulation always
    # draws the turn-on constant once per run; with False the filter's bias model (mean decaying
    # with T, tight in-run sigma) is mis-specified for large turn-on biases and the filters
    # become overconfident (NEES 40-600 on the Sec. 4 circle, measured).
    q_includes_turn_on: bool = True


class StudyProblem(eqx.Module):
    """What every run of a :class:`StudySetup` shares: the truth, the filter model, the initial
    state and covariance (the random parts, IMU errors and fix noise, come from the seed)."""

    spec: ins.ImuErrorSpec  # the simulated sensor
    truth: ins.TruthData
    k0: int = eqx.field(static=True)  # truth sample where the filter starts
    model: object  # jaxnav.Model of the filter
    x0: Array
    P0: Array


def study_problem(setup: StudySetup, truth=None) -> StudyProblem:
    """The shared part of a study (:func:`run_study`, :func:`jaxnav.nav.run_mc`)."""
    traj = ins.scenario(setup.scenario)
    spec = ins.imu_preset(setup.preset)
    if truth is None:
        duration = setup.duration if setup.duration is not None else traj.duration
        truth = ins.simulate_truth(traj, setup.imu_rate, duration=duration)
    k0 = int(round(setup.start * setup.imu_rate))
    if not 0 <= k0 < truth.t.shape[0] - 1:
        raise ValueError(f"StudySetup.start = {setup.start} s is outside the simulated "
                         f"{float(truth.t[-1]):g} s.")
    spread = spec.total_std()  # (b_g, b_a, s_g, s_a) x 3
    q_spec = spec
    if setup.q_includes_turn_on:
        q_spec = eqx.tree_at(lambda s: (s.gb_std, s.ab_std, s.gs_std, s.as_std), spec, tuple(spread))
    model = ins_model(q_spec, setup.lever_arm, truth.pos[k0], R=setup.rtk_std)
    err_att = jnp.asarray(setup.att_error_deg) * DEG
    q0 = ins.quat_from_euler(truth.euler[k0] + err_att)
    x0 = jnp.concatenate([truth.pos[k0], truth.vel[k0], q0, jnp.zeros(12)])
    P0 = initial_cov(setup.pos_std, setup.vel_std, setup.att_std_deg * DEG, *spread)
    return StudyProblem(spec=spec, truth=truth, k0=k0, model=model, x0=x0, P0=P0)


def run_study(setup: StudySetup, filters=("ekf", "ckf", "ukf", "ackf", "aukf"), seed: int = 0,
              truth=None, progress: bool = False) -> dict:
    """Simulate ``setup`` with ``seed`` and run each filter on the same data; returns, per filter,
    the RMSE after the burn-in (position m, velocity m/s, attitude deg, yaw deg), the average
    NEES of the 9 navigation states with its 95% interval, the health, and the error series.

    One run at a time (full covariances kept); :func:`jaxnav.nav.run_mc` is the batched
    engine for many seeds (the same data for the same seed)."""
    prob = study_problem(setup, truth)
    truth, k0, model, x0, P0 = prob.truth, prob.k0, prob.model, prob.x0, prob.P0
    traj = ins.scenario(setup.scenario)
    ds = ins.simulate_dataset(jr.key(seed), traj, prob.spec, imu_rate=setup.imu_rate,
                              gnss_rate=setup.gnss_rate, lever_arm=setup.lever_arm,
                              rtk_std=setup.rtk_std, truth=truth)
    t = np.asarray(truth.t)
    dt = np.diff(t)
    sl = slice(k0, None)
    keep_fix = np.asarray(ds.rtk.t) > t[k0] + 1e-9
    steps = build_steps(t[1:][sl], np.asarray(ds.imu.dtheta)[sl], np.asarray(ds.imu.dvel)[sl], dt[sl],
                        np.asarray(ds.rtk.t)[keep_fix], np.asarray(ds.rtk.pos)[keep_fix],
                        np.asarray(ds.rtk.std)[keep_fix], ref=np.asarray(truth.pos[k0]))
    truth_nav = np.concatenate([np.asarray(truth.pos), np.asarray(truth.vel),
                                np.asarray(truth.quat)], axis=1)[k0 + 1:]
    out = {}
    for name in filters:
        filt = make_filter(name)
        P0_f, _ = limit_attitude_spread(filt, P0)  # sigma points inside the attitude chart
        res = run_navigation(filt, model, x0, P0_f, steps, progress=progress)
        imu = np.asarray(res.is_imu)
        mean, cov = np.asarray(res.mean)[imu], np.asarray(res.cov)[imu]
        healthy = bool(np.all(np.asarray(res.health) == 0)) and mean.shape[0] == truth_nav.shape[0]
        tt = np.asarray(res.t)[imu] - t[k0]
        if not healthy:
            out[name] = dict(healthy=False)
            continue
        err = nav_errors(mean, truth_nav)
        after = tt >= setup.burn_in
        nees = nees_of(err[after], cov[after][:, :9, :9])
        out[name] = dict(healthy=True, rmse=rmse_after(tt, err, setup.burn_in),
                         nees9=float(np.mean(nees)), nees9_95=chi2_interval(9, 1),
                         t=tt, err=err, sigma=np.sqrt(np.diagonal(cov, axis1=1, axis2=2))[:, :9])
    return out


def reproduce_flight(case: str = "lhu", filters=("ekf", "ckf", "ukf", "ackf", "aukf"), seed: int = 0,
                     progress=False, duration: float | None = None) -> dict:
    """Sec. 5 / Tables 4-7 on the SIMULATED UAV flight: the filter starts at the case's time
    (SHU 374 s, LHU 304 s) with Table 3's initial attitude errors and runs to the end (700 s),
    or for ``duration`` seconds."""
    if case not in FLIGHT_CASES:
        raise ValueError(f"unknown flight case {case!r}; expected 'shu' or 'lhu'.")
    start, (yaw, pitch, roll) = FLIGHT_CASES[case]
    setup = StudySetup(scenario="uav", preset="adis16405-calibrated", start=start,
                       duration=None if duration is None else start + duration,
                       att_error_deg=(roll, pitch, yaw), att_std_deg=max(15.0, abs(yaw)))
    res = run_study(setup, filters, seed=seed, progress=progress)
    return dict(case=case, setup=dataclasses.asdict(setup), results=res,
                paper=PAPER_TABLES_FLIGHT[case])
