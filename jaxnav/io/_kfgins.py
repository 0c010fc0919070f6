"""KF-GINS input text files: IMU increments and GNSS positions.

Formats as defined by KF-GINS (i2Nav-WHU/KF-GINS, ``README.md`` section 2.2, and the loaders
``src/fileio/imufileloader.h``, ``src/fileio/gnssfileloader.h``): one epoch per line, no header,
columns separated by blanks, tabs or commas (KF-GINS splits on any of ``", \\t"``). Lines that
are blank or start with ``#`` are skipped here (KF-GINS itself stops at a blank line).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from .._units import DEG
from . import _table
from ._types import GnssData, ImuData

__all__ = ["read_gnss_text", "read_imu_text", "write_gnss_text", "write_imu_text"]

IMU_COLUMNS = ("SOW", "dtheta_x", "dtheta_y", "dtheta_z", "dvel_x", "dvel_y", "dvel_z")
_IMU_LAYOUT = "KF-GINS IMU text: SOW [s], dtheta x y z [rad], dvel x y z [m/s]"

GNSS_COLUMNS_7 = ("SOW", "lat", "lon", "h", "sdN", "sdE", "sdD")
GNSS_COLUMNS_13 = ("SOW", "lat", "lon", "h", "vN", "vE", "vD", "sdN", "sdE", "sdD", "sdvN", "sdvE", "sdvD")
_GNSS_LAYOUT = (
    "KF-GINS GNSS text: SOW lat lon h sdN sdE sdD, or SOW lat lon h vN vE vD sdN sdE sdD "
    "sdvN sdvE sdvD [s, deg, deg, m, m/s, m, m/s]"
)


def read_imu_text(path: str | os.PathLike[str]) -> ImuData:
    """Read a KF-GINS IMU text file.

    Columns: GPS seconds of week [s]; angle increments x, y, z [rad]; velocity increments
    x, y, z [m/s]; increments over (t[k-1], t[k]] in the IMU frame (forward-right-down). Lines
    may have more than 7 columns (e.g. an odometer column, KF-GINS ``imudatalen`` > 7); only the
    first 7 are used.

    Args:
        path: The file.

    Returns:
        The increments, unchanged (already SI).

    Raises:
        FileNotFoundError: If the file does not exist.
        ValueError: Naming the file, line and column, for a line with fewer than 7 columns,
            something not a finite number, or a time not after the previous line's.
    """
    lines = _table.read_lines(path)
    data = _table.parse_numeric(lines, IMU_COLUMNS, (7,), at_least=True, layout=_IMU_LAYOUT)
    _table.check_increasing(lines, data[:, 0], "SOW")
    return ImuData(t=data[:, 0], dtheta=data[:, 1:4], dvel=data[:, 4:7], line=lines.numbers)


def write_imu_text(path: str | os.PathLike[str], data: ImuData) -> Path:
    """Write ``data`` as a KF-GINS IMU text file (7 columns), atomically.

    Every value is written with 15 significant digits (``%.15g``).

    Raises:
        ValueError: If the times do not increase strictly or a value is not finite.
    """
    _table.require_increasing(data.t, f"cannot write {path}")
    table = np.column_stack([data.t, data.dtheta, data.dvel])
    return _table.write_numeric(path, table)


def read_gnss_text(path: str | os.PathLike[str]) -> GnssData:
    """Read a KF-GINS GNSS position text file (7 or 13 columns).

    7 columns: SOW [s], latitude [deg], longitude [deg], ellipsoidal height [m], position
    standard deviations north, east, down [m]. 13 columns (as KF-GINS's ``GnssFileLoader``
    reads them): SOW, lat, lon, h, velocity north, east, down [m/s], position std N, E, D [m],
    velocity std N, E, D [m/s]. The count of the first line holds for the whole file.

    Args:
        path: The file.

    Returns:
        Positions in radians/metres; ``vel_ned`` and ``vel_std`` are None for 7 columns.

    Raises:
        FileNotFoundError: If the file does not exist.
        ValueError: Naming the file and line (and column) for a count other than 7 or 13,
            something not a finite number, a latitude, longitude or height out of range
            (:func:`jaxnav.io._table.check_geodetic`), or a time not after the previous line's.
    """
    lines = _table.read_lines(path)
    n0 = len(lines.tokens(0)) if lines.text else 0
    names = GNSS_COLUMNS_7 if n0 == 7 else GNSS_COLUMNS_13  # the first line fixes the layout
    data = _table.parse_numeric(lines, names, (7, 13), layout=_GNSS_LAYOUT)
    _table.check_increasing(lines, data[:, 0], "SOW")
    _table.check_geodetic(lines, data, (1, 2, 3))
    common = dict(t=data[:, 0], lat_rad=data[:, 1] * DEG, lon_rad=data[:, 2] * DEG, h=data[:, 3])
    if data.shape[1] == 7:
        return GnssData(**common, std_ned=data[:, 4:7])
    return GnssData(**common, vel_ned=data[:, 4:7], std_ned=data[:, 7:10], vel_std=data[:, 10:13])


def write_gnss_text(path: str | os.PathLike[str], data: GnssData) -> Path:
    """Write ``data`` as a KF-GINS GNSS text file, atomically.

    7 columns without velocity, 13 (the layout of :func:`read_gnss_text`) with it. Values are
    written with 15 significant digits (``%.15g``: at least 12 decimals of a degree).

    Raises:
        ValueError: If the times do not increase strictly or a value is not finite.
    """
    _table.require_increasing(data.t, f"cannot write {path}")
    cols = [data.t, np.degrees(data.lat_rad), np.degrees(data.lon_rad), data.h]
    if data.vel_ned is None:
        cols += [data.std_ned]
    else:
        cols += [data.vel_ned, data.std_ned, data.vel_std]
    return _table.write_numeric(path, np.column_stack(cols))
