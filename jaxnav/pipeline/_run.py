"""Solve a :class:`NavProblem` and write its outputs: ``jaxnav run CONFIG.yaml``.

:func:`solve` runs the filter (or pure inertial navigation) and keeps what the outputs need;
:func:`run_config` is config -> problem -> solution -> files: ``navresult.nav``, and for an
aided run ``imuerror.txt`` and ``std.txt`` (KF-GINS layouts), ``summary.json`` and PNG plots, in
``outputpath``. Everything is computed before the first file is written, and a failed filter
writes nothing.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from .. import ins
from .. import io as nio
from ..filters import display_name
from ..ins import STATE, TANGENT
from ..nav import chi2_interval, nav_errors, nees, nis, rmse_after, run_navigation
from . import _plots
from ._problem import NavProblem, build_problem

__all__ = ["NavSolution", "RunReport", "solve", "nav_data", "run_config", "compare_truth"]


def nav_data(t, x, week: int = 0) -> nio.NavData:
    """A KF-GINS ``.nav`` table from states ``x (N, >=10)`` at SOW ``t (N,)``."""
    x = np.asarray(x)
    euler = np.asarray(jax.vmap(ins.euler_from_quat)(jnp.asarray(x[:, STATE.quat])))
    return nio.NavData(week=np.full(len(t), week, dtype=int), t=np.asarray(t, dtype=float),
                       lat_rad=x[:, 0].copy(), lon_rad=x[:, 1].copy(), h=x[:, 2].copy(),
                       vel_ned=x[:, STATE.vel].copy(), euler_rad=euler)


@dataclasses.dataclass(frozen=True, eq=False)
class NavSolution:
    """The solution at the IMU sample times.

    Attributes:
        t: ``(N,)`` times [s]. mean: ``(N, 22)`` states.
        sigma: ``(N, 21)`` standard deviations of the tangent (``None`` for pure INS).
        cov_nav: ``(N, 9, 9)`` covariance of the navigation states (``None`` for pure INS).
        nis: NIS of each applied fix ``(K,)``. fixes_used: ``K``.
    """

    t: np.ndarray
    mean: np.ndarray
    sigma: np.ndarray | None
    cov_nav: np.ndarray | None
    nis: np.ndarray
    fixes_used: int


def solve(problem: NavProblem, progress: bool | None = None) -> NavSolution:
    """Run the problem's filter over its steps (or integrate the IMU for pure INS).

    Raises:
        FloatingPointError: if the filter became unhealthy (naming the time) or pure INS gave
            non-finite values.
    """
    if not problem.aided:
        w = problem.window
        process = ins.InsProcess(corr_time=jnp.full(4, problem.si.corrtime))
        xs = np.asarray(ins.ins_propagate(process, problem.x0, jnp.asarray(w.dtheta),
                                          jnp.asarray(w.dvel), jnp.asarray(w.dt)))
        if not np.all(np.isfinite(xs)):
            raise FloatingPointError("pure INS produced non-finite values; check the IMU file units")
        return NavSolution(t=w.t, mean=xs, sigma=None, cov_nav=None, nis=np.zeros(0), fixes_used=0)
    steps = problem.steps
    res = run_navigation(problem.filt, problem.model, problem.x0, problem.P0, steps,
                         progress=progress)
    health = np.asarray(res.health)
    bad = np.nonzero(health != 0)[0]
    if len(bad) or res.mean.shape[0] < steps.t.shape[0]:
        k = int(bad[0]) if len(bad) else int(res.mean.shape[0])
        raise FloatingPointError(
            f"the {problem.filter_name} filter failed at t = "
            f"{float(steps.t[min(k, len(steps.t) - 1)]):.3f} s (non-finite values or a covariance "
            "that is not positive definite); no output written.")
    imu = np.asarray(res.is_imu)
    cov = np.asarray(res.cov)[imu]
    return NavSolution(t=np.asarray(res.t)[imu], mean=np.asarray(res.mean)[imu],
                       sigma=np.sqrt(np.diagonal(cov, axis1=1, axis2=2)),
                       cov_nav=cov[:, TANGENT.nav, TANGENT.nav],
                       nis=nis(res.innovation, res.innovation_cov, res.has_z),
                       fixes_used=int(np.sum(np.asarray(res.has_z))))


@dataclasses.dataclass(frozen=True, eq=False)
class TruthComparison:
    """Errors against a reference ``.nav``: ``err (N, 9)`` (NED position m, velocity m/s,
    rotation vector rad), ``rmse_after_30s`` and ``nees9_mean_after_30s``."""

    err: np.ndarray
    rmse_after_30s: dict
    nees9_mean_after_30s: float


def compare_truth(solution: NavSolution, truth_path: Path) -> TruthComparison:
    """Score the solution against a KF-GINS ``.nav`` truth with an epoch at every IMU time."""
    truth = nio.read_nav(truth_path)
    t_out = solution.t
    idx = np.searchsorted(truth.t, t_out - 1e-6)
    near = truth.t[np.minimum(idx, len(truth) - 1)]
    if np.any(idx >= len(truth)) or np.any(np.abs(near - t_out) > 1e-4):
        raise ValueError(f"{truth_path}: no truth epoch for every IMU sample time.")
    q = np.asarray(jax.vmap(ins.quat_from_euler)(jnp.asarray(truth.euler_rad[idx])))
    tn = np.column_stack([truth.lat_rad[idx], truth.lon_rad[idx], truth.h[idx],
                          truth.vel_ned[idx], q])
    err = nav_errors(solution.mean, tn)
    after = t_out >= t_out[0] + 30.0
    nees_v = nees(err, solution.cov_nav)
    return TruthComparison(err=err, rmse_after_30s=rmse_after(t_out, err, t_out[0] + 30.0),
                           nees9_mean_after_30s=float(np.mean(nees_v[after])))


@dataclasses.dataclass(frozen=True, eq=False)
class RunReport:
    """What :func:`run_config` did; :meth:`summary` is the content of ``summary.json``."""

    problem: NavProblem
    solution: NavSolution
    truth: TruthComparison | None
    output: Path

    def summary(self) -> dict:
        p, s = self.problem, self.solution
        cfg = p.config
        if not p.aided:
            return dict(mode="ins", samples=int(len(s.t)), start=float(p.si.starttime),
                        end=float(s.t[-1]), output=str(self.output / "navresult.nav"))
        n_upd = s.fixes_used
        sig = s.sigma[-1]
        D = TANGENT
        out = dict(filter=p.filter_name, initattstd_scale=p.att_scale, imu_samples=int(len(s.t)),
                   fixes_used=n_upd, fixes_in_outages=p.fixes.n_outage, start=float(p.si.starttime),
                   end=float(s.t[-1]), nis_mean=float(np.mean(s.nis)) if n_upd else None,
                   initial=dict(pos_deg_m=list(cfg.initpos), vel_mps=list(cfg.initvel),
                                att_deg=list(cfg.initatt), aligned=cfg.initalign),
                   nis_95=chi2_interval(3, n_upd) if n_upd else None,
                   final_std=dict(position_m=sig[D.pos].tolist(), velocity_mps=sig[D.vel].tolist(),
                                  attitude_deg=np.degrees(sig[D.att]).tolist()))
        if self.truth is not None:
            out["rmse_after_30s"] = self.truth.rmse_after_30s
            out["nees9_mean_after_30s"] = self.truth.nees9_mean_after_30s
        return out


def _write_outputs(report: RunReport, plots: bool) -> None:
    p, s, out = report.problem, report.solution, report.output
    out.mkdir(parents=True, exist_ok=True)
    nio.write_nav(out / "navresult.nav", nav_data(s.t, s.mean))
    if not p.aided:
        return
    S, D = STATE, TANGENT
    m, sig = s.mean, s.sigma
    nio.write_imu_error(out / "imuerror.txt", nio.ImuErrorData(
        t=s.t, gyr_bias=m[:, S.gyro_bias], acc_bias=m[:, S.accel_bias],
        gyr_scale=m[:, S.gyro_scale], acc_scale=m[:, S.accel_scale]))
    nio.write_state_std(out / "std.txt", nio.StateStdData(
        t=s.t, pos=sig[:, D.pos], vel=sig[:, D.vel], att=sig[:, D.att], gyr_bias=sig[:, D.gyro_bias],
        acc_bias=sig[:, D.accel_bias], gyr_scale=sig[:, D.gyro_scale],
        acc_scale=sig[:, D.accel_scale]))
    if plots:
        ref = jnp.asarray(p.init.pos)
        chart = jax.vmap(ins.RtkObservation(lever_arm=jnp.zeros(3), ref=ref).chart)
        ne = np.asarray(chart(jnp.asarray(m[:, S.pos])))
        fx = np.asarray(chart(jnp.asarray(p.fixes.pos))) if len(p.fixes) else np.zeros((0, 3))
        name = display_name(p.filter_name)
        err = None if report.truth is None else report.truth.err
        _plots.plot_trajectory(out / "trajectory.png", ne[:, 0], ne[:, 1], fx[:, 0], fx[:, 1],
                               title=f"{name} solution")
        _plots.plot_errors(out / "errors.png", s.t - s.t[0], err, sig[:, D.nav],
                           title=f"{name}: errors and 3-sigma" if err is not None
                           else f"{name}: 3-sigma envelopes (no truth)")
    nio.atomic_write(out / "summary.json", json.dumps(report.summary(), indent=2) + "\n")


def run_config(cfg: nio.NavConfig, *, filter_name: str | None = None, gnss: bool = True,
               truth_path: Path | None = None, plots: bool = True,
               progress: bool | None = None) -> RunReport:
    """Config -> problem -> solution -> files (module docstring). ``filter_name`` overrides
    the config's filter; ``gnss=False`` (or a config without ``gnsspath``) gives pure inertial
    navigation; ``truth_path`` adds the errors, RMSE and NEES against a reference ``.nav``."""
    problem = build_problem(cfg, filter_name=filter_name, gnss=gnss)
    solution = solve(problem, progress=progress)
    truth = compare_truth(solution, truth_path) if truth_path is not None and problem.aided else None
    report = RunReport(problem=problem, solution=solution, truth=truth,
                       output=Path(problem.si.outputpath))
    _write_outputs(report, plots)
    return report
