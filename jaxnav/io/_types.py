"""Containers for time series read from and written to navigation files (SI units, radians).

All are frozen dataclasses of NumPy arrays whose first axis is time; construction converts and
checks the shapes. ``len(x)`` is the number of epochs and ``x.select(mask_or_indices)`` keeps a
subset of them.
"""

from __future__ import annotations

import dataclasses
from typing import Any, ClassVar, TypeVar

import numpy as np

__all__ = ["GnssData", "ImuData", "ImuErrorData", "NavData", "PosData", "StateStdData"]


_S = TypeVar("_S", bound="_Series")


@dataclasses.dataclass(frozen=True, eq=False)
class _Series:
    """Base: field ``t`` of shape (N,); every other array field (N,) or (N, 3); None allowed
    for the fields listed in ``_optional``."""

    _tails: ClassVar[dict[str, tuple[int, ...]]] = {}
    _ints: ClassVar[frozenset[str]] = frozenset()
    _optional: ClassVar[frozenset[str]] = frozenset()

    def __post_init__(self) -> None:
        t = np.asarray(self.t, dtype=np.float64)
        if t.ndim != 1:
            raise ValueError(f"{type(self).__name__}.t must have shape (N,); got {t.shape}")
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if value is None and f.name in self._optional:
                continue
            dtype = np.int64 if f.name in self._ints else np.float64
            arr = np.asarray(value, dtype=dtype)
            shape = (t.shape[0], *self._tails.get(f.name, ()))
            if arr.shape != shape:
                raise ValueError(f"{type(self).__name__}.{f.name} must have shape {shape}; got {arr.shape}")
            object.__setattr__(self, f.name, arr)

    def __len__(self) -> int:
        return int(self.t.shape[0])

    def select(self: _S, which: Any) -> _S:
        """A copy keeping the epochs ``which`` (a boolean mask or integer indices)."""
        changes = {
            f.name: getattr(self, f.name)[which]
            for f in dataclasses.fields(self)
            if getattr(self, f.name) is not None
        }
        return dataclasses.replace(self, **changes)


@dataclasses.dataclass(frozen=True, eq=False)
class ImuData(_Series):
    """IMU increments over (t[k-1], t[k]] in the body frame (forward-right-down).

    Attributes:
        t: Time of each sample [s] (GPS seconds of week in KF-GINS files), shape (N,).
        dtheta: Angle increments [rad], shape (N, 3).
        dvel: Velocity increments [m/s], shape (N, 3).
        line: 1-based line of each sample in the file it was read from, shape (N,); None when
            not read from a file (messages then name the time only).
    """

    t: np.ndarray
    dtheta: np.ndarray
    dvel: np.ndarray
    line: np.ndarray | None = None
    _tails: ClassVar = {"dtheta": (3,), "dvel": (3,)}
    _ints: ClassVar = frozenset({"line"})
    _optional: ClassVar = frozenset({"line"})


@dataclasses.dataclass(frozen=True, eq=False)
class GnssData(_Series):
    """GNSS position fixes (and optionally velocities) of the antenna.

    Attributes:
        t: Time [s] (GPS seconds of week), shape (N,).
        lat_rad, lon_rad: Geodetic latitude and longitude [rad], shape (N,).
        h: Ellipsoidal height [m], shape (N,).
        std_ned: Position standard deviations north, east, down [m], shape (N, 3).
        vel_ned: Velocity north, east, down [m/s], shape (N, 3), or None.
        vel_std: Velocity standard deviations [m/s], shape (N, 3), or None (with ``vel_ned``).
    """

    t: np.ndarray
    lat_rad: np.ndarray
    lon_rad: np.ndarray
    h: np.ndarray
    std_ned: np.ndarray
    vel_ned: np.ndarray | None = None
    vel_std: np.ndarray | None = None
    _tails: ClassVar = {"std_ned": (3,), "vel_ned": (3,), "vel_std": (3,)}
    _optional: ClassVar = frozenset({"vel_ned", "vel_std"})

    def __post_init__(self) -> None:
        super().__post_init__()
        if (self.vel_ned is None) != (self.vel_std is None):
            raise ValueError("GnssData: give both vel_ned and vel_std, or neither")


@dataclasses.dataclass(frozen=True, eq=False)
class NavData(_Series):
    """A navigation solution (KF-GINS ``.nav``).

    Attributes:
        week: GPS week (KF-GINS writes 0), shape (N,), int.
        t: GPS seconds of week [s], shape (N,).
        lat_rad, lon_rad: Latitude, longitude [rad]; h: ellipsoidal height [m]; all (N,).
        vel_ned: Velocity north, east, down [m/s], shape (N, 3).
        euler_rad: Attitude [roll, pitch, yaw] [rad] (ZYX, body forward-right-down to NED),
            shape (N, 3).
    """

    week: np.ndarray
    t: np.ndarray
    lat_rad: np.ndarray
    lon_rad: np.ndarray
    h: np.ndarray
    vel_ned: np.ndarray
    euler_rad: np.ndarray
    _tails: ClassVar = {"vel_ned": (3,), "euler_rad": (3,)}
    _ints: ClassVar = frozenset({"week"})


@dataclasses.dataclass(frozen=True, eq=False)
class ImuErrorData(_Series):
    """Estimated IMU errors (KF-GINS ``KF_GINS_IMU_ERR.txt``), SI units.

    Attributes:
        t: Time [s], shape (N,).
        gyr_bias: Gyroscope biases [rad/s]; acc_bias: accelerometer biases [m/s^2];
        gyr_scale, acc_scale: scale-factor errors [unitless]; each (N, 3).
    """

    t: np.ndarray
    gyr_bias: np.ndarray
    acc_bias: np.ndarray
    gyr_scale: np.ndarray
    acc_scale: np.ndarray
    _tails: ClassVar = {k: (3,) for k in ("gyr_bias", "acc_bias", "gyr_scale", "acc_scale")}


@dataclasses.dataclass(frozen=True, eq=False)
class StateStdData(_Series):
    """Standard deviations of the 21 error states (KF-GINS ``KF_GINS_STD.txt``), SI units.

    Attributes:
        t: Time [s], shape (N,).
        pos: Position north, east, down [m]; vel: velocity [m/s]; att: roll, pitch, yaw [rad];
            gyr_bias [rad/s]; acc_bias [m/s^2]; gyr_scale, acc_scale [unitless]; each (N, 3).
    """

    t: np.ndarray
    pos: np.ndarray
    vel: np.ndarray
    att: np.ndarray
    gyr_bias: np.ndarray
    acc_bias: np.ndarray
    gyr_scale: np.ndarray
    acc_scale: np.ndarray
    _tails: ClassVar = {
        k: (3,) for k in ("pos", "vel", "att", "gyr_bias", "acc_bias", "gyr_scale", "acc_scale")
    }


@dataclasses.dataclass(frozen=True, eq=False)
class PosData(_Series):
    """An RTKLIB ``.pos`` solution, converted to SI/radians and north-east-down.

    Attributes:
        week: GPS week, shape (N,), int.
        t: GPS seconds of week [s], shape (N,).
        lat_rad, lon_rad: Latitude, longitude [rad]; h: ellipsoidal height [m]; all (N,).
        q: Solution quality (1 fix, 2 float, 3 SBAS, 4 DGPS, 5 single, 6 PPP), (N,), int.
        ns: Number of satellites, (N,), int.
        std_ned: Standard deviations north, east, down [m] (RTKLIB's sdn, sde, sdu), (N, 3).
        vel_ned: Velocity north, east, down [m/s] (RTKLIB's vn, ve, -vu), (N, 3), or None.
        vel_std: Velocity standard deviations [m/s] (sdvn, sdve, sdvu), (N, 3), or None.
    """

    week: np.ndarray
    t: np.ndarray
    lat_rad: np.ndarray
    lon_rad: np.ndarray
    h: np.ndarray
    q: np.ndarray
    ns: np.ndarray
    std_ned: np.ndarray
    vel_ned: np.ndarray | None = None
    vel_std: np.ndarray | None = None
    _tails: ClassVar = {"std_ned": (3,), "vel_ned": (3,), "vel_std": (3,)}
    _ints: ClassVar = frozenset({"week", "q", "ns"})
    _optional: ClassVar = frozenset({"vel_ned", "vel_std"})
