"""``jaxnav run CONFIG.yaml`` with GNSS: RTK/MIMU integration from KF-GINS files."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from . import _plots
from . import io as nio
from ._app_files import initial_state, load_imu_window, nav_data
from .ins import ImuErrorSpec, RtkObservation
from .nav import (
    build_steps,
    chi2_interval,
    initial_cov,
    ins_model,
    limit_attitude_spread,
    make_filter,
    nav_errors,
    nees,
    nis,
    rmse_after,
    run_navigation,
)


def spec_from_config(si: nio.NavConfigSI) -> ImuErrorSpec:
    """The process noise of a config (``imunoise``, SI)."""
    return ImuErrorSpec(arw=si.arw, vrw=si.vrw, gb_std=si.gbstd, ab_std=si.abstd, gs_std=si.gsstd,
                        as_std=si.asstd, corr_time=si.corrtime)


def load_fixes(si: nio.NavConfigSI):
    """GNSS fixes the filter uses: file std (or ``gnssstd``), outages removed (and for RTKLIB
    ``.pos`` the decimation and quality selection of :mod:`jaxnav._app_data`).

    Returns ``(t, pos (M, 3), std (M, 3), n_outage)``.
    """
    from ._app_data import read_gnss

    ep = read_gnss(si)
    gnss = ep.gnss
    pos = np.column_stack([gnss.lat_rad, gnss.lon_rad, gnss.h])
    std = gnss.std_ned if si.gnssstd is None else np.tile(si.gnssstd, (len(gnss), 1))
    keep = ep.used
    if np.any(~(std[keep] > 0)):
        raise ValueError(f"{si.gnsspath}: every GNSS standard deviation must be > 0 "
                         "(or set gnssstd in the config).")
    return gnss.t[keep], pos[keep], std[keep], int(ep.in_outage.sum())


def run_integrated(cfg: nio.NavConfig, truth_path: Path | None = None, plots: bool = True) -> dict:
    """Integrate the config's IMU and GNSS files with ``cfg.filter``; write ``navresult.nav``,
    ``imuerror.txt`` (KF-GINS IMU-error layout), ``std.txt`` (KF-GINS STD layout),
    ``summary.json`` and PNG plots into ``outputpath``. Everything is computed first; nothing
    is written if the filter fails (non-finite values or a lost factorisation). With
    ``initalign`` the initial state is computed from the data first
    (:func:`jaxnav._app_data.resolve_config`) and recorded in ``summary.json``."""
    from ._app_data import resolve_config

    cfg = resolve_config(cfg)
    si = cfg.si()
    t, dth, dv, dt = load_imu_window(si)
    t_fix, pos_fix, std_fix, n_out = load_fixes(si)
    ref = si.initpos
    steps = build_steps(t, dth, dv, dt, t_fix, pos_fix, std_fix, ref=ref)
    model = ins_model(spec_from_config(si), si.antlever, ref)
    x0 = initial_state(si)
    P0 = initial_cov(si.initposstd, si.initvelstd, si.initattstd, si.initbgstd, si.initbastd,
                     si.initsgstd, si.initsastd)
    filt = make_filter(cfg.filter)
    P0, att_scale = limit_attitude_spread(filt, P0)
    if att_scale < 1.0:
        print(f"jaxnav run: initattstd scaled by {att_scale:.3f} for the {cfg.filter} filter so its "
              "sigma points stay within 162 deg of the initial attitude (the rotation-vector chart "
              "wraps at 180 deg)", file=sys.stderr)
    res = run_navigation(filt, model, x0, P0, steps)
    health = np.asarray(res.health)
    bad = np.nonzero(health != 0)[0]
    if len(bad) or res.mean.shape[0] < steps.t.shape[0]:
        k = int(bad[0]) if len(bad) else int(res.mean.shape[0])
        raise FloatingPointError(
            f"the {cfg.filter} filter failed at t = {float(steps.t[min(k, len(steps.t) - 1)]):.3f} s "
            "(non-finite values or a covariance that is not positive definite); no output written.")
    imu = np.asarray(res.is_imu)
    mean, cov = np.asarray(res.mean)[imu], np.asarray(res.cov)[imu]
    t_out = np.asarray(res.t)[imu]
    sig = np.sqrt(np.diagonal(cov, axis1=1, axis2=2))
    nis_v = nis(res.innovation, res.innovation_cov, res.has_z)
    n_upd = int(np.sum(np.asarray(res.has_z)))
    summary = dict(filter=cfg.filter, initattstd_scale=att_scale, imu_samples=int(imu.sum()),
                   fixes_used=n_upd,
                   fixes_in_outages=n_out, start=float(si.starttime), end=float(t_out[-1]),
                   nis_mean=float(np.mean(nis_v)) if n_upd else None,
                   initial=dict(pos_deg_m=list(cfg.initpos), vel_mps=list(cfg.initvel),
                                att_deg=list(cfg.initatt), aligned=cfg.initalign),
                   nis_95=chi2_interval(3, n_upd) if n_upd else None,
                   final_std=dict(position_m=sig[-1, 0:3].tolist(), velocity_mps=sig[-1, 3:6].tolist(),
                                  attitude_deg=np.degrees(sig[-1, 6:9]).tolist()))
    err = None
    if truth_path is not None:
        truth = nio.read_nav(truth_path)
        idx = np.searchsorted(truth.t, t_out - 1e-6)
        near = truth.t[np.minimum(idx, len(truth) - 1)]
        if np.any(idx >= len(truth)) or np.any(np.abs(near - t_out) > 1e-4):
            raise ValueError(f"{truth_path}: no truth epoch for every IMU sample time.")
        from .ins import quat_from_euler

        q = np.asarray(jax.vmap(quat_from_euler)(jnp.asarray(truth.euler_rad[idx])))
        tn = np.column_stack([truth.lat_rad[idx], truth.lon_rad[idx], truth.h[idx],
                              truth.vel_ned[idx], q])
        err = nav_errors(mean, tn)
        nees_v = nees(err, cov[:, :9, :9])
        after = t_out >= t_out[0] + 30.0
        summary["rmse_after_30s"] = rmse_after(t_out, err, t_out[0] + 30.0)
        summary["nees9_mean_after_30s"] = float(np.mean(nees_v[after]))
    out = Path(si.outputpath)
    out.mkdir(parents=True, exist_ok=True)
    nio.write_nav(out / "navresult.nav", nav_data(t_out, mean))
    nio.write_imu_error(out / "imuerror.txt", nio.ImuErrorData(
        t=t_out, gyr_bias=mean[:, 10:13], acc_bias=mean[:, 13:16], gyr_scale=mean[:, 16:19],
        acc_scale=mean[:, 19:22]))
    nio.write_state_std(out / "std.txt", nio.StateStdData(
        t=t_out, pos=sig[:, 0:3], vel=sig[:, 3:6], att=sig[:, 6:9], gyr_bias=sig[:, 9:12],
        acc_bias=sig[:, 12:15], gyr_scale=sig[:, 15:18], acc_scale=sig[:, 18:21]))
    if plots:
        obs = RtkObservation(lever_arm=jnp.zeros(3), ref=jnp.asarray(ref))
        ne = np.asarray(jax.vmap(obs.chart)(jnp.asarray(mean[:, :3])))
        fx = np.asarray(jax.vmap(obs.chart)(jnp.asarray(pos_fix))) if len(pos_fix) else np.zeros((0, 3))
        _plots.plot_trajectory(out / "trajectory.png", ne[:, 0], ne[:, 1], fx[:, 0], fx[:, 1],
                               title=f"{cfg.filter.upper()} solution")
        _plots.plot_errors(out / "errors.png", t_out - t_out[0], err, sig[:, :9],
                           title=f"{cfg.filter.upper()}: errors and 3-sigma" if err is not None
                           else f"{cfg.filter.upper()}: 3-sigma envelopes (no truth)")
    nio.atomic_write(out / "summary.json", json.dumps(summary, indent=2) + "\n")
    summary["output"] = str(out)
    return summary
