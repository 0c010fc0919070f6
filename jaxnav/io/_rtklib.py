"""RTKLIB ``.pos`` solution files, GPS time, and conversion to KF-GINS GNSS text.

Format: RTKLIB 2.4.x / demo5 ``outsolheads``/``outsols`` (``src/solution.c``; RTKLIB manual,
appendix B "Output file formats"): header lines start with ``%``; the last header line names
the columns. jaxnav reads solutions in geodetic coordinates (``latitude(deg)``,
``longitude(deg)``, ``height(m)``) with time in GPST, given as ``YYYY/MM/DD HH:MM:SS.sss`` or
as ``week seconds-of-week``. Velocities (``vn ve vu``, written with RTKLIB's "output velocity"
option) are east-north-UP in the file and flipped to down here.
"""

from __future__ import annotations

import datetime
import os
import re
from pathlib import Path

import numpy as np

from .._units import DEG, WEEK
from . import _table
from ._kfgins import write_gnss_text
from ._types import GnssData, PosData

__all__ = [
    "gpst_to_week_sow",
    "pos_to_gnss",
    "read_rtklib_pos",
    "select_fixed",
    "write_gnss_text_from_pos",
]

#: Columns when the file has no column header (RTKLIB's default llh output with velocity).
DEFAULT_COLUMNS = (
    "GPST",
    "latitude(deg)",
    "longitude(deg)",
    "height(m)",
    "Q",
    "ns",
    "sdn(m)",
    "sde(m)",
    "sdu(m)",
    "sdne(m)",
    "sdeu(m)",
    "sdun(m)",
    "age(s)",
    "ratio",
    "vn(m/s)",
    "ve(m/s)",
    "vu(m/s)",
    "sdvn",
    "sdve",
    "sdvu",
    "sdvne",
    "sdveu",
    "sdvun",
)
_REQUIRED = ("latitude", "longitude", "height", "Q", "ns", "sdn", "sde", "sdu")
_GPS_EPOCH = datetime.date(1980, 1, 6).toordinal()  # Sunday 1980-01-06 00:00:00 GPST
_DATE = re.compile(r"(\d{4})/(\d{1,2})/(\d{1,2})")
_CLOCK = re.compile(r"(\d{1,2}):(\d{1,2}):(\d{1,2}(?:\.\d*)?)")


def gpst_to_week_sow(
    year: int, month: int, day: int, hour: int = 0, minute: int = 0, second: float | int = 0.0
) -> tuple[int, float]:
    """GPS week and seconds of week of a GPST calendar time.

    GPS time counts from 1980-01-06 00:00:00 without leap seconds, so a calendar time that is
    already in GPST converts by plain day counting.

    Returns:
        ``(week, sow)`` with ``0 <= sow < 604800`` for a valid time of day.

    Raises:
        ValueError: For an invalid date, or a time of day out of range.
    """
    days = datetime.date(year, month, day).toordinal() - _GPS_EPOCH
    if not (0 <= hour < 24 and 0 <= minute < 60 and 0 <= second < 60):
        raise ValueError(f"invalid time of day {hour:02d}:{minute:02d}:{second}")
    week, weekday = divmod(days, 7)
    return week, weekday * 86400.0 + hour * 3600.0 + minute * 60.0 + second


def _column_header(path: str, raw: list[str]) -> tuple[list[str], str]:
    """Column names from the last ``%`` line before the data (or the defaults), and where."""
    head = []
    for number, line in enumerate(raw, 1):
        if not line.startswith("%"):
            if line.strip():
                break
            continue
        head.append((number, line[1:].split()))
    for number, names in reversed(head):
        if names and names[0] in ("GPST", "UTC", "JST"):
            return names, f"{path} line {number}"
    return list(DEFAULT_COLUMNS), f"{path} (no column header; RTKLIB's default columns assumed)"


def _check_header(names: list[str], where: str) -> list[str]:
    if names[0] != "GPST":
        raise ValueError(
            f"{where}: time system {names[0]!r} is not supported; expected GPST "
            "(RTKLIB option 'time format': gpst or ww ssss GPST)"
        )
    short = [n.split("(")[0] for n in names[1:]]
    if short[:3] != ["latitude", "longitude", "height"] or names[1] != "latitude(deg)":
        raise ValueError(
            f"{where}: expected columns latitude(deg) longitude(deg) height(m) "
            f"after GPST; got {' '.join(names[1:4])} (set RTKLIB's solution "
            "format to lat/lon/height in degrees)"
        )
    missing = [n for n in _REQUIRED if n not in short]
    if missing:
        raise ValueError(f"{where}: missing column(s) {', '.join(missing)}")
    return short


def _calendar(lines: _table.Lines, i: int, date: str, clock: str, cache: dict) -> tuple:
    """Week and seconds of week of data line ``i``'s ``YYYY/MM/DD HH:MM:SS.sss``."""
    if date not in cache:
        m = _DATE.fullmatch(date)
        try:
            cache[date] = datetime.date(*map(int, m.groups())).toordinal() - _GPS_EPOCH
        except (AttributeError, ValueError):  # no match, or no such day
            raise ValueError(
                f"{lines.where(i, 0, 'GPST date')}: expected a date YYYY/MM/DD, got {date!r}"
            ) from None
    days = cache[date]
    k = _CLOCK.fullmatch(clock)
    h, mi, s = (float(v) for v in k.groups()) if k else (-1.0, -1.0, -1.0)
    if not (0 <= h < 24 and 0 <= mi < 60 and 0 <= s < 60):
        raise ValueError(f"{lines.where(i, 1, 'GPST time')}: expected a time HH:MM:SS.sss, got {clock!r}")
    return days // 7, (days % 7) * 86400.0 + h * 3600.0 + mi * 60.0 + s


def _week_sow(lines: _table.Lines, i: int, week: str, sow: str) -> tuple:
    """Week and seconds of week of data line ``i``'s ``week sow``."""
    if not week.isdigit():
        raise ValueError(
            f"{lines.where(i, 0, 'GPS week')}: expected a GPS week number or a date YYYY/MM/DD, got {week!r}"
        )
    if not (_table._is_number(sow) and 0 <= float(sow) < WEEK):
        raise ValueError(
            f"{lines.where(i, 1, 'GPS seconds of week')}: expected seconds of "
            f"week in [0, 604800), got {sow!r}"
        )
    return int(week), float(sow)


def _parse_times(lines: _table.Lines, first: list[str], second: list[str]) -> np.ndarray:
    """(N, 2) array of GPS week and seconds of week, from either time form."""
    cache: dict[str, int] = {}
    if "/" in first[0]:
        rows = [_calendar(lines, i, d, c, cache) for i, (d, c) in enumerate(zip(first, second))]
    else:
        rows = [_week_sow(lines, i, w, s) for i, (w, s) in enumerate(zip(first, second))]
    return np.array(rows, dtype=np.float64).reshape(-1, 2)


def _whole(rest: _table.Lines, values: np.ndarray, col: int, name: str) -> np.ndarray:
    """``values`` (column ``col`` of the columns after the time) as integers."""
    bad = np.flatnonzero(values != np.round(values))
    if bad.size:
        i = int(bad[0])
        raise ValueError(
            f"{rest.where(i, col + 2, name)}: expected a whole number, got {rest.tokens(i)[col]!r}"
        )
    return values.astype(np.int64)


def read_rtklib_pos(path: str | os.PathLike[str]) -> PosData:
    """Read an RTKLIB ``.pos`` solution (geodetic, GPST).

    The column header (the last ``%`` line before the data) decides which column is which;
    without one, :data:`DEFAULT_COLUMNS` is assumed. Required: latitude(deg), longitude(deg),
    height(m), Q, ns, sdn, sde, sdu; vn, ve, vu and sdvn, sdve, sdvu are read when present.
    ``sdu`` is the standard deviation up, which is that of down.

    Raises:
        FileNotFoundError: If the file does not exist.
        ValueError: Naming the file and line (and column) for an unsupported time system or
            coordinate format, a wrong number of columns, a malformed time or number, a
            latitude, longitude or height out of range, or a time not after the previous
            line's.
    """
    path = str(path)
    raw = _table.read_raw(path)  # the file is opened once
    lines = _table.read_lines(path, comments=("%",), raw=raw)
    names, where = _column_header(path, raw)
    short = _check_header(names, where)
    ncol = len(names) + 1  # GPST takes two columns
    parts = [s.split(None, 2) for s in lines.text]
    for i, p in enumerate(parts):
        if len(p) < 3:
            raise ValueError(f"{lines.where(i)}: expected {ncol} columns, got {len(p)}")
    rest = _table.Lines(path, lines.numbers, [p[2] for p in parts])
    data = _table.parse_numeric(
        rest, names[1:], (len(names) - 1,), first_col=2, layout=f"RTKLIB .pos columns of {where}"
    )
    times = _parse_times(lines, [p[0] for p in parts], [p[1] for p in parts])
    _table.check_increasing(lines, times[:, 0] * WEEK + times[:, 1], "GPST", shown=times[:, 1])
    col = {n: j for j, n in enumerate(short)}
    _table.check_geodetic(rest, data, (col["latitude"], col["longitude"], col["height"]), first_col=2)

    def get(*keys: str) -> np.ndarray:
        return np.column_stack([data[:, col[k]] for k in keys])

    vel = vel_std = None
    if all(k in col for k in ("vn", "ve", "vu")):
        vel = get("vn", "ve", "vu") * np.array([1.0, 1.0, -1.0])
    if all(k in col for k in ("sdvn", "sdve", "sdvu")):
        vel_std = get("sdvn", "sdve", "sdvu")
    return PosData(
        week=times[:, 0].astype(np.int64),
        t=times[:, 1],
        lat_rad=data[:, col["latitude"]] * DEG,
        lon_rad=data[:, col["longitude"]] * DEG,
        h=data[:, col["height"]],
        q=_whole(rest, data[:, col["Q"]], col["Q"], "Q"),
        ns=_whole(rest, data[:, col["ns"]], col["ns"], "ns"),
        std_ned=get("sdn", "sde", "sdu"),
        vel_ned=vel,
        vel_std=vel_std,
    )


def select_fixed(pos: PosData) -> PosData:
    """The epochs with an integer-ambiguity fixed solution (``q == 1``)."""
    return pos.select(pos.q == 1)


def pos_to_gnss(pos: PosData, *, velocity: bool = True) -> GnssData:
    """GNSS data for KF-GINS from an RTKLIB solution.

    Times are seconds of the first epoch's GPS week (they go past 604800 if the solution
    crosses into the next week). Velocity is kept if ``velocity`` and the solution has both
    velocities and their standard deviations.
    """
    if len(pos) == 0:
        raise ValueError("pos_to_gnss: the solution has no epochs")
    t = pos.t + (pos.week - pos.week[0]) * WEEK
    keep = velocity and pos.vel_ned is not None and pos.vel_std is not None
    return GnssData(
        t=t,
        lat_rad=pos.lat_rad,
        lon_rad=pos.lon_rad,
        h=pos.h,
        std_ned=pos.std_ned,
        vel_ned=pos.vel_ned if keep else None,
        vel_std=pos.vel_std if keep else None,
    )


def write_gnss_text_from_pos(
    path: str | os.PathLike[str], pos: PosData, *, fixed_only: bool = True, velocity: bool = False
) -> Path:
    """Write an RTKLIB solution as a KF-GINS GNSS text file (atomically).

    Args:
        path: The GNSS text file to write.
        pos: From :func:`read_rtklib_pos`.
        fixed_only: Keep only fixed epochs (``q == 1``).
        velocity: Write the 13-column form with velocities (default: the 7-column form of the
            KF-GINS README).

    Raises:
        ValueError: If no epoch is left.
    """
    chosen = select_fixed(pos) if fixed_only else pos
    if len(chosen) == 0:
        raise ValueError(f"cannot write {path}: no {'fixed (Q=1) ' if fixed_only else ''}epochs")
    return write_gnss_text(path, pos_to_gnss(chosen, velocity=velocity))
