"""Simulated studies of the paper: one scenario, several filters, the same data, P0, Q and R.

``run_study`` simulates a scenario (jaxnav.ins), builds the filter steps, runs each filter and
scores it against the truth (:class:`StudyRun` per filter). The paper's tables are reproduced
in :mod:`jaxnav.nav._reproduce`. All of it is simulation and labelled so.
"""

from __future__ import annotations

import dataclasses
import os

import equinox as eqx
import jax.numpy as jnp
import jax.random as jr
import numpy as np
from jaxtyping import Array

from .. import ins
from ..filters import FILTER_NAMES
from ..ins._space import _origin_shift
from ._metrics import chi2_interval, nav_errors, rmse_after
from ._metrics import nees as nees_of
from ._problem import (
    build_steps,
    ins_model,
    limit_attitude_spread,
    make_filter,
    run_navigation,
)

__all__ = [
    "StudySetup",
    "StudyProblem",
    "study_problem",
    "run_study",
    "StudyRun",
    "SCENARIO_DEFAULTS",
    "SWEEP_KEYS",
    "study_params",
    "with_params",
    "scaled_spec",
    "study_trajectory",
]

#: Per built-in scenario: the sensor preset and the duration [s] of a Monte-Carlo study.
SCENARIO_DEFAULTS = {
    "circle": ("adis16405", 400.0),
    "uav": ("adis16405-calibrated", 700.0),
    "static": ("adis16405-calibrated", 300.0),
}

from .._units import DEG  # noqa: E402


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
    # become overconfident (tests/test_nav.py; docs/results/reproductions.md).
    q_includes_turn_on: bool = True
    # Multipliers of the preset (the simulated sensor and the filter's Q and P0 together): the
    # white noise (ARW, VRW) and every bias and scale-factor sigma (in-run and turn-on); and of
    # rtk_std (the simulated fix noise and the filter's R). Sweepable (SWEEP_KEYS).
    imu_noise_scale: float = 1.0
    imu_bias_scale: float = 1.0
    rtk_scale: float = 1.0
    # How a motion-definition file (``scenario``) is read: ``jaxnav`` or ``gnss-ins-sim``
    # (the config key ``motionsemantics``; docs/guide/motion-files.md). Under ``gnss-ins-sim``
    # the trajectory is generated at ``imu_rate``.
    motion_semantics: str = "jaxnav"


def study_trajectory(setup: StudySetup) -> ins.AbstractTrajectory:
    """The trajectory of ``setup``: a built-in scenario, or a trajectory file read with
    ``setup.motion_semantics`` (cached per file version by :func:`jaxnav.ins.load_trajectory`)."""
    if setup.motion_semantics not in ins.MOTION_SEMANTICS:
        raise ValueError(
            f"StudySetup.motion_semantics = {setup.motion_semantics!r}: expected one of "
            f"{', '.join(ins.MOTION_SEMANTICS)}."
        )
    if setup.scenario in ins.SCENARIOS:
        if setup.motion_semantics != "jaxnav":
            raise ValueError(
                f"motion semantics {setup.motion_semantics!r} apply to motion-definition files; "
                f"{setup.scenario!r} is a built-in scenario."
            )
        return ins.scenario(setup.scenario)
    if not os.path.isfile(setup.scenario):
        return ins.scenario(setup.scenario)  # its error: unknown scenario or missing file
    return ins.load_trajectory(setup.scenario, semantics=setup.motion_semantics, imu_rate=setup.imu_rate)


#: The numbers of a :class:`StudySetup` that a sweep varies inside one compiled program
#: (:func:`jaxnav.nav.run_sweep`): the three initial attitude errors (``att_error_deg``), the
#: initial sigmas, the IMU-grade and RTK multipliers, and the lever-arm components [m].
SWEEP_KEYS = (
    "roll_error_deg",
    "pitch_error_deg",
    "yaw_error_deg",
    "att_std_deg",
    "pos_std",
    "vel_std",
    "imu_noise_scale",
    "imu_bias_scale",
    "rtk_scale",
    "lever_x",
    "lever_y",
    "lever_z",
)


def study_params(setup: StudySetup) -> dict[str, float]:
    """The sweepable numbers of ``setup`` by :data:`SWEEP_KEYS` name."""
    r, p, y = setup.att_error_deg
    lx, ly, lz = setup.lever_arm
    return dict(
        roll_error_deg=r,
        pitch_error_deg=p,
        yaw_error_deg=y,
        att_std_deg=setup.att_std_deg,
        pos_std=setup.pos_std,
        vel_std=setup.vel_std,
        imu_noise_scale=setup.imu_noise_scale,
        imu_bias_scale=setup.imu_bias_scale,
        rtk_scale=setup.rtk_scale,
        lever_x=lx,
        lever_y=ly,
        lever_z=lz,
    )


def with_params(setup: StudySetup, **values) -> StudySetup:
    """``setup`` with some :data:`SWEEP_KEYS` numbers replaced (e.g. ``yaw_error_deg=30``)."""
    bad = sorted(set(values) - set(SWEEP_KEYS))
    if bad:
        raise ValueError(
            f"unknown sweep parameter {bad[0]!r}: expected one of {', '.join(SWEEP_KEYS)} "
            "(the scenario, preset, rates and duration change the program's shapes: "
            "run separate studies for those)."
        )
    p = study_params(setup) | {k: float(v) for k, v in values.items()}
    for k in ("att_std_deg", "pos_std", "vel_std", "imu_noise_scale", "imu_bias_scale", "rtk_scale"):
        if not p[k] > 0:
            raise ValueError(f"study parameter {k} must be > 0; got {p[k]:g}.")
    return dataclasses.replace(
        setup,
        att_error_deg=(p["roll_error_deg"], p["pitch_error_deg"], p["yaw_error_deg"]),
        att_std_deg=p["att_std_deg"],
        pos_std=p["pos_std"],
        vel_std=p["vel_std"],
        imu_noise_scale=p["imu_noise_scale"],
        imu_bias_scale=p["imu_bias_scale"],
        rtk_scale=p["rtk_scale"],
        lever_arm=(p["lever_x"], p["lever_y"], p["lever_z"]),
    )


def setup_structure(setup: StudySetup) -> StudySetup:
    """``setup`` with its sweepable numbers at the defaults: what a compiled study depends on."""
    return with_params(setup, **study_params(StudySetup()))


def scaled_spec(spec: ins.ImuErrorSpec, noise_scale, bias_scale) -> ins.ImuErrorSpec:
    """``spec`` with the white noise times ``noise_scale`` and every bias and scale-factor sigma
    (Gauss-Markov and turn-on) times ``bias_scale`` (traceable)."""
    spec = eqx.tree_at(lambda s: (s.arw, s.vrw), spec, (spec.arw * noise_scale, spec.vrw * noise_scale))
    get = lambda s: (
        s.gb_std,
        s.ab_std,
        s.gs_std,
        s.as_std,
        s.gb_turn_on,
        s.ab_turn_on,  # noqa: E731
        s.gs_turn_on,
        s.as_turn_on,
    )
    return eqx.tree_at(get, spec, tuple(v * bias_scale for v in get(spec)))


class PointArrays(eqx.Module):
    """A study's numeric inputs at one parameter point (traceable: :func:`point_arrays`)."""

    spec: ins.ImuErrorSpec  # the simulated sensor
    model: object  # jaxnav.Model of the filter
    x0: Array
    P0: Array
    lever_arm: Array
    rtk_std: Array


def point_arrays(setup: StudySetup, params: dict, truth: ins.TruthData, k0: int, origin=None) -> PointArrays:
    """The sensor, filter model, ``x0`` and ``P0`` of ``setup``'s structure at the parameter
    values ``params`` (:data:`SWEEP_KEYS`; numbers or traced scalars). ``origin``: the model's
    position origin (``jaxnav.ins.ins_model``; ``None``: absolute), ``x0`` then in its offset
    form."""
    base = ins.imu_preset(setup.preset)
    spec = scaled_spec(base, params["imu_noise_scale"], params["imu_bias_scale"])
    spread = spec.total_std()  # (b_g, b_a, s_g, s_a) x 3
    q_spec = spec
    if setup.q_includes_turn_on:
        q_spec = eqx.tree_at(lambda s: (s.gb_std, s.ab_std, s.gs_std, s.as_std), spec, tuple(spread))
    lever = jnp.stack([jnp.asarray(params[k], dtype=float) for k in ("lever_x", "lever_y", "lever_z")])
    rtk_std = jnp.asarray(setup.rtk_std, dtype=float) * params["rtk_scale"]
    model = ins_model(q_spec, lever, truth.pos[k0], R=rtk_std, origin=origin)
    err_att = (
        jnp.stack(
            [
                jnp.asarray(params[k], dtype=float)
                for k in ("roll_error_deg", "pitch_error_deg", "yaw_error_deg")
            ]
        )
        * DEG
    )
    q0 = ins.quat_from_euler(truth.euler[k0] + err_att)
    pos0 = truth.pos[k0]
    if model.space.origin is not None:
        pos0 = jnp.asarray(pos0, dtype=float) - _origin_shift(model.space.origin)
    x0 = jnp.concatenate([pos0, truth.vel[k0], q0, jnp.zeros(12)])
    P0 = ins.initial_cov(params["pos_std"], params["vel_std"], params["att_std_deg"] * DEG, *spread)
    return PointArrays(spec=spec, model=model, x0=x0, P0=P0, lever_arm=lever, rtk_std=rtk_std)


class StudyProblem(eqx.Module):
    """What every run of a :class:`StudySetup` shares: the truth, the filter model, the initial
    state and covariance, the lever arm and fix sigmas (the random parts, IMU errors and fix
    noise, come from the seed)."""

    spec: ins.ImuErrorSpec  # the simulated sensor
    truth: ins.TruthData
    k0: int = eqx.field(static=True)  # truth sample where the filter starts
    model: object  # jaxnav.Model of the filter
    x0: Array
    P0: Array
    lever_arm: Array
    rtk_std: Array


def study_truth(setup: StudySetup, truth=None) -> tuple[ins.TruthData, int]:
    """The simulated truth of ``setup`` and the sample ``k0`` where the filter starts."""
    traj = study_trajectory(setup)
    if truth is None:
        duration = setup.duration if setup.duration is not None else traj.duration
        if setup.scenario not in ins.SCENARIOS and duration > traj.duration + 1e-9:
            raise ValueError(
                f"StudySetup.duration = {duration:g} s is longer than the trajectory "
                f"file {setup.scenario} ({traj.duration:g} s)."
            )
        truth = ins.simulate_truth(traj, setup.imu_rate, duration=duration)
    k0 = int(round(setup.start * setup.imu_rate))
    if not 0 <= k0 < truth.t.shape[0] - 1:
        raise ValueError(
            f"StudySetup.start = {setup.start} s is outside the simulated {float(truth.t[-1]):g} s."
        )
    return truth, k0


def study_problem(setup: StudySetup, truth=None) -> StudyProblem:
    """The shared part of a study (:func:`run_study`, :func:`jaxnav.nav.run_mc`)."""
    truth, k0 = study_truth(setup, truth)
    a = point_arrays(setup, study_params(setup), truth, k0)
    return StudyProblem(
        spec=a.spec,
        truth=truth,
        k0=k0,
        model=a.model,
        x0=a.x0,
        P0=a.P0,
        lever_arm=a.lever_arm,
        rtk_std=a.rtk_std,
    )


@dataclasses.dataclass(frozen=True, eq=False)
class StudyRun:
    """One filter's run of :func:`run_study`.

    Attributes:
        healthy: the filter stayed healthy over the whole run (else the rest is ``None``).
        rmse: RMSE after the burn-in (:func:`jaxnav.nav.rmse_after`: position m, velocity m/s,
            attitude deg, yaw deg).
        nees9: time-average NEES of the 9 navigation states after the burn-in; nees9_95: the
            95% interval of one chi-square(9) value.
        t: ``(N,)`` seconds since the start. err: ``(N, 9)`` errors (tangent layout).
        sigma: ``(N, 9)`` the filter's standard deviations.
    """

    healthy: bool
    rmse: dict | None = None
    nees9: float | None = None
    nees9_95: tuple | None = None
    t: np.ndarray | None = None
    err: np.ndarray | None = None
    sigma: np.ndarray | None = None

    def mean_abs(self, burn_in: float) -> dict:
        """Time-averaged error norms after ``burn_in`` s (the paper's Table 1 metric)."""
        e = self.err[self.t >= burn_in]
        n = lambda x: float(np.mean(np.linalg.norm(x, axis=1)))  # noqa: E731
        D = ins.TANGENT
        return dict(
            position_m=n(e[:, D.pos]),
            velocity_mps=n(e[:, D.vel]),
            attitude_deg=float(np.degrees(n(e[:, D.att]))),
        )


def run_study(
    setup: StudySetup, filters=FILTER_NAMES, seed: int = 0, truth=None, progress: bool = False
) -> dict[str, StudyRun]:
    """Simulate ``setup`` with ``seed`` and run each filter on the same data; returns a
    :class:`StudyRun` per filter name.

    One run at a time (full covariances kept); :func:`jaxnav.nav.run_mc` is the batched
    engine for many seeds (the same data for the same seed)."""
    prob = study_problem(setup, truth)
    truth, k0, model, x0, P0 = prob.truth, prob.k0, prob.model, prob.x0, prob.P0
    traj = study_trajectory(setup)
    ds = ins.simulate_dataset(
        jr.key(seed),
        traj,
        prob.spec,
        imu_rate=setup.imu_rate,
        gnss_rate=setup.gnss_rate,
        lever_arm=prob.lever_arm,
        rtk_std=prob.rtk_std,
        truth=truth,
    )
    t = np.asarray(truth.t)
    dt = np.diff(t)
    sl = slice(k0, None)
    keep_fix = (np.asarray(ds.rtk.t) > t[k0] + 1e-9) & traj.gnss_visible(np.asarray(ds.rtk.t))
    steps = build_steps(
        t[1:][sl],
        np.asarray(ds.imu.dtheta)[sl],
        np.asarray(ds.imu.dvel)[sl],
        dt[sl],
        np.asarray(ds.rtk.t)[keep_fix],
        np.asarray(ds.rtk.pos)[keep_fix],
        np.asarray(ds.rtk.std)[keep_fix],
        ref=np.asarray(truth.pos[k0]),
    )
    truth_nav = np.concatenate(
        [np.asarray(truth.pos), np.asarray(truth.vel), np.asarray(truth.quat)], axis=1
    )[k0 + 1 :]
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
            out[name] = StudyRun(healthy=False)
            continue
        err = nav_errors(mean, truth_nav)
        after = tt >= setup.burn_in
        nav = ins.TANGENT.nav
        nees = nees_of(err[after], cov[after][:, nav, nav])
        out[name] = StudyRun(
            healthy=True,
            rmse=rmse_after(tt, err, setup.burn_in),
            nees9=float(np.mean(nees)),
            nees9_95=chi2_interval(9, 1),
            t=tt,
            err=err,
            sigma=np.sqrt(np.diagonal(cov, axis1=1, axis2=2))[:, ins.TANGENT.nav],
        )
    return out
