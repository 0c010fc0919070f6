"""Generic IMU CSV reader: any column layout and units, out as KF-GINS-style increments."""

from __future__ import annotations

import os
from collections.abc import Mapping

import numpy as np

from .._units import DEG, STANDARD_GRAVITY
from . import _table
from ._types import ImuData

__all__ = ["read_imu_csv"]

KEYS = ("t", "gx", "gy", "gz", "ax", "ay", "az")
#: unit -> (factor to SI, is an increment)
GYRO_UNITS = {"rad/s": (1.0, False), "deg/s": (DEG, False), "rad": (1.0, True), "deg": (DEG, True)}
ACCEL_UNITS = {
    "m/s^2": (1.0, False),
    "m/s2": (1.0, False),
    "g": (STANDARD_GRAVITY, False),
    "m/s": (1.0, True),
}
TIME_UNITS = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "ns": 1e-9}
_DEFAULT_UNITS = {"gyro": "rad/s", "accel": "m/s^2", "time": "s"}


def _units(units: Mapping[str, str] | None) -> tuple[float, tuple, tuple]:
    merged = {**_DEFAULT_UNITS, **(units or {})}
    unknown = sorted(set(merged) - set(_DEFAULT_UNITS))
    if unknown:
        raise ValueError(f"read_imu_csv: unknown units key(s) {unknown}; valid: gyro, accel, time")
    for key, table in (("gyro", GYRO_UNITS), ("accel", ACCEL_UNITS), ("time", TIME_UNITS)):
        if merged[key] not in table:
            raise ValueError(
                f"read_imu_csv: units[{key!r}] must be one of {', '.join(table)}; got {merged[key]!r}"
            )
    return TIME_UNITS[merged["time"]], GYRO_UNITS[merged["gyro"]], ACCEL_UNITS[merged["accel"]]


def _header_index(path: str, lines: _table.Lines, columns: Mapping[str, int | str]) -> list[int]:
    """Column indices of ``KEYS``; names are looked up in the header (data line 0)."""
    missing = [k for k in KEYS if k not in columns]
    unknown = [k for k in columns if k not in KEYS]
    if missing or unknown:
        raise ValueError(
            f"read_imu_csv: columns must map each of {', '.join(KEYS)} to a column "
            f"index or header name; missing {missing}, unknown {unknown}"
        )
    header = None
    if any(isinstance(v, str) for v in columns.values()):
        if not lines.text:
            raise ValueError(f"{path}: empty file; expected a header line")
        header = [tok.strip().strip("\"'") for tok in lines.text[0].lstrip("#").split(lines.delimiter)]
    idx = []
    for key in KEYS:
        col = columns[key]
        if isinstance(col, str):
            if col not in header:
                raise ValueError(
                    f"{lines.where(0)}: no column named {col!r} (for {key!r}) in "
                    f"the header; its columns: {', '.join(header)}"
                )
            col = header.index(col)
        if isinstance(col, bool) or not isinstance(col, int) or col < 0:
            raise ValueError(
                f"read_imu_csv: columns[{key!r}] must be a column index >= 0 or a header name; got {col!r}"
            )
        idx.append(col)
    return idx


def _edge_ok(lines: _table.Lines, i: int, ncol_ref: int, idx: list[int]) -> bool:
    toks = lines.tokens(i)
    if len(toks) != ncol_ref:
        return False
    return all(_table._is_number(toks[j]) and np.isfinite(float(toks[j])) for j in idx)


def _drop_bad_edges(lines: _table.Lines, idx: list[int]) -> _table.Lines:
    n = len(lines.text)
    if n < 3:
        return lines
    first = 0 if _edge_ok(lines, 0, len(lines.tokens(1)), idx) else 1
    last = n if _edge_ok(lines, n - 1, len(lines.tokens(n - 2)), idx) else n - 1
    return lines.subset(slice(first, last))


def _to_increments(t: np.ndarray, gyro: np.ndarray, accel: np.ndarray, g_inc: bool, a_inc: bool) -> ImuData:
    if g_inc and a_inc:
        return ImuData(t=t, dtheta=gyro, dvel=accel)
    dt = np.diff(t)[:, None]

    def trap(x: np.ndarray) -> np.ndarray:
        return 0.5 * (x[:-1] + x[1:]) * dt

    return ImuData(
        t=t[1:], dtheta=gyro[1:] if g_inc else trap(gyro), dvel=accel[1:] if a_inc else trap(accel)
    )


def read_imu_csv(
    path: str | os.PathLike[str],
    columns: Mapping[str, int | str],
    units: Mapping[str, str] | None = None,
    *,
    delimiter: str = ",",
    header: bool | None = None,
    skip_bad_edges: bool = False,
) -> ImuData:
    """Read IMU samples from a delimited text file, as increments over (t[k-1], t[k]].

    Rates (rad/s, deg/s; m/s^2, g) become increments by the trapezoid rule over consecutive
    samples, ``dtheta[k] = 0.5 (w[k-1] + w[k]) (t[k] - t[k-1])`` (likewise ``dvel``), so the
    first sample only starts the first interval and is dropped. Increments (rad, deg; m/s) are
    taken as they are, for samples 1.. if the other sensor gives rates (to keep them aligned),
    else for all. Axes are not rotated: the result is in the IMU's own axes.

    Args:
        path: The file. Blank lines and lines starting with ``#`` (after the header) are
            skipped.
        columns: Column of each of ``t, gx, gy, gz, ax, ay, az``: a 0-based index, or a name
            in the header line.
        units: ``{"gyro": rad/s | deg/s | rad | deg, "accel": m/s^2 | m/s2 | g | m/s,
            "time": s | ms | us | ns}``; default rad/s, m/s^2, s. ``g`` is standard gravity,
            9.80665 m/s^2.
        delimiter: Column separator (None: runs of whitespace).
        header: Whether the first non-blank line is a header; default: if any column is
            given by name.
        skip_bad_edges: Drop the first and/or last data line if it is malformed (wrong
            number of columns, a needed value not a finite number, or a time not after its
            neighbour's), as when logging starts or stops mid-line. Interior lines must be
            well formed in any case.

    Raises:
        FileNotFoundError: If the file does not exist.
        ValueError: For a bad ``columns``/``units``, a name missing from the header, or a
            malformed line (naming the file, line and column), or times not increasing.
    """
    t_scale, (g_scale, g_inc), (a_scale, a_inc) = _units(units)
    lines = _table.read_lines(path, comments=(), commas_as_space=False, delimiter=delimiter)
    by_name = any(isinstance(v, str) for v in columns.values())
    if header is False and by_name:
        raise ValueError("read_imu_csv: columns given by name need a header (header=False)")
    idx = _header_index(str(path), lines, columns)
    use_header = by_name if header is None else header
    lines = lines.subset(slice(1 if use_header else 0, None))
    lines = lines.subset(np.array([not s.lstrip().startswith("#") for s in lines.text], bool))
    if skip_bad_edges:
        lines = _drop_bad_edges(lines, idx)
    names = [""] * (max(idx) + 1)
    for key, j in zip(KEYS, idx, strict=True):
        names[j] = key
    data = _table.parse_numeric(lines, names, (max(idx) + 1,), at_least=True, usecols=idx)
    t = data[:, 0] * t_scale
    if skip_bad_edges and len(t) >= 3:
        keep = slice(1 if t[1] <= t[0] else 0, -1 if t[-1] <= t[-2] else None)
        lines, data, t = lines.subset(keep), data[keep], t[keep]
    _table.check_increasing(lines, t, "t", col=idx[0], shown=data[:, 0])
    if len(t) < 2 and not (g_inc and a_inc):
        raise ValueError(f"{path}: need at least 2 samples to turn rates into increments")
    return _to_increments(t, data[:, 1:4] * g_scale, data[:, 4:7] * a_scale, g_inc, a_inc)
