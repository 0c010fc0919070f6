"""RTKLIB TIMETAG files and raw IMU CSV logs time-tagged by them (rtklibexplorer/GNSS_IMU).

TIMETAG (``<stream file>.tag``, written by RTKLIB demo5 ``str2str``/``rtknavi`` with the
"time tag" option; ``src/stream.c``), little-endian: a 60-byte text header starting
``TIMETAG RTKLIB``, then ``uint32 tick_f`` (the logging host's millisecond tick at the start),
``uint32 time_time`` (GPST seconds counted like Unix time, i.e. the GPST calendar time read
as UTC), ``float64 time_sec`` (the fraction of a second), then blocks of ``(uint32 tick_ms,
uint32 file position)``: milliseconds after the start at which the logger had written that
many bytes of the stream.

The raw IMU CSV of rtklibexplorer/GNSS_IMU (no header): accel x, y, z [g], gyro x, y, z
[deg/s], tick [ms of the IMU's own counter]. Its sample ticks are mapped to GPST linearly,
the first well-formed sample to the tag's start time and the last to the start plus the last
block's tick (the publisher's ``src/convert_imu_file.py`` does the same); this scales the
IMU's clock to the host's and removes its arbitrary origin.
"""

from __future__ import annotations

import dataclasses
import os
import struct

import numpy as np

from .._units import DEG, STANDARD_GRAVITY, WEEK
from . import _table
from ._csv import _drop_bad_edges

__all__ = ["TimeTag", "RawImu", "read_timetag", "read_rtklib_imu_csv", "GPS_EPOCH_UNIX"]

#: 1980-01-06 00:00:00 (the GPS epoch) in Unix seconds; GPST-as-Unix minus this is GPS time.
GPS_EPOCH_UNIX = 315964800
_HEADER = 60
_MAGIC = b"TIMETAG RTKLIB"


@dataclasses.dataclass(frozen=True, eq=False)
class TimeTag:
    """A TIMETAG file.

    Attributes:
        header: The header text (NUL padding removed).
        tick_f: The host's millisecond tick at the start.
        week, sow: GPS week and seconds of week of the start.
        ticks: Milliseconds after the start of each block, shape (K,).
        fpos: Stream file position of each block [bytes], shape (K,).
    """

    header: str
    tick_f: int
    week: int
    sow: float
    ticks: np.ndarray
    fpos: np.ndarray

    @property
    def duration(self) -> float:
        """Seconds from the start to the last block."""
        return float(self.ticks[-1]) * 1e-3 if len(self.ticks) else 0.0


def read_timetag(path: str | os.PathLike[str]) -> TimeTag:
    """Read an RTKLIB TIMETAG (``.tag``) file (the format in the module docstring).

    Raises:
        FileNotFoundError: If the file does not exist.
        ValueError: Naming the file (and block) for a missing ``TIMETAG RTKLIB`` header, a
            file shorter than the header, a trailing partial block, no blocks, a fraction of a
            second outside [0, 1), or block ticks that decrease.
    """
    with open(path, "rb") as stream:
        raw = stream.read()
    where = str(path)
    if len(raw) < _HEADER + 16 or not raw.startswith(_MAGIC):
        raise ValueError(
            f"{where}: not an RTKLIB TIMETAG file (expected a {_HEADER}-byte header "
            f"starting {_MAGIC.decode()!r} and 16 bytes of start time; "
            f"got {len(raw)} bytes starting {raw[:14]!r})"
        )
    header = raw[:_HEADER].split(b"\0", 1)[0].decode("ascii", errors="replace")
    tick_f, time_time = struct.unpack("<II", raw[_HEADER : _HEADER + 8])
    (time_sec,) = struct.unpack("<d", raw[_HEADER + 8 : _HEADER + 16])
    if not 0.0 <= time_sec < 1.0:
        raise ValueError(
            f"{where}: header field time_sec (fraction of a second, bytes "
            f"{_HEADER + 8}-{_HEADER + 15}) must be in [0, 1); got {time_sec!r}"
        )
    body = raw[_HEADER + 16 :]
    if len(body) % 8:
        raise ValueError(
            f"{where}: {len(body)} bytes of (tick, file position) blocks is not a "
            f"multiple of 8 (a partial block at the end)"
        )
    blocks = np.frombuffer(body, dtype="<u4").reshape(-1, 2).astype(np.int64)
    if len(blocks) == 0:
        raise ValueError(f"{where}: no (tick, file position) blocks after the header")
    bad = np.flatnonzero(np.diff(blocks[:, 0]) < 0)
    if bad.size:
        i = int(bad[0]) + 1
        raise ValueError(
            f"{where}: block {i} (byte {_HEADER + 16 + 8 * i}): tick {blocks[i, 0]} "
            f"ms is before the previous block's {blocks[i - 1, 0]} ms"
        )
    week, whole = divmod(int(time_time) - GPS_EPOCH_UNIX, int(WEEK))  # integers: no rounding
    return TimeTag(
        header=header,
        tick_f=int(tick_f),
        week=week,
        sow=whole + float(time_sec),
        ticks=blocks[:, 0],
        fpos=blocks[:, 1],
    )


@dataclasses.dataclass(frozen=True, eq=False)
class RawImu:
    """IMU rate samples in the IMU's own axes, SI, time-tagged in GPST.

    Attributes:
        week: GPS week of ``t``'s origin.
        t: Seconds of that week (may pass 604800), shape (N,).
        gyro: Angular rate [rad/s], shape (N, 3). accel: Specific force [m/s^2], shape (N, 3).
        tick: The raw sample ticks [ms], shape (N,). line: 1-based file line of each sample.
    """

    week: int
    t: np.ndarray
    gyro: np.ndarray
    accel: np.ndarray
    tick: np.ndarray
    line: np.ndarray


def read_rtklib_imu_csv(
    path: str | os.PathLike[str], tag: str | os.PathLike[str] | None = None, time_offset: float = 0.0
) -> RawImu:
    """Read a raw rtklibexplorer IMU CSV with its TIMETAG file, as rates in GPST.

    Columns: ``ax, ay, az`` [g, 9.80665 m/s^2], ``gx, gy, gz`` [deg/s], ``tick`` [ms] (extra
    columns are ignored). The first and last lines are dropped if partial (logging started or
    stopped mid-line). GPST of a sample: ``t = t_start + (tick - tick_0) * D / (tick_N - tick_0)
    + time_offset``, with ``t_start`` the tag's start, ``D`` its last block's tick (s) and
    ``tick_0``, ``tick_N`` the first and last sample ticks (the module docstring).

    Args:
        path: The CSV file.
        tag: Its TIMETAG file (default ``path + ".tag"``).
        time_offset: Seconds added to every IMU time (e.g. -0.125 s of logging delay).

    Raises:
        FileNotFoundError: If a file does not exist.
        ValueError: Naming the file, line and column for a malformed line, or ticks that do
            not increase strictly; naming the tag file for a malformed tag.
    """
    tag_path = f"{os.fspath(path)}.tag" if tag is None else tag
    tt = read_timetag(tag_path)
    lines = _table.read_lines(path, comments=("#",), commas_as_space=False, delimiter=",")
    idx = [6, 3, 4, 5, 0, 1, 2]  # t, gx, gy, gz, ax, ay, az as in read_imu_csv
    lines = _drop_bad_edges(lines, idx)
    names = ["ax [g]", "ay [g]", "az [g]", "gx [deg/s]", "gy [deg/s]", "gz [deg/s]", "tick [ms]"]
    data = _table.parse_numeric(
        lines,
        names,
        (7,),
        at_least=True,
        layout="rtklibexplorer IMU CSV: ax, ay, az [g], gx, gy, gz [deg/s], tick [ms]",
    )
    tick = data[:, 6]
    _table.check_increasing(lines, tick, "tick [ms]", col=6)
    if len(tick) < 2:
        raise ValueError(f"{path}: need at least 2 IMU samples to map ticks to GPST")
    scale = tt.duration / ((tick[-1] - tick[0]) * 1e-3)
    if not 0.95 < scale < 1.05:  # clocks agree to far better than 5 %: another log's tag
        raise ValueError(
            f"{path}: its ticks span {(tick[-1] - tick[0]) * 1e-3:.3f} s but the tag "
            f"file {tag_path} spans {tt.duration:.3f} s; not the tag of this log?"
        )
    t = tt.sow + (tick - tick[0]) * 1e-3 * scale + float(time_offset)
    return RawImu(
        week=tt.week,
        t=t,
        gyro=data[:, 3:6] * DEG,
        accel=data[:, 0:3] * STANDARD_GRAVITY,
        tick=tick,
        line=lines.numbers.copy(),
    )
