"""WGS-84 Earth model: radii of curvature, normal gravity, Earth and transport rates in NED,
geodetic <-> ECEF.

Sources: NIMA TR8350.2 (2000) Tables 3.1-3.3 and Eq. 4-1 (Somigliana) with the height
correction Eq. 4-3; Groves (2013) Eqs. 2.105-2.106 (radii), 2.112/2.113 (geodetic <-> ECEF),
5.41/5.44 (Earth and transport rates). The radii follow docs/design.md (the paper's text swaps the
names): meridian ``R_M = a (1 - e^2) / (1 - e^2 sin^2 lat)^(3/2)``, prime vertical
``R_N = a / sqrt(1 - e^2 sin^2 lat)``. Positions are ``[lat, lon, h]`` in rad, rad, m.
"""

from __future__ import annotations

import jax.numpy as jnp
from jaxtyping import ArrayLike, Float

__all__ = [
    "WGS84_A", "WGS84_F", "WGS84_E2", "WGS84_B", "WGS84_GM", "OMEGA_IE", "radii", "gravity",
    "gravity_ned", "omega_ie_n", "omega_en_n", "geodetic_to_ecef", "ecef_to_geodetic",
    "dcm_ecef_from_ned", "ned_offset", "ned_to_geodetic_offset",
]

WGS84_A = 6378137.0  # semi-major axis [m]
WGS84_F = 1.0 / 298.257223563  # flattening
WGS84_E2 = WGS84_F * (2.0 - WGS84_F)  # first eccentricity squared
WGS84_B = WGS84_A * (1.0 - WGS84_F)  # semi-minor axis [m]
WGS84_GM = 3.986004418e14  # gravitational constant [m^3/s^2]
OMEGA_IE = 7.292115e-5  # Earth rotation rate [rad/s]
_G_EQUATOR = 9.7803253359  # normal gravity at the equator [m/s^2]
_G_POLE = 9.8321849378  # normal gravity at the poles [m/s^2]
_K_SOMIGLIANA = WGS84_B * _G_POLE / (WGS84_A * _G_EQUATOR) - 1.0
_M = OMEGA_IE**2 * WGS84_A**2 * WGS84_B / WGS84_GM

Vec3 = Float[ArrayLike, "3"]
Scalar = Float[ArrayLike, ""]


def radii(lat: Scalar) -> tuple[Scalar, Scalar]:
    """``(R_M, R_N)``: meridian and prime-vertical radii of curvature [m] (Groves 2.105-2.106)."""
    s2 = jnp.sin(lat) ** 2
    w = 1.0 - WGS84_E2 * s2
    sw = jnp.sqrt(w)  # w**1.5 as w * sqrt(w): no log/exp
    return WGS84_A * (1.0 - WGS84_E2) / (w * sw), WGS84_A / sw


def gravity(lat: Scalar, h: Scalar) -> Scalar:
    """Magnitude of WGS-84 normal gravity [m/s^2] at geodetic latitude ``lat`` and height ``h``.

    Somigliana's closed form on the ellipsoid (TR8350.2 Eq. 4-1) times the second-order height
    correction (Eq. 4-3). Its small northward component above the ellipsoid (~1e-6 g per km) is
    neglected, as in KF-GINS.
    """
    s2 = jnp.sin(lat) ** 2
    g0 = _G_EQUATOR * (1.0 + _K_SOMIGLIANA * s2) / jnp.sqrt(1.0 - WGS84_E2 * s2)
    return g0 * (1.0 - 2.0 / WGS84_A * (1.0 + WGS84_F + _M - 2.0 * WGS84_F * s2) * h
                 + 3.0 / WGS84_A**2 * h * h)


def gravity_ned(lat: Scalar, h: Scalar) -> Vec3:
    """Normal gravity vector in NED ``[0, 0, g]``."""
    return jnp.stack([jnp.zeros_like(h), jnp.zeros_like(h), gravity(lat, h)])


def omega_ie_n(lat: Scalar) -> Vec3:
    """Earth rate in NED ``[w cos lat, 0, -w sin lat]`` (Groves 5.41)."""
    return OMEGA_IE * jnp.stack([jnp.cos(lat), jnp.zeros_like(lat), -jnp.sin(lat)])


def omega_en_n(lat: Scalar, h: Scalar, v_n: Vec3) -> Vec3:
    """Transport rate ``[vE/(RN+h), -vN/(RM+h), -vE tan(lat)/(RN+h)]`` (Groves 5.44)."""
    rm, rn = radii(lat)
    tan_lat = jnp.sin(lat) / jnp.cos(lat)  # shares sin/cos with radii, omega_ie_n, gravity
    return jnp.stack([v_n[1] / (rn + h), -v_n[0] / (rm + h), -v_n[1] * tan_lat / (rn + h)])


def geodetic_to_ecef(pos: Vec3) -> Vec3:
    """``[lat, lon, h]`` -> ECEF ``[x, y, z]`` [m] (Groves 2.112)."""
    lat, lon, h = pos[0], pos[1], pos[2]
    _, rn = radii(lat)
    cl = jnp.cos(lat)
    return jnp.stack([(rn + h) * cl * jnp.cos(lon), (rn + h) * cl * jnp.sin(lon),
                      (rn * (1.0 - WGS84_E2) + h) * jnp.sin(lat)])


def ecef_to_geodetic(r: Vec3) -> Vec3:
    """ECEF -> ``[lat, lon, h]``: Bowring's parametric-latitude start, then three Newton-like
    refinements of ``lat = atan2(z + e^2 R_N sin(lat), p)`` with the height from the normal.
    Sub-micrometre from the Earth's centre region to beyond GEO (tested against pymap3d)."""
    x, y, z = r[0], r[1], r[2]
    p = jnp.hypot(x, y)
    lon = jnp.arctan2(y, x)
    ep2 = WGS84_E2 / (1.0 - WGS84_E2)
    beta = jnp.arctan2(z * WGS84_A, p * WGS84_B)
    lat = jnp.arctan2(z + ep2 * WGS84_B * jnp.sin(beta) ** 3,
                      p - WGS84_E2 * WGS84_A * jnp.cos(beta) ** 3)
    for _ in range(3):  # Bowring iterations (fixed count: jit-friendly)
        beta = jnp.arctan2((1.0 - WGS84_F) * jnp.sin(lat), jnp.cos(lat))
        lat = jnp.arctan2(z + ep2 * WGS84_B * jnp.sin(beta) ** 3,
                          p - WGS84_E2 * WGS84_A * jnp.cos(beta) ** 3)
    _, rn = radii(lat)
    sl, cl = jnp.sin(lat), jnp.cos(lat)
    h = p * cl + z * sl - WGS84_A**2 / rn  # exact for any lat (Groves 2.113 variant)
    return jnp.stack([lat, lon, h])


def dcm_ecef_from_ned(lat: Scalar, lon: Scalar) -> Float[ArrayLike, "3 3"]:
    """``C_n^e``: NED axes at ``(lat, lon)`` expressed in ECEF (Groves 2.150 transposed)."""
    sl, cl, so, co = jnp.sin(lat), jnp.cos(lat), jnp.sin(lon), jnp.cos(lon)
    return jnp.array([[-sl * co, -so, -cl * co], [-sl * so, co, -cl * so], [cl, jnp.zeros_like(cl), -sl]])


def ned_offset(pos: Vec3, ref: Vec3) -> Vec3:
    """Curvilinear NED offset of ``pos`` from ``ref`` [m]: ``[dlat (RM+h), dlon (RN+h) cos lat,
    -dh]`` with the radii at ``ref`` (the error metric of KF-GINS; exact to first order)."""
    rm, rn = radii(ref[0])
    return jnp.stack([(pos[0] - ref[0]) * (rm + ref[2]),
                      (pos[1] - ref[1]) * (rn + ref[2]) * jnp.cos(ref[0]),
                      -(pos[2] - ref[2])])


def ned_to_geodetic_offset(dn: Vec3, ref: Vec3) -> Vec3:
    """Inverse of :func:`ned_offset`: ``ref`` moved by the NED step ``dn`` [m]."""
    rm, rn = radii(ref[0])
    return ref + jnp.stack([dn[0] / (rm + ref[2]), dn[1] / ((rn + ref[2]) * jnp.cos(ref[0])), -dn[2]])
