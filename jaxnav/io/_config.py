"""The KF-GINS YAML configuration as a frozen dataclass, in the file's units and in SI.

Schema: i2Nav-WHU/KF-GINS ``dataset/kf-gins.yaml`` and ``loadConfig`` in ``src/kf_gins.cpp``;
the GNSS-outage keys of i2Nav-WHU/OB_GINS ``config/ob_gins.yaml``; plus jaxnav's own keys
``filter`` and ``gnssstd`` and the raw-data keys (``imuformat``, ``imutag``, ``imutimeoffset``,
``imumount``, ``imuresample``, ``gnssformat``, ``gnssdecimate``, ``gnssfloat``, ``initalign``),
whose defaults keep KF-GINS behaviour. Reading and writing: :mod:`jaxnav.io._config_io`.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any, TypeVar

import numpy as np

from .._units import DEG, DEG_PER_H, DEG_PER_SQRT_H, HOUR, MGAL, MPS_PER_SQRT_H, PPM

__all__ = ["FILTERS", "IMU_FORMATS", "GNSS_FORMATS", "ImuNoise", "NavConfig", "NavConfigSI"]

Vec3 = tuple[float, float, float]
#: Values of the ``filter`` key.
FILTERS = ("ekf", "ckf", "ackf", "ukf", "aukf")
#: Values of ``imuformat``: KF-GINS IMU text, or a raw rtklibexplorer CSV with its TIMETAG file.
IMU_FORMATS = ("kfgins", "rtklib-csv")
#: Values of ``gnssformat``: KF-GINS GNSS text, or an RTKLIB ``.pos`` solution.
GNSS_FORMATS = ("kfgins", "rtklib-pos")
_ZERO3: Vec3 = (0.0, 0.0, 0.0)


def _vec3(value: Any) -> Vec3:
    a, b, c = (float(v) for v in value)
    return (a, b, c)


def _si(value: Any, unit: float | np.ndarray = 1.0) -> np.ndarray:
    return np.asarray(value, dtype=np.float64) * unit


_R = TypeVar("_R", bound="_Replace")


class _Replace:
    def replace(self: _R, **changes: Any) -> _R:
        """A copy with some fields changed (:func:`dataclasses.replace`)."""
        return dataclasses.replace(self, **changes)


@dataclasses.dataclass(frozen=True, kw_only=True)
class ImuNoise(_Replace):
    """The ``imunoise`` block, in the file's units (one value per IMU axis x, y, z).

    Attributes:
        arw: Angle random walk [deg/sqrt(h)].
        vrw: Velocity random walk [m/s/sqrt(h)].
        gbstd: Gyroscope bias standard deviation (first-order Gauss-Markov) [deg/h].
        abstd: Accelerometer bias standard deviation [mGal].
        gsstd: Gyroscope scale-factor standard deviation [ppm].
        asstd: Accelerometer scale-factor standard deviation [ppm].
        corrtime: Correlation time of the Gauss-Markov processes [h].
    """

    arw: Vec3
    vrw: Vec3
    gbstd: Vec3
    abstd: Vec3
    gsstd: Vec3
    asstd: Vec3
    corrtime: float

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            object.__setattr__(self, f.name, float(value) if f.name == "corrtime" else _vec3(value))


#: Keys of the initial IMU-error std and the ``imunoise`` entry each defaults to (as KF-GINS).
STD_DEFAULTS = {"initbgstd": "gbstd", "initbastd": "abstd", "initsgstd": "gsstd",
                "initsastd": "asstd"}


@dataclasses.dataclass(frozen=True, kw_only=True)
class NavConfig(_Replace):
    """A KF-GINS configuration, field names and units as in the YAML file.

    Paths are as given (``load_config`` makes them absolute). ``initbgstd``, ``initbastd``,
    ``initsgstd`` and ``initsastd`` left as None take the value of ``imunoise.gbstd``,
    ``abstd``, ``gsstd`` and ``asstd`` (as in KF-GINS), filled in at construction; note that a
    later ``replace(imunoise=...)`` keeps the filled values. :meth:`si` converts to SI.

    Attributes:
        imupath, gnsspath: IMU and GNSS text files (no gnsspath: pure INS). outputpath: folder
            for the results.
        imudatalen: Columns of the IMU file (>= 7; only the first 7 are used).
        imudatarate: IMU data rate [Hz].
        starttime, endtime: Processing interval [s of GPS week]; endtime -1: to the end.
        initpos: [latitude deg, longitude deg, height m]. initvel: [vN, vE, vD] [m/s].
        initatt: [roll, pitch, yaw] [deg]. All three may be None only with ``initalign``.
        initgyrbias [deg/h], initaccbias [mGal], initgyrscale [ppm], initaccscale [ppm]:
            initial IMU errors (default 0).
        initposstd [m, N E D], initvelstd [m/s], initattstd [deg], initbgstd [deg/h],
            initbastd [mGal], initsgstd [ppm], initsastd [ppm]: initial standard deviations.
        imunoise: The IMU noise model.
        antlever: GNSS antenna lever arm in the IMU frame (forward, right, down) [m].
        isuseoutage, outagetime, outagelen, outageperiod: Simulated GNSS outages (OB_GINS):
            from SOW ``outagetime``, ``outagelen`` s without GNSS every ``outageperiod`` s.
        filter: jaxnav's filter: one of ekf, ckf, ackf, ukf, aukf.
        gnssstd: [N, E, D] [m]; if given, replaces the GNSS file's per-epoch std.
        imuformat: ``kfgins`` (KF-GINS text, default) or ``rtklib-csv`` (raw rtklibexplorer CSV
            in g and deg/s with an RTKLIB TIMETAG file; :func:`jaxnav.io.read_rtklib_imu_csv`).
        imutag: The TIMETAG file of an ``rtklib-csv`` log (default: imupath + ".tag").
        imutimeoffset: Seconds added to the IMU times (``rtklib-csv``; default 0).
        imumount: [roll, pitch, yaw] [deg] of the body frame relative to the IMU axes
            (:func:`jaxnav.io.mount_dcm`; ``rtklib-csv``; default: IMU axes are body axes).
        imuresample: Resample the IMU to this rate [Hz] by integrating (``rtklib-csv``;
            default: increments between the raw samples).
        gnssformat: ``kfgins`` (default) or ``rtklib-pos`` (RTKLIB ``.pos``).
        gnssdecimate: Use every n-th epoch of the solution's rate grid (``rtklib-pos``;
            default 1); the others are held back for :mod:`jaxnav.nav` evaluation.
        gnssfloat: Also use float (Q=2) epochs with their own std (``rtklib-pos``; default
            False: fixed only).
        initalign: Compute initpos/initvel/initatt (and initgyrbias) at starttime from the data:
            levelling on the static start, heading from GNSS velocity
            (:func:`jaxnav.nav._align.align_static_heading`, :mod:`jaxnav._app_data`).
    """

    imupath: Path
    outputpath: Path
    gnsspath: Path | None = None
    imudatalen: int = 7
    imudatarate: float
    starttime: float
    endtime: float = -1.0
    initpos: Vec3 | None = None
    initvel: Vec3 | None = None
    initatt: Vec3 | None = None
    initgyrbias: Vec3 = _ZERO3
    initaccbias: Vec3 = _ZERO3
    initgyrscale: Vec3 = _ZERO3
    initaccscale: Vec3 = _ZERO3
    initposstd: Vec3
    initvelstd: Vec3
    initattstd: Vec3
    initbgstd: Vec3 | None = None
    initbastd: Vec3 | None = None
    initsgstd: Vec3 | None = None
    initsastd: Vec3 | None = None
    imunoise: ImuNoise
    antlever: Vec3
    isuseoutage: bool = False
    outagetime: float = 0.0
    outagelen: float = 0.0
    outageperiod: float = 0.0
    filter: str = "ackf"
    gnssstd: Vec3 | None = None
    imuformat: str = "kfgins"
    imutag: Path | None = None
    imutimeoffset: float = 0.0
    imumount: Vec3 | None = None
    imuresample: float | None = None
    gnssformat: str = "kfgins"
    gnssdecimate: int = 1
    gnssfloat: bool = False
    initalign: bool = False

    def __post_init__(self) -> None:
        if self.filter not in FILTERS:
            raise ValueError(f"NavConfig.filter must be one of {', '.join(FILTERS)}; "
                             f"got {self.filter!r}")
        for key, allowed in (("imuformat", IMU_FORMATS), ("gnssformat", GNSS_FORMATS)):
            if getattr(self, key) not in allowed:
                raise ValueError(f"NavConfig.{key} must be one of {', '.join(allowed)}; "
                                 f"got {getattr(self, key)!r}")
        missing = [k for k in ("initpos", "initvel", "initatt") if getattr(self, k) is None]
        if missing and not self.initalign:
            raise ValueError(f"NavConfig: {', '.join(missing)} must be given unless initalign "
                             "is true")
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if f.name in STD_DEFAULTS and value is None:
                value = getattr(self.imunoise, STD_DEFAULTS[f.name])
            if value is None or f.name in ("imunoise", "filter", "isuseoutage", "imuformat",
                                           "gnssformat", "gnssfloat", "initalign"):
                continue
            if f.name.endswith("path") or f.name == "imutag":
                value = Path(value)
            elif f.name in ("imudatalen", "gnssdecimate"):
                value = int(value)
            elif isinstance(value, (list, tuple, np.ndarray)):
                value = _vec3(value)
            else:
                value = float(value)
            object.__setattr__(self, f.name, value)

    def si(self) -> NavConfigSI:
        """This configuration in SI units and radians (conversions of KF-GINS ``loadConfig``)."""
        v, n = _si, self.imunoise
        return NavConfigSI(
            imupath=self.imupath, gnsspath=self.gnsspath, outputpath=self.outputpath,
            imudatalen=self.imudatalen, imudatarate=self.imudatarate, starttime=self.starttime,
            endtime=math.inf if self.endtime == -1 else self.endtime,
            initpos=None if self.initpos is None else v(self.initpos, np.array([DEG, DEG, 1.0])),
            initvel=None if self.initvel is None else v(self.initvel),
            initatt=None if self.initatt is None else v(self.initatt, DEG),
            initgyrbias=v(self.initgyrbias, DEG_PER_H),
            initaccbias=v(self.initaccbias, MGAL), initgyrscale=v(self.initgyrscale, PPM),
            initaccscale=v(self.initaccscale, PPM), initposstd=v(self.initposstd),
            initvelstd=v(self.initvelstd), initattstd=v(self.initattstd, DEG),
            initbgstd=v(self.initbgstd, DEG_PER_H), initbastd=v(self.initbastd, MGAL),
            initsgstd=v(self.initsgstd, PPM), initsastd=v(self.initsastd, PPM),
            arw=v(n.arw, DEG_PER_SQRT_H), vrw=v(n.vrw, MPS_PER_SQRT_H), gbstd=v(n.gbstd, DEG_PER_H),
            abstd=v(n.abstd, MGAL), gsstd=v(n.gsstd, PPM), asstd=v(n.asstd, PPM),
            corrtime=n.corrtime * HOUR, antlever=v(self.antlever), isuseoutage=self.isuseoutage,
            outagetime=self.outagetime, outagelen=self.outagelen, outageperiod=self.outageperiod,
            filter=self.filter, gnssstd=None if self.gnssstd is None else v(self.gnssstd),
            imuformat=self.imuformat, imutag=self.imutag, imutimeoffset=self.imutimeoffset,
            imumount=None if self.imumount is None else np.asarray(self.imumount, dtype=np.float64),
            imuresample=self.imuresample, gnssformat=self.gnssformat,
            gnssdecimate=self.gnssdecimate, gnssfloat=self.gnssfloat, initalign=self.initalign,
        )


@dataclasses.dataclass(frozen=True, kw_only=True, eq=False)
class NavConfigSI:
    """A :class:`NavConfig` in SI units and radians (same names, ``imunoise`` flattened).

    Vectors are float64 arrays of shape (3,). Units: initpos [rad, rad, m]; initvel [m/s];
    initatt [rad]; initgyrbias [rad/s]; initaccbias [m/s^2]; initgyrscale, initaccscale [-];
    initposstd [m]; initvelstd [m/s]; initattstd [rad]; initbgstd [rad/s]; initbastd [m/s^2];
    initsgstd, initsastd [-]; arw [rad/sqrt(s)]; vrw [m/s/sqrt(s)]; gbstd [rad/s];
    abstd [m/s^2]; gsstd, asstd [-]; corrtime [s]; antlever [m]; times [s]; imudatarate [Hz].
    ``endtime`` is ``math.inf`` for "to the end" (-1 in the file). ``imumount`` stays in
    degrees (the input of :func:`jaxnav.io.mount_dcm`); initpos/initvel/initatt are None when
    ``initalign`` left them to be computed.
    """

    imupath: Path
    gnsspath: Path | None
    outputpath: Path
    imudatalen: int
    imudatarate: float
    starttime: float
    endtime: float
    initpos: np.ndarray | None
    initvel: np.ndarray | None
    initatt: np.ndarray | None
    initgyrbias: np.ndarray
    initaccbias: np.ndarray
    initgyrscale: np.ndarray
    initaccscale: np.ndarray
    initposstd: np.ndarray
    initvelstd: np.ndarray
    initattstd: np.ndarray
    initbgstd: np.ndarray
    initbastd: np.ndarray
    initsgstd: np.ndarray
    initsastd: np.ndarray
    arw: np.ndarray
    vrw: np.ndarray
    gbstd: np.ndarray
    abstd: np.ndarray
    gsstd: np.ndarray
    asstd: np.ndarray
    corrtime: float
    antlever: np.ndarray
    isuseoutage: bool
    outagetime: float
    outagelen: float
    outageperiod: float
    filter: str
    gnssstd: np.ndarray | None
    imuformat: str = "kfgins"
    imutag: Path | None = None
    imutimeoffset: float = 0.0
    imumount: np.ndarray | None = None
    imuresample: float | None = None
    gnssformat: str = "kfgins"
    gnssdecimate: int = 1
    gnssfloat: bool = False
    initalign: bool = False
