"""A config's IMU and GNSS data in any supported format, read once: the IMU window the filter
integrates, the fixes it uses and those it holds back.

Formats (:class:`jaxnav.io.NavConfig`): ``imuformat: kfgins`` (KF-GINS text increments) or
``rtklib-csv`` (raw CSV + TIMETAG, time offset, mounting rotation, optional resampling);
``gnssformat: kfgins`` (KF-GINS GNSS text) or ``rtklib-pos`` (RTKLIB ``.pos`` with its Q flag,
decimation, optional float epochs).

Which fixes the filter uses: for ``rtklib-pos``, the epochs on every ``gnssdecimate``-th point
of the solution's rate grid (``n = round((t - t_first) / dt_median)``, ``n % gnssdecimate ==
0``, so a missing epoch does not shift the pattern) that are fixed (Q=1), or float (Q=2) with
``gnssfloat``; then the outage windows remove some. The held-back fixes, the reference of
:func:`jaxnav.pipeline.evaluate`, are the fixed epochs that the filter does not use.
"""

from __future__ import annotations

import dataclasses
import math
import os

import numpy as np

from .. import io as nio
from .._units import WEEK
from ..io._resample import increments_from_rates, mount_dcm
from ..io._tag import read_rtklib_imu_csv
from ..nav import outage_mask

__all__ = [
    "read_imu",
    "GnssEpochs",
    "read_gnss",
    "ImuWindow",
    "imu_window",
    "Fixes",
    "fixes_used",
    "ImuGap",
    "GAP_FACTOR",
    "RATE_TOLERANCE",
    "MAX_BRIDGED_SAMPLES",
    "check_rate",
    "read_imu_week",
    "check_overlap",
    "check_initpos",
    "INITPOS_MAX_OFFSET",
]

#: An IMU interval longer than this many nominal intervals (``1 / imudatarate``) is a gap.
GAP_FACTOR = 1.5
#: ``imudatarate`` may differ from the rate of the file's median sample interval by this fraction.
RATE_TOLERANCE = 0.05
#: Gap bridging never invents more than this many samples in all, whatever ``imugapmax`` says
#: (each bridged sample costs the filter a step; 200,000 at 200 Hz is 1000 s).
MAX_BRIDGED_SAMPLES = 200_000
#: Bytes per bridged sample held by the window (t, dtheta, dvel, dt, noise scale: 9 float64).
_BYTES_PER_SAMPLE = 9 * 8
#: ``initpos`` may lie this far [m] (or 100 initposstd) from the GNSS antenna position at the start.
INITPOS_MAX_OFFSET = 1000.0


def read_imu(si: nio.NavConfigSI) -> nio.ImuData:
    """The config's whole IMU file as increments in the body frame (SI), its sample rate
    checked against ``imudatarate`` (:func:`check_rate`)."""
    return read_imu_week(si)[0]


def read_imu_week(si: nio.NavConfigSI) -> tuple[nio.ImuData, int | None]:
    """:func:`read_imu` and the GPS week of its times: the TIMETAG's for ``rtklib-csv``,
    ``None`` for KF-GINS text (seconds of week without a week)."""
    week = None
    if si.imuformat == "kfgins":
        imu = nio.read_imu_text(si.imupath)
    else:
        raw = read_rtklib_imu_csv(si.imupath, si.imutag, si.imutimeoffset)
        mount = None if si.imumount is None else mount_dcm(si.imumount)
        imu = increments_from_rates(
            raw.t,
            raw.gyro,
            raw.accel,
            si.imuresample,
            mount=mount,
            where=os.fspath(si.imupath),
            lines=raw.line,
        )
        week = raw.week
    check_rate(imu, si)
    return imu, week


def check_rate(imu: nio.ImuData, si: nio.NavConfigSI) -> None:
    """``imudatarate`` against the rate of the data's median sample interval (after
    ``imuresample``): more than :data:`RATE_TOLERANCE` apart is an error naming both (a wrong
    rate would turn every sample into a gap, or hide real gaps)."""
    if len(imu.t) < 2:
        return
    med = float(np.median(np.diff(imu.t)))
    file_rate = 1.0 / med if med > 0 else math.inf
    if abs(file_rate * (1.0 / si.imudatarate) - 1.0) > RATE_TOLERANCE:
        how = (
            f" after resampling (imuresample = {si.imuresample:g} Hz)"
            if (si.imuformat != "kfgins" and si.imuresample)
            else ""
        )
        raise ValueError(
            f"imudatarate = {si.imudatarate:g} Hz (config) does not match {si.imupath}: its median "
            f"sample interval is {med:.6g} s, i.e. {file_rate:.4g} Hz{how} (more than "
            f"{RATE_TOLERANCE:.0%} apart); set imudatarate to the file's rate"
        )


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
        week: GPS week of the times' origin (RTKLIB ``.pos``; ``None`` for KF-GINS text).
    """

    gnss: nio.GnssData
    q: np.ndarray
    selected: np.ndarray
    used: np.ndarray
    in_outage: np.ndarray
    held: np.ndarray
    week: int | None = None


def read_gnss(si: nio.NavConfigSI) -> GnssEpochs:
    """The config's GNSS epochs and the selection of the module docstring."""
    if si.gnsspath is None:
        raise ValueError("the config has no gnsspath")
    week = None
    if si.gnssformat == "kfgins":
        gnss = nio.read_gnss_text(si.gnsspath)
        q = np.ones(len(gnss), dtype=np.int64)
        cand = np.ones(len(gnss), dtype=bool)
    else:
        pos = nio.read_rtklib_pos(si.gnsspath)
        gnss, q, week = nio.pos_to_gnss(pos, velocity=True), pos.q, int(pos.week[0])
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
    return GnssEpochs(
        gnss=gnss, q=q, selected=cand, used=used, in_outage=in_out, held=(q == 1) & ~used, week=week
    )


def _span(t: np.ndarray) -> str:
    return f"{t[0]:.3f}-{t[-1]:.3f} s"


def check_overlap(
    si: nio.NavConfigSI, imu: nio.ImuData, ep: GnssEpochs, imu_week: int | None = None
) -> GnssEpochs:
    """The GNSS epochs on the IMU's time axis, or an error when the two do not overlap.

    With an RTKLIB ``.pos`` and a TIMETAG'd IMU (``imu_week``, from :func:`read_imu_week`)
    both carry a GPS week: the GNSS times are moved
    to the IMU's week origin (a log that crosses midnight Saturday stays right), and a GNSS file
    of another week that then misses the IMU span is an error naming both weeks. Any other
    pair of time spans that do not overlap is an error naming both files and spans (a shifted
    TIMETAG, a wrong ``imutimeoffset``, files of different days).
    """
    g = ep.gnss
    w_imu = imu_week
    if w_imu is not None and ep.week is not None and ep.week != w_imu:
        shifted = dataclasses.replace(g, t=g.t + (ep.week - w_imu) * WEEK)
        if shifted.t[0] <= imu.t[-1] and shifted.t[-1] >= imu.t[0]:
            return dataclasses.replace(ep, gnss=shifted, week=w_imu)
        tag = f"{os.fspath(si.imupath)}.tag" if si.imutag is None else si.imutag
        raise ValueError(
            f"{si.gnsspath} is in GPS week {ep.week} (its first epoch), but the IMU's TIMETAG "
            f"{tag} starts in week {w_imu}: the GNSS and IMU data are from different weeks "
            f"(GNSS {_span(g.t)} of week {ep.week}, IMU {_span(imu.t)} of week {w_imu}); use "
            "the GNSS solution of the same drive"
        )
    if g.t[0] > imu.t[-1] or g.t[-1] < imu.t[0]:
        gap = g.t[0] - imu.t[-1] if g.t[0] > imu.t[-1] else imu.t[0] - g.t[-1]
        raise ValueError(
            f"the GNSS and IMU time spans do not overlap: {si.gnsspath} covers {_span(g.t)}, "
            f"{si.imupath} covers {_span(imu.t)} (seconds of GPS week; {gap:.3f} s apart). Check "
            "the files' time systems, imutimeoffset and the IMU's TIMETAG, or whether they are "
            "from the same drive"
        )
    return ep


def check_initpos(si: nio.NavConfigSI, ep: GnssEpochs | None, start: float) -> None:
    """``initpos`` against the GNSS antenna position at ``start`` (interpolated between the
    selected epochs): farther than :data:`INITPOS_MAX_OFFSET` m (or 100 ``initposstd``) is an
    error naming the key (a wrong sign or digit; the filter would diverge from it)."""
    if ep is None or si.initpos is None:
        return
    g = ep.gnss.select(ep.selected) if np.any(ep.selected) else ep.gnss
    if not g.t[0] - 1.0 <= start <= g.t[-1] + 1.0:
        return
    ant = np.array([np.interp(start, g.t, x) for x in (g.lat_rad, g.lon_rad, g.h)])
    a = 6378137.0  # WGS-84: a metre-level distance is enough for a kilometre-level limit
    dn = (si.initpos[0] - ant[0]) * a
    de = (si.initpos[1] - ant[1]) * a * math.cos(ant[0])
    dist = float(np.sqrt(dn**2 + de**2 + (si.initpos[2] - ant[2]) ** 2))
    limit = max(INITPOS_MAX_OFFSET, 100.0 * float(np.linalg.norm(si.initposstd)))
    if dist > limit:
        given = f"[{np.degrees(si.initpos[0]):.9g}, {np.degrees(si.initpos[1]):.9g}, {si.initpos[2]:g}]"
        raise ValueError(
            f"initpos {given} (config) is {dist / 1000:.3g} km from the GNSS antenna position at the start "
            f"{start:.3f} s in {si.gnsspath} ({np.degrees(ant[0]):.7f}, {np.degrees(ant[1]):.7f} "
            f"deg, {ant[2]:.2f} m); the limit is {limit:g} m. Check initpos (degrees, latitude "
            "first), or use initalign"
        )


@dataclasses.dataclass(frozen=True)
class ImuGap:
    """A gap in the IMU data: no sample between ``t_before`` and ``t_after`` [s] for longer
    than :data:`GAP_FACTOR` nominal intervals; ``missing`` [s] is the unmeasured time (the
    sample at ``t_after`` holds one nominal interval's increment). ``line``: the file line of
    the sample after the gap (None if unknown). ``bridged``: filled in (else refused)."""

    t_before: float
    t_after: float
    missing: float
    line: int | None
    bridged: bool

    def describe(self) -> str:
        at = f"line {self.line}: " if self.line is not None else ""
        return (
            f"{at}{self.missing:.3f} s without IMU data between t = {self.t_before:.3f} and "
            f"{self.t_after:.3f} s"
        )


@dataclasses.dataclass(frozen=True, eq=False)
class ImuWindow:
    """The IMU samples the filter integrates (SI): times ``t (N,)``, increments ``dtheta (N,
    3)`` [rad] and ``dvel (N, 3)`` [m/s] over ``(t - dt, t]``, intervals ``dt (N,)`` [s];
    ``noise_scale (N,)`` the IMU-noise factor (> 1 on bridged samples; ``None`` without gaps)
    and the ``gaps`` found in the window."""

    t: np.ndarray
    dtheta: np.ndarray
    dvel: np.ndarray
    dt: np.ndarray
    noise_scale: np.ndarray | None = None
    gaps: tuple = ()

    def __len__(self) -> int:
        return len(self.t)

    def select(self, keep: np.ndarray) -> ImuWindow:
        ns = None if self.noise_scale is None else self.noise_scale[keep]
        return ImuWindow(self.t[keep], self.dtheta[keep], self.dvel[keep], self.dt[keep], ns, self.gaps)


def _bridge(t, dth, dv, i, nominal, noise):
    """Samples filling the gap before sample ``i``: rates interpolated linearly between the
    samples on either side (each taken as one nominal interval's increment), at the nominal
    spacing; returns ``(t, dtheta, dvel, noise_scale)`` of the new samples."""
    missing = t[i] - t[i - 1] - nominal
    n = max(1, int(round(missing / nominal)))
    h = missing / n
    f = ((np.arange(n) + 0.5) / n)[:, None]
    rate = lambda x: ((1 - f) * x[i - 1] + f * x[i]) / nominal  # noqa: E731
    tt = t[i - 1] + h * (np.arange(n) + 1)
    return tt, rate(dth) * h, rate(dv) * h, np.full(n, noise)


def _fill_gaps(imu: nio.ImuData, si: nio.NavConfigSI) -> tuple[nio.ImuData, np.ndarray | None, tuple]:
    """Find the gaps after ``starttime`` (to ``endtime``); bridge those up to ``imugapmax`` s
    (:func:`_bridge`, noise scaled by ``imugapnoise``), refuse longer ones naming the file, the
    line, the time and the length."""
    nominal = 1.0 / si.imudatarate
    t = imu.t
    dt = np.diff(t)
    idx = np.flatnonzero(dt > GAP_FACTOR * nominal) + 1
    idx = idx[(t[idx] > si.starttime) & (t[idx] <= si.endtime)]
    if idx.size == 0:
        return imu, None, ()
    line = imu.line
    gaps = []
    for i in idx:
        missing = float(t[i] - t[i - 1] - nominal)
        gap = ImuGap(
            t_before=float(t[i - 1]),
            t_after=float(t[i]),
            missing=missing,
            line=None if line is None else int(line[i]),
            bridged=missing <= si.imugapmax,
        )
        if not gap.bridged:
            raise ValueError(
                f"{si.imupath} {gap.describe()} (nominal interval {nominal:.4f} s); gaps up to "
                f"imugapmax = {si.imugapmax:g} s are bridged. Raise imugapmax, or choose "
                "starttime/endtime around the gap."
            )
        gaps.append(gap)
    n_new = np.maximum(1, np.round((dt[idx - 1] - nominal) / nominal)).astype(np.int64)
    over = np.flatnonzero(np.cumsum(n_new) > MAX_BRIDGED_SAMPLES)
    if over.size:
        i = int(idx[over[0]])
        need = int(n_new.sum())
        at = f" line {int(line[i])}" if line is not None else ""
        raise ValueError(
            f"{si.imupath}{at}: a time jump of {t[i] - t[i - 1]:.6g} s between t = {t[i - 1]:.3f} "
            f"and {t[i]:.3f} s; bridging the gaps would take {need:,} samples "
            f"({need * _BYTES_PER_SAMPLE / 2**20:,.0f} MiB and a filter step each), over the cap "
            f"of {MAX_BRIDGED_SAMPLES:,} bridged samples "
            f"({MAX_BRIDGED_SAMPLES * _BYTES_PER_SAMPLE / 2**20:.0f} MiB) that holds whatever "
            f"imugapmax (= {si.imugapmax:g} s) says. Choose starttime/endtime around "
            "the jump, or fix the file's time stamps."
        )
    parts_t, parts_th, parts_v, parts_ns = [], [], [], []
    prev = 0
    for i in idx:
        parts_t.append(t[prev:i])
        parts_th.append(imu.dtheta[prev:i])
        parts_v.append(imu.dvel[prev:i])
        parts_ns.append(np.ones(i - prev))
        bt, bth, bv, bns = _bridge(t, imu.dtheta, imu.dvel, i, nominal, si.imugapnoise)
        parts_t.append(bt)
        parts_th.append(bth)
        parts_v.append(bv)
        parts_ns.append(bns)
        prev = i
    parts_t.append(t[prev:])
    parts_th.append(imu.dtheta[prev:])
    parts_v.append(imu.dvel[prev:])
    parts_ns.append(np.ones(len(t) - prev))
    filled = nio.ImuData(
        t=np.concatenate(parts_t), dtheta=np.concatenate(parts_th), dvel=np.concatenate(parts_v)
    )
    return filled, np.concatenate(parts_ns), tuple(gaps)


def imu_window(imu: nio.ImuData, si: nio.NavConfigSI) -> ImuWindow:
    """IMU samples with ``starttime < t <= endtime`` and their intervals ``dt``, gaps bridged.

    The first interval starts at ``starttime``: a sample at ``t_0`` covers
    ``(t_0 - dt, t_0]``; if ``starttime`` falls inside it, the increment is scaled to the part
    after ``starttime`` (KF-GINS interpolates the same way).

    Gaps (an interval over :data:`GAP_FACTOR` nominal ones): the sample after a gap is taken to
    hold one nominal interval's increment (a logger that dropped samples); the unmeasured time
    before it, up to ``imugapmax`` s, is filled with samples at the nominal rate whose rates are
    interpolated between the neighbours, with the IMU noise scaled by ``imugapnoise`` there (the
    motion in the gap is not measured). Longer gaps are an error naming the line and time.
    """
    imu, noise_scale, gaps = _fill_gaps(imu, si)
    keep = (imu.t > si.starttime) & (imu.t <= si.endtime)
    idx = np.nonzero(keep)[0]
    if idx.size < 2:
        raise ValueError(
            f"{si.imupath}: fewer than 2 IMU samples between starttime "
            f"{si.starttime} and endtime {si.endtime}."
        )
    t = imu.t[idx]
    dt = np.diff(imu.t[max(idx[0] - 1, 0) : idx[-1] + 1])
    if idx[0] == 0:
        dt = np.concatenate([[1.0 / si.imudatarate], dt])
    dth, dv = imu.dtheta[idx].copy(), imu.dvel[idx].copy()
    first = t[0] - si.starttime
    if first < dt[0]:  # starttime inside the first interval
        dth[0] *= first / dt[0]
        dv[0] *= first / dt[0]
        dt[0] = first
    ns = None if noise_scale is None else noise_scale[idx]
    return ImuWindow(t=t, dtheta=dth, dvel=dv, dt=dt, noise_scale=ns, gaps=gaps)


@dataclasses.dataclass(frozen=True, eq=False)
class Fixes:
    """The GNSS fixes the filter uses: times ``t (M,)`` [s], antenna positions ``pos (M, 3)``
    [lat rad, lon rad, h m], standard deviations ``std (M, 3)`` NED [m] (the file's, or
    ``gnssstd``), and how many epochs the outage windows removed; ``vel (M, 3)`` NED [m/s] and
    ``vel_std (M, 3)`` [m/s] when the file has velocities (else ``None``)."""

    t: np.ndarray
    pos: np.ndarray
    std: np.ndarray
    n_outage: int
    vel: np.ndarray | None = None
    vel_std: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.t)


def fixes_used(ep: GnssEpochs, si: nio.NavConfigSI) -> Fixes:
    """The fixes of ``ep`` that the filter uses (``ep.used``), with their std."""
    gnss = ep.gnss
    pos = np.column_stack([gnss.lat_rad, gnss.lon_rad, gnss.h])
    std = gnss.std_ned if si.gnssstd is None else np.tile(si.gnssstd, (len(gnss), 1))
    keep = ep.used
    if np.any(~(std[keep] > 0)):
        raise ValueError(
            f"{si.gnsspath}: every GNSS standard deviation must be > 0 (or set gnssstd in the config)."
        )
    vel = None if gnss.vel_ned is None else gnss.vel_ned[keep]
    vel_std = None if gnss.vel_std is None else gnss.vel_std[keep]
    return Fixes(
        t=gnss.t[keep],
        pos=pos[keep],
        std=std[keep],
        n_outage=int(ep.in_outage.sum()),
        vel=vel,
        vel_std=vel_std,
    )
