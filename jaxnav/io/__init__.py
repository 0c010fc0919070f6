"""File formats: KF-GINS text files and YAML configuration, RTKLIB ``.pos`` and TIMETAG, raw
rtklibexplorer IMU CSV, generic IMU CSV; rates to increments (mounting, resampling).

Everything in memory is SI and radians; files keep their own units (KF-GINS: degrees,
deg/h, mGal, ppm, ...). Pure NumPy and PyYAML. Readers raise ``FileNotFoundError`` for a
missing file and ``ValueError`` naming the file, the 1-based line and the column (and what was
expected) for a malformed one; writers write a temporary file next to the target and rename it
(:func:`atomic_write`), so a failed write never leaves a partial file.

Sources: i2Nav-WHU/KF-GINS (``README.md`` section 2.2, ``src/kf_gins.cpp``,
``src/fileio/*.h``), i2Nav-WHU/OB_GINS (outage keys), RTKLIB manual appendix B
(``.pos`` output).
"""

from .._units import STANDARD_GRAVITY
from ._atomic import atomic_write
from ._config import FILTERS, ImuNoise, NavConfig, NavConfigSI
from ._config_io import load_config, write_config
from ._csv import read_imu_csv
from ._kfgins import read_gnss_text, read_imu_text, write_gnss_text, write_imu_text
from ._kfgins_out import (
    read_imu_error,
    read_nav,
    read_state_std,
    write_imu_error,
    write_nav,
    write_state_std,
)
from ._resample import increments_from_rates, integrate_rates, mount_dcm
from ._rtklib import (
    gpst_to_week_sow,
    pos_to_gnss,
    read_rtklib_pos,
    select_fixed,
    write_gnss_text_from_pos,
)
from ._tag import RawImu, TimeTag, read_rtklib_imu_csv, read_timetag
from ._types import GnssData, ImuData, ImuErrorData, NavData, PosData, StateStdData

__all__ = [
    "FILTERS",
    "STANDARD_GRAVITY",
    "GnssData",
    "ImuData",
    "ImuErrorData",
    "ImuNoise",
    "NavConfig",
    "NavConfigSI",
    "NavData",
    "PosData",
    "RawImu",
    "StateStdData",
    "TimeTag",
    "atomic_write",
    "gpst_to_week_sow",
    "increments_from_rates",
    "integrate_rates",
    "load_config",
    "mount_dcm",
    "pos_to_gnss",
    "read_gnss_text",
    "read_imu_csv",
    "read_imu_error",
    "read_imu_text",
    "read_nav",
    "read_rtklib_imu_csv",
    "read_rtklib_pos",
    "read_state_std",
    "read_timetag",
    "select_fixed",
    "write_config",
    "write_gnss_text",
    "write_gnss_text_from_pos",
    "write_imu_error",
    "write_imu_text",
    "write_nav",
    "write_state_std",
]
