"""KF-GINS output text files: navigation result, IMU error estimates, state standard deviations.

Formats as written by KF-GINS (i2Nav-WHU/KF-GINS, ``src/kf_gins.cpp``: ``writeNavResult`` and
``writeSTD``; ``README.md`` section 2.2): ``KF_GINS_Navresult.nav`` (11 columns, also the format
of the ground-truth files of i2Nav-WHU/awesome-gins-datasets), ``KF_GINS_IMU_ERR.txt`` (13) and
``KF_GINS_STD.txt`` (22). Readers take SI in and out; the files hold KF-GINS's units.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from .._units import DEG, DEG_PER_H, MGAL, PPM, WEEK
from . import _table
from ._types import ImuErrorData, NavData, StateStdData

__all__ = [
    "read_imu_error",
    "read_nav",
    "read_state_std",
    "write_imu_error",
    "write_nav",
    "write_state_std",
]

NAV_COLUMNS = ("week", "SOW", "lat", "lon", "h", "vN", "vE", "vD", "roll", "pitch", "yaw")
_NAV_LAYOUT = "KF-GINS .nav: week SOW lat lon h vN vE vD roll pitch yaw [-, s, deg, deg, m, m/s, deg]"

_XYZ = ("x", "y", "z")
IMU_ERROR_COLUMNS = ("SOW",) + tuple(f"{q}_{a}" for q in ("gb", "ab", "gs", "as") for a in _XYZ)
_IMU_ERROR_LAYOUT = "KF-GINS IMU error: SOW gb [deg/h], ab [mGal], gs [ppm], as [ppm] x y z"
#: File unit of each 3-column group of the IMU error file, in SI.
_IMU_ERROR_UNITS = (DEG_PER_H, MGAL, PPM, PPM)
_IMU_ERROR_FIELDS = ("gyr_bias", "acc_bias", "gyr_scale", "acc_scale")

STATE_STD_COLUMNS = (
    ("SOW",)
    + tuple(
        f"{q}_{a}"
        for q, axes in (("pos", "NED"), ("vel", "NED"), ("att", ("roll", "pitch", "yaw")))
        for a in axes
    )
    + IMU_ERROR_COLUMNS[1:]
)
_STATE_STD_LAYOUT = (
    "KF-GINS STD: SOW, pos N E D [m], vel N E D [m/s], att roll pitch yaw [deg], "
    "gb [deg/h], ab [mGal], gs [ppm], as [ppm] x y z"
)
_STATE_STD_UNITS = (1.0, 1.0, DEG) + _IMU_ERROR_UNITS
_STATE_STD_FIELDS = ("pos", "vel", "att") + _IMU_ERROR_FIELDS


def wrap_yaw_deg(yaw_deg: np.ndarray) -> np.ndarray:
    """Yaw in [0, 360) degrees, as KF-GINS writes it (``Rotation::matrix2euler``)."""
    wrapped = np.mod(yaw_deg, 360.0)
    return np.where(wrapped >= 360.0, wrapped - 360.0, wrapped)  # mod(-1e-17, 360) == 360.0


def read_nav(path: str | os.PathLike[str]) -> NavData:
    """Read a KF-GINS navigation result / ground-truth ``.nav`` file (11 columns).

    Columns: GPS week (KF-GINS writes 0), SOW [s], latitude, longitude [deg], height [m],
    velocity north, east, down [m/s], roll, pitch, yaw [deg]. Yaw may be in [0, 360) (KF-GINS)
    or (-180, 180]; it is converted to radians as it is, not wrapped.

    Raises:
        FileNotFoundError: If the file does not exist.
        ValueError: Naming the file, line and column, for a count other than 11, something not
            a finite number, a week that is not a whole number, a latitude, longitude or
            height out of range, or non-increasing times.
    """
    lines = _table.read_lines(path)
    data = _table.parse_numeric(lines, NAV_COLUMNS, (11,), layout=_NAV_LAYOUT)
    week = data[:, 0]
    bad = np.flatnonzero(week != np.round(week))
    if bad.size:
        i = int(bad[0])
        raise ValueError(
            f"{lines.where(i, 0, 'week')}: expected a whole GPS week number, got {lines.tokens(i)[0]!r}"
        )
    _table.check_increasing(lines, week * WEEK + data[:, 1], "SOW", col=1, shown=data[:, 1])
    _table.check_geodetic(lines, data, (2, 3, 4))
    return NavData(
        week=week.astype(np.int64),
        t=data[:, 1],
        lat_rad=data[:, 2] * DEG,
        lon_rad=data[:, 3] * DEG,
        h=data[:, 4],
        vel_ned=data[:, 5:8],
        euler_rad=data[:, 8:11] * DEG,
    )


def write_nav(path: str | os.PathLike[str], data: NavData) -> Path:
    """Write ``data`` as a KF-GINS ``.nav`` file, atomically.

    Angles in degrees; yaw wrapped to [0, 360) as KF-GINS writes it. The week is written as an
    integer, the rest with 15 significant digits (``%.15g``).
    """
    _table.require_increasing(data.week * WEEK + data.t, f"cannot write {path}")
    euler = np.degrees(data.euler_rad)
    euler[:, 2] = wrap_yaw_deg(euler[:, 2])
    table = np.column_stack(
        [
            data.week,
            data.t,
            np.degrees(data.lat_rad),
            np.degrees(data.lon_rad),
            data.h,
            data.vel_ned,
            euler,
        ]
    )
    fmt = ["%d"] + [_table.FLOAT_FORMAT] * 10
    return _table.write_numeric(path, table, fmt)


def _read_groups(path, names, units, fields, layout) -> dict[str, np.ndarray]:
    lines = _table.read_lines(path)
    data = _table.parse_numeric(lines, names, (len(names),), layout=layout)
    _table.check_increasing(lines, data[:, 0], "SOW")
    out = {"t": data[:, 0]}
    for k, (field, unit) in enumerate(zip(fields, units, strict=True)):
        out[field] = data[:, 1 + 3 * k : 4 + 3 * k] * unit
    return out


def _write_groups(path, data, units, fields) -> Path:
    _table.require_increasing(data.t, f"cannot write {path}")
    cols = [data.t] + [getattr(data, f) / u for f, u in zip(fields, units, strict=True)]
    return _table.write_numeric(path, np.column_stack(cols))


def read_imu_error(path: str | os.PathLike[str]) -> ImuErrorData:
    """Read a KF-GINS IMU error file (``KF_GINS_IMU_ERR.txt``, 13 columns) into SI units.

    Columns: SOW [s]; gyroscope biases x, y, z [deg/h]; accelerometer biases [mGal]; gyroscope
    scale factors [ppm]; accelerometer scale factors [ppm]. Returned in rad/s, m/s^2 and
    unitless.
    """
    out = _read_groups(path, IMU_ERROR_COLUMNS, _IMU_ERROR_UNITS, _IMU_ERROR_FIELDS, _IMU_ERROR_LAYOUT)
    return ImuErrorData(**out)


def write_imu_error(path: str | os.PathLike[str], data: ImuErrorData) -> Path:
    """Write SI IMU error estimates as a KF-GINS IMU error file (13 columns), atomically."""
    return _write_groups(path, data, _IMU_ERROR_UNITS, _IMU_ERROR_FIELDS)


def read_state_std(path: str | os.PathLike[str]) -> StateStdData:
    """Read a KF-GINS state standard deviation file (``KF_GINS_STD.txt``, 22 columns) into SI.

    Columns: SOW [s]; position N, E, D [m]; velocity N, E, D [m/s]; attitude roll, pitch, yaw
    [deg]; gyroscope bias [deg/h]; accelerometer bias [mGal]; gyroscope and accelerometer scale
    factors [ppm]. Returned in m, m/s, rad, rad/s, m/s^2 and unitless.
    """
    out = _read_groups(path, STATE_STD_COLUMNS, _STATE_STD_UNITS, _STATE_STD_FIELDS, _STATE_STD_LAYOUT)
    return StateStdData(**out)


def write_state_std(path: str | os.PathLike[str], data: StateStdData) -> Path:
    """Write SI state standard deviations as a KF-GINS STD file (22 columns), atomically."""
    return _write_groups(path, data, _STATE_STD_UNITS, _STATE_STD_FIELDS)
