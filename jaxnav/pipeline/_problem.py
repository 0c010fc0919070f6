"""The navigation problem of a config: everything a run needs, built in one pass.

:func:`build_problem` converts the config's units once (:meth:`NavConfig.si`), reads the IMU and
GNSS files once, aligns from the data when ``initalign`` is set, and returns a
:class:`NavProblem`: the IMU window, the fixes, the filter steps, the 22-state model, the
initial state and covariance, the filter, and what alignment and the attitude-spread limit
decided. ``run``, ``tune`` and the notebooks start from it.
"""

from __future__ import annotations

import dataclasses
import os

import jax.numpy as jnp
import numpy as np
from jaxtyping import Array

from .. import ins
from .. import io as nio
from .._model import Model
from .._units import DEG_PER_H
from ..filters import AbstractFilter, make_filter
from ..nav import (
    Alignment,
    NavSteps,
    align_static_heading,
    build_steps,
    heading_search,
    limit_attitude_spread,
)
from ..nav._align import carry_tilt
from ._aids import AidPlan, plan_aids
from ._data import (
    Fixes,
    GnssEpochs,
    ImuWindow,
    check_initpos,
    check_overlap,
    fixes_used,
    imu_window,
    read_gnss,
    read_imu_week,
)

__all__ = ["InitialState", "NavProblem", "build_problem", "imu_error_spec", "initial_state_vector", "align"]


def imu_error_spec(si: nio.NavConfigSI) -> ins.ImuErrorSpec:
    """The process noise of a config (``imunoise``, SI)."""
    return ins.ImuErrorSpec(
        arw=si.arw,
        vrw=si.vrw,
        gb_std=si.gbstd,
        ab_std=si.abstd,
        gs_std=si.gsstd,
        as_std=si.asstd,
        corr_time=si.corrtime,
    )


@dataclasses.dataclass(frozen=True, eq=False)
class InitialState:
    """The initial navigation state (SI): position [lat rad, lon rad, h m], NED velocity [m/s],
    attitude [roll, pitch, yaw rad], and the four sensor-error blocks."""

    pos: np.ndarray
    vel: np.ndarray
    att: np.ndarray
    gyro_bias: np.ndarray
    accel_bias: np.ndarray
    gyro_scale: np.ndarray
    accel_scale: np.ndarray


def initial_state_vector(init: InitialState) -> Array:
    """The 22-state vector (:data:`jaxnav.ins.STATE`) of ``init``."""
    q = ins.quat_from_euler(jnp.asarray(init.att))
    return jnp.concatenate(
        [
            jnp.asarray(init.pos),
            jnp.asarray(init.vel),
            q,
            jnp.asarray(init.gyro_bias),
            jnp.asarray(init.accel_bias),
            jnp.asarray(init.gyro_scale),
            jnp.asarray(init.accel_scale),
        ]
    )


@dataclasses.dataclass(frozen=True, eq=False)
class NavProblem:
    """Everything a run of a config needs (:func:`build_problem`).

    Attributes:
        config: The config, with ``initpos``/``initvel``/``initatt``/``initgyrbias`` filled in
            by the alignment when ``initalign`` is set (it documents where they came from).
        si: The given config in SI units (converted once).
        imu: The whole IMU file (body-frame increments, SI).
        window: The IMU samples between ``starttime`` and ``endtime``.
        gnss: Every GNSS epoch and its selection (``None`` without ``gnsspath``).
        fixes: The fixes the filter uses (``None`` for pure inertial navigation).
        steps: The filter's step sequence (``None`` for pure inertial navigation).
        model: The 22-state model (``None`` for pure inertial navigation).
        init: The initial state (SI). x0: Its 22-state vector.
        P0: The initial covariance (21, 21), after the attitude-spread limit.
        filter_name: The registered filter name. filt: The filter.
        att_scale: The factor of :func:`jaxnav.nav.limit_attitude_spread` (1: unchanged).
        alignment: The alignment's result (``None`` without ``initalign``).
        aids: What the aids decided (:class:`jaxnav.pipeline.AidPlan`; ``None`` for pure
            inertial navigation).
    """

    config: nio.NavConfig
    si: nio.NavConfigSI
    imu: nio.ImuData
    window: ImuWindow
    gnss: GnssEpochs | None
    fixes: Fixes | None
    steps: NavSteps | None
    model: Model | None
    init: InitialState
    x0: Array
    P0: Array
    filter_name: str
    filt: AbstractFilter
    att_scale: float
    alignment: Alignment | None
    aids: AidPlan | None = None

    @property
    def aided(self) -> bool:
        """Whether GNSS fixes are fused (False: pure inertial navigation)."""
        return self.steps is not None


def _gnss_velocities(gnss: nio.GnssData, where: str) -> np.ndarray:
    """NED velocities of the epochs: the file's, else central differences of the positions."""
    if gnss.vel_ned is not None:
        return gnss.vel_ned
    if len(gnss) < 3:
        raise ValueError(f"{where}: initalign needs GNSS velocities or at least 3 epochs")
    ref = jnp.array([gnss.lat_rad[0], gnss.lon_rad[0], gnss.h[0]])
    ne = np.array(
        [
            np.asarray(ins.ned_offset(jnp.array(p), ref))
            for p in np.column_stack([gnss.lat_rad, gnss.lon_rad, gnss.h])
        ]
    )
    return np.gradient(ne, gnss.t, axis=0)


def align(
    si: nio.NavConfigSI, imu: nio.ImuData, ep: GnssEpochs
) -> tuple[Alignment, np.ndarray, np.ndarray, float]:
    """Align for a config (``initalign``, the ``align*`` keys): attitude from the IMU and the
    selected fixes' velocity, and the IMU position and velocity at the start (interpolated
    between the selected fixes, the antenna moved to the IMU by the lever arm with the aligned
    attitude). The start is ``starttime``, or without one the end of the heading window (the
    first moment the alignment is complete). The selected fixes are those the filter may use
    (decimation, quality) *before* the outage windows are cut out: the initial state is taken
    from the fixes around the start even if a simulated outage covers it (the filter itself
    gets no fix inside an outage).

    Returns:
        ``(alignment, pos [lat rad, lon rad, h m], vel_ned [m/s], start [s])``.
    """
    where = os.fspath(si.gnsspath)
    g = ep.gnss.select(ep.selected)
    if len(g) < 2:
        raise ValueError(f"{where}: initalign needs at least 2 selected GNSS fixes; got {len(g)}")
    vel = _gnss_velocities(g, where)
    dt = np.diff(imu.t, prepend=imu.t[0] - 1.0 / si.imudatarate)
    al = align_static_heading(
        imu.t,
        imu.dtheta,
        imu.dvel,
        dt,
        g.t,
        vel,
        float(g.lat_rad[0]),
        heading_from=-np.inf if si.starttime is None else si.starttime,
        static_speed=si.alignstaticspeed,
        heading_speed=si.alignheadingspeed,
        heading_window=si.alignheadingwindow,
        margin=si.alignmargin,
        min_static=si.alignminstatic,
        yaw_offset=si.alignyawoffset,
        rest_test=bool(si.alignresttest),
    )
    start = al.heading_time + si.alignheadingwindow if si.starttime is None else float(si.starttime)
    if bool(si.aligncarrytilt) and start > al.static_end:  # the tilt at the start (_align docstring)
        seg = (imu.t > al.static_end) & (imu.t <= start)
        still = (imu.t > al.static_start) & (imu.t <= al.static_end)
        rate = imu.dtheta[still].sum(axis=0) / dt[still].sum()
        r, p = carry_tilt(al.level_roll, al.level_pitch, imu.dtheta[seg], dt[seg], rate)
        al = dataclasses.replace(al, roll=r, pitch=p, carried_to=start)
    if not g.t[0] <= start <= g.t[-1]:
        raise ValueError(
            f"{where}: initalign needs selected GNSS fixes before and after the start "
            f"{start:.3f} s (fixes from {g.t[0]:.3f} to {g.t[-1]:.3f} s)"
        )
    ant = np.array([np.interp(start, g.t, x) for x in (g.lat_rad, g.lon_rad, g.h)])
    v0 = np.array([np.interp(start, g.t, vel[:, i]) for i in range(3)])
    l_n = np.asarray(ins.dcm_from_euler(jnp.asarray(al.euler))) @ si.antlever
    pos = np.asarray(ins.ned_to_geodetic_offset(jnp.asarray(-l_n), jnp.asarray(ant)))
    return al, pos, v0, start


def build_problem(cfg: nio.NavConfig, *, filter_name: str | None = None, gnss: bool = True) -> NavProblem:
    """The :class:`NavProblem` of ``cfg`` (module docstring); ``filter_name`` overrides the
    config's filter, ``gnss=False`` gives pure inertial navigation (the GNSS file is then read
    only if ``initalign`` needs it)."""
    si = cfg.si()
    name = filter_name or cfg.filter
    filt = make_filter(name)
    imu, imu_week = read_imu_week(si)
    ep = read_gnss(si) if si.gnsspath is not None and (gnss or si.initalign) else None
    if ep is not None:
        ep = check_overlap(si, imu, ep, imu_week)
    alignment = None
    config = cfg
    if si.initalign:
        if ep is None:
            raise ValueError("initalign needs GNSS fixes: the config has no gnsspath.")
        alignment, pos, vel, start = align(si, imu, ep)
    else:
        start = float(imu.t[0]) if si.starttime is None else float(si.starttime)
        check_initpos(si, ep, start)
    if si.starttime is None:  # the first usable epoch
        si = dataclasses.replace(si, starttime=start)
        config = config.replace(starttime=start)
    window = imu_window(imu, si)
    if si.initalign:
        init = InitialState(
            pos=pos,
            vel=vel,
            att=alignment.euler,
            gyro_bias=alignment.gyro_bias,
            accel_bias=si.initaccbias,
            gyro_scale=si.initgyrscale,
            accel_scale=si.initaccscale,
        )
        config = config.replace(
            initpos=(float(np.degrees(pos[0])), float(np.degrees(pos[1])), float(pos[2])),
            initvel=tuple(float(v) for v in vel),
            initatt=tuple(float(v) for v in np.degrees(alignment.euler)),
            initgyrbias=tuple(float(v) for v in alignment.gyro_bias / DEG_PER_H),
        )
    else:
        init = InitialState(
            pos=si.initpos,
            vel=si.initvel,
            att=si.initatt,
            gyro_bias=si.initgyrbias,
            accel_bias=si.initaccbias,
            gyro_scale=si.initgyrscale,
            accel_scale=si.initaccscale,
        )
    for key in ("initbgstd", "initbastd", "initsgstd", "initsastd"):
        if np.any(getattr(si, key) <= 0):
            raise ValueError(
                f"{key} (default: the imunoise entry of the same sensor error) has a "
                "zero entry; initial standard deviations must be positive"
            )
    x0 = initial_state_vector(init)
    P0 = ins.initial_cov(
        si.initposstd, si.initvelstd, si.initattstd, si.initbgstd, si.initbastd, si.initsgstd, si.initsastd
    )
    fixes = steps = model = aids = None
    att_scale = 1.0
    if gnss and ep is not None:
        fixes = fixes_used(ep, si)
        steps = build_steps(
            window.t,
            window.dtheta,
            window.dvel,
            window.dt,
            fixes.t,
            fixes.pos,
            fixes.std,
            ref=init.pos,
            noise_scale=window.noise_scale,
        )
        g = float(ins.gravity(jnp.asarray(init.pos[0]), jnp.asarray(init.pos[2])))
        steps, aids = plan_aids(si, window, steps, fixes, si.antlever, g)
        if filt.draws_from_Q():
            zero = [
                k for k in ("arw", "vrw", "gbstd", "abstd", "gsstd", "asstd") if np.any(getattr(si, k) <= 0)
            ]
            if zero:
                raise ValueError(
                    f"imunoise.{zero[0]} has a zero entry: the {name} filter draws "
                    "sigma points from the process noise, which must then be "
                    "positive on every axis (use the EKF, or a small positive value)"
                )
        gate = si.gnssgate if si.gnssgate > 0 else None
        model = ins.ins_model(
            imu_error_spec(si),
            si.antlever,
            init.pos,
            gate=gate,
            gate_reset=si.gnssgatereset if gate is not None else None,
            observations=aids.observations,
        )
        P0, att_scale = limit_attitude_spread(filt, P0)
        if si.initalign and si.alignheading == "search":
            x0, P0, search = heading_search(
                filt, model, x0, P0, steps, hypotheses=si.alignsearch, window_s=si.alignsearchwindow
            )
            alignment = dataclasses.replace(alignment, yaw=search.yaw, search=search)
            att = np.array([alignment.roll, alignment.pitch, search.yaw])
            init = dataclasses.replace(init, att=att)
            config = config.replace(initatt=tuple(float(v) for v in np.degrees(att)))
    return NavProblem(
        config=config,
        si=si,
        imu=imu,
        window=window,
        gnss=ep,
        fixes=fixes,
        steps=steps,
        model=model,
        init=init,
        x0=x0,
        P0=P0,
        filter_name=name,
        filt=filt,
        att_scale=att_scale,
        alignment=alignment,
        aids=aids,
    )
