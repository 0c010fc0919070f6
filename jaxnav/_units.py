"""Unit factors between the KF-GINS file units and SI/radians (multiply a file value by these).

The factors are those of KF-GINS's ``loadConfig`` and ``writeNavResult``/``writeSTD``
(i2Nav-WHU/KF-GINS, ``src/kf_gins.cpp``).
"""

import math

#: 1 degree in radians.
DEG = math.pi / 180.0
#: 1 deg/h in rad/s (gyroscope bias).
DEG_PER_H = DEG / 3600.0
#: 1 deg/sqrt(h) in rad/sqrt(s) (angular random walk): sqrt(3600 s) = 60 sqrt(s).
DEG_PER_SQRT_H = DEG / 60.0
#: 1 (m/s)/sqrt(h) in (m/s)/sqrt(s) (velocity random walk).
MPS_PER_SQRT_H = 1.0 / 60.0
#: 1 mGal in m/s^2 (accelerometer bias).
MGAL = 1e-5
#: 1 ppm, unitless (scale factors).
PPM = 1e-6
#: 1 hour in seconds (correlation time).
HOUR = 3600.0
#: Standard gravity in m/s^2 (CGPM 1901), for accelerations given in g.
STANDARD_GRAVITY = 9.80665
#: Seconds in a GPS week.
WEEK = 604800.0
#: 1 milli-g in m/s^2.
MG = STANDARD_GRAVITY * 1e-3
