"""A config's IMU and GNSS data in any supported format, the fixes it feeds to the filter and
those it holds back, and the initial alignment (``initalign``).

Formats (:class:`jaxnav.io.NavConfig`): ``imuformat: kfgins`` (KF-GINS text increments) or
``rtklib-csv`` (raw CSV + TIMETAG, time offset, mounting rotation, optional resampling);
``gnssformat: kfgins`` (KF-GINS GNSS text) or ``rtklib-pos`` (RTKLIB ``.pos`` with its Q flag,
decimation, optional float epochs).

Which fixes the filter uses: for ``rtklib-pos``, the epochs on every ``gnssdecimate``-th point
of the solution's rate grid (``n = round((t - t_first) / dt_median)``, ``n % gnssdecimate ==
0``, so a missing epoch does not shift the pattern) that are fixed (Q=1), or float (Q=2) with
``gnssfloat``; then the outage windows remove some. The held-back fixes, the reference of
:mod:`jaxnav._app_eval`, are the fixed epochs that the filter does not use.
"""

from __future__ import annotations

import dataclasses
import os

import numpy as np

from . import io as nio
from .io._resample import increments_from_rates, mount_dcm
from .io._tag import read_rtklib_imu_csv
from .nav._align import Alignment, align_static_heading
from .nav._problem import outage_mask

__all__ = ["read_imu", "GnssEpochs", "read_gnss", "resolve_config", "alignment"]


def read_imu(si: nio.NavConfigSI) -> nio.ImuData:
    """The config's whole IMU file as increments in the body frame (SI)."""
    if si.imuformat == "kfgins":
        return nio.read_imu_text(si.imupath)
    raw = read_rtklib_imu_csv(si.imupath, si.imutag, si.imutimeoffset)
    mount = None if si.imumount is None else mount_dcm(si.imumount)
    return increments_from_rates(raw.t, raw.gyro, raw.accel, si.imuresample, mount=mount,
                                 where=os.fspath(si.imupath), lines=raw.line)


@dataclasses.dataclass(frozen=True, eq=False)
class GnssEpochs:
    """Every epoch of the config's GNSS file, and which the filter uses.

    Attributes:
        gnss: The epochs (antenna positions, std, velocities if the file has them).
        q: RTKLIB quality flag per epoch (all 1 for KF-GINS text).
        selected: Decimation and quality applied, outages not (the alignment's fixes).
        used: Fed to the filter (decimation, quality, outages applied).
        in_outage: Inside a simulated outage.
        held: Fixed (Q=1) epochs that the filter does not use: the evaluation reference.
    """

    gnss: nio.GnssData
    q: np.ndarray
    selected: np.ndarray
    used: np.ndarray
    in_outage: np.ndarray
    held: np.ndarray


def read_gnss(si: nio.NavConfigSI) -> GnssEpochs:
    """The config's GNSS epochs and the selection of the module docstring."""
    if si.gnsspath is None:
        raise ValueError("the config has no gnsspath")
    if si.gnssformat == "kfgins":
        gnss = nio.read_gnss_text(si.gnsspath)
        q = np.ones(len(gnss), dtype=np.int64)
        cand = np.ones(len(gnss), dtype=bool)
    else:
        pos = nio.read_rtklib_pos(si.gnsspath)
        gnss, q = nio.pos_to_gnss(pos, velocity=True), pos.q
        good = (q == 1) | ((q == 2) & si.gnssfloat)
        cand = good
        if si.gnssdecimate > 1:
            if len(gnss) < 2:
                raise ValueError(f"{si.gnsspath}: need at least 2 epochs to decimate")
            step = float(np.median(np.diff(gnss.t)))
            n = np.round((gnss.t - gnss.t[0]) / step).astype(np.int64)
            cand = good & (n % si.gnssdecimate == 0)
    in_out = np.zeros(len(gnss), dtype=bool)
    if si.isuseoutage:
        in_out = outage_mask(gnss.t, si.outagetime, si.outagelen, si.outageperiod)
    used = cand & ~in_out
    return GnssEpochs(gnss=gnss, q=q, selected=cand, used=used, in_outage=in_out,
                      held=(q == 1) & ~used)


def _velocities(gnss: nio.GnssData, where: str) -> np.ndarray:
    """NED velocities of the epochs: the file's, else central differences of the positions."""
    if gnss.vel_ned is not None:
        return gnss.vel_ned
    if len(gnss) < 3:
        raise ValueError(f"{where}: initalign needs GNSS velocities or at least 3 epochs")
    import jax.numpy as jnp

    from .ins import ned_offset

    ref = jnp.array([gnss.lat_rad[0], gnss.lon_rad[0], gnss.h[0]])
    ne = np.array([np.asarray(ned_offset(jnp.array(p), ref)) for p in
                   np.column_stack([gnss.lat_rad, gnss.lon_rad, gnss.h])])
    return np.gradient(ne, gnss.t, axis=0)


def alignment(si: nio.NavConfigSI) -> tuple[Alignment, np.ndarray, np.ndarray]:
    """Align for a config (``initalign``): attitude from the IMU and the selected fixes'
    velocity, and the IMU position and velocity at ``starttime`` (interpolated between the
    selected fixes, the antenna moved to the IMU by the lever arm with the aligned attitude).
    The selected fixes are those the filter may use (decimation, quality) *before* the outage
    windows are cut out: the initial state is taken from the fixes around ``starttime`` even
    if a simulated outage covers it (the filter itself gets no fix inside an outage).

    Returns:
        ``(alignment, pos [lat rad, lon rad, h m], vel_ned [m/s])``.
    """
    imu = read_imu(si)
    ep = read_gnss(si)
    where = os.fspath(si.gnsspath)
    g = ep.gnss.select(ep.selected)
    if len(g) < 2 or not g.t[0] <= si.starttime <= g.t[-1]:
        raise ValueError(f"{where}: initalign needs selected GNSS fixes before and after starttime "
                         f"{si.starttime}")
    vel = _velocities(g, where)
    dt = np.diff(imu.t, prepend=imu.t[0] - 1.0 / si.imudatarate)
    al = align_static_heading(imu.t, imu.dtheta, imu.dvel, dt, g.t, vel, float(g.lat_rad[0]),
                              heading_from=si.starttime)
    ant = np.array([np.interp(si.starttime, g.t, x) for x in (g.lat_rad, g.lon_rad, g.h)])
    v0 = np.array([np.interp(si.starttime, g.t, vel[:, i]) for i in range(3)])
    import jax.numpy as jnp

    from .ins import dcm_from_euler, ned_to_geodetic_offset

    l_n = np.asarray(dcm_from_euler(jnp.asarray(al.euler))) @ si.antlever
    pos = np.asarray(ned_to_geodetic_offset(jnp.asarray(-l_n), jnp.asarray(ant)))
    return al, pos, v0


def resolve_config(cfg: nio.NavConfig) -> nio.NavConfig:
    """``cfg`` with ``initpos``, ``initvel``, ``initatt`` (and ``initgyrbias``, the static
    mean rate less the Earth rate) computed by :func:`alignment` when ``initalign`` is true;
    otherwise ``cfg`` itself. ``initalign`` stays set, so the result documents where the
    values came from (it is idempotent: the values are recomputed from the data)."""
    if not cfg.initalign:
        return cfg
    al, pos, vel = alignment(cfg.si())
    from ._units import DEG_PER_H

    return cfg.replace(initpos=(float(np.degrees(pos[0])), float(np.degrees(pos[1])), float(pos[2])),
                       initvel=tuple(float(v) for v in vel),
                       initatt=tuple(float(v) for v in np.degrees(al.euler)),
                       initgyrbias=tuple(float(v) for v in al.gyro_bias / DEG_PER_H))
