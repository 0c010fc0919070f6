"""WGS-84 Earth model: radii of curvature, normal gravity, Earth and transport rates in NED,
geodetic <-> ECEF.

Sources: NIMA TR8350.2 (2000) Tables 3.1-3.3 and Eq. 4-1 (Somigliana) with the height
correction Eq. 4-3; Groves (2013) Eqs. 2.105-2.106 (radii), 2.112/2.113 (geodetic <-> ECEF),
5.41/5.44 (Earth and transport rates). The radii follow docs/design.md (the paper's text swaps the
names): meridian ``R_M = a (1 - e^2) / (1 - e^2 sin^2 lat)^(3/2)``, prime vertical
``R_N = a / sqrt(1 - e^2 sin^2 lat)``. Positions are ``[lat, lon, h]`` in rad, rad, m.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
from jaxtyping import ArrayLike, Float

__all__ = [
    "WGS84_A",
    "WGS84_F",
    "WGS84_E2",
    "WGS84_B",
    "WGS84_GM",
    "OMEGA_IE",
    "radii",
    "gravity",
    "gravity_ned",
    "omega_ie_n",
    "omega_en_n",
    "geodetic_to_ecef",
    "ecef_to_geodetic",
    "dcm_ecef_from_ned",
    "ned_offset",
    "ned_to_geodetic_offset",
    "EarthTerms",
    "earth_terms",
    "local_earth",
    "local_earth_offsets",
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


@jax.jit
def radii(lat: Scalar) -> tuple[Scalar, Scalar]:
    """``(R_M, R_N)``: meridian and prime-vertical radii of curvature [m] (Groves 2.105-2.106)."""
    s2 = jnp.sin(lat) ** 2
    w = 1.0 - WGS84_E2 * s2
    sw = jnp.sqrt(w)  # w**1.5 as w * sqrt(w): no log/exp
    return WGS84_A * (1.0 - WGS84_E2) / (w * sw), WGS84_A / sw


@jax.jit
def gravity(lat: Scalar, h: Scalar) -> Scalar:
    """Magnitude of WGS-84 normal gravity [m/s^2] at geodetic latitude ``lat`` and height ``h``.

    Somigliana's closed form on the ellipsoid (TR8350.2 Eq. 4-1) times the second-order height
    correction (Eq. 4-3). Its small northward component above the ellipsoid (~1e-6 g per km) is
    neglected, as in KF-GINS.
    """
    s2 = jnp.sin(lat) ** 2
    g0 = _G_EQUATOR * (1.0 + _K_SOMIGLIANA * s2) / jnp.sqrt(1.0 - WGS84_E2 * s2)
    return g0 * (
        1.0 - 2.0 / WGS84_A * (1.0 + WGS84_F + _M - 2.0 * WGS84_F * s2) * h + 3.0 / WGS84_A**2 * h * h
    )


@jax.jit
def gravity_ned(lat: Scalar, h: Scalar) -> Vec3:
    """Normal gravity vector in NED ``[0, 0, g]``."""
    return jnp.stack([jnp.zeros_like(h), jnp.zeros_like(h), gravity(lat, h)])


@jax.jit
def omega_ie_n(lat: Scalar) -> Vec3:
    """Earth rate in NED ``[w cos lat, 0, -w sin lat]`` (Groves 5.41)."""
    return OMEGA_IE * jnp.stack([jnp.cos(lat), jnp.zeros_like(lat), -jnp.sin(lat)])


@jax.jit
def omega_en_n(lat: Scalar, h: Scalar, v_n: Vec3) -> Vec3:
    """Transport rate ``[vE/(RN+h), -vN/(RM+h), -vE tan(lat)/(RN+h)]`` (Groves 5.44)."""
    rm, rn = radii(lat)
    tan_lat = jnp.sin(lat) / jnp.cos(lat)  # shares sin/cos with radii, omega_ie_n, gravity
    return jnp.stack([v_n[1] / (rn + h), -v_n[0] / (rm + h), -v_n[1] * tan_lat / (rn + h)])


@jax.jit
def geodetic_to_ecef(pos: Vec3) -> Vec3:
    """``[lat, lon, h]`` -> ECEF ``[x, y, z]`` [m] (Groves 2.112)."""
    lat, lon, h = pos[0], pos[1], pos[2]
    _, rn = radii(lat)
    cl = jnp.cos(lat)
    return jnp.stack(
        [
            (rn + h) * cl * jnp.cos(lon),
            (rn + h) * cl * jnp.sin(lon),
            (rn * (1.0 - WGS84_E2) + h) * jnp.sin(lat),
        ]
    )


@jax.jit
def ecef_to_geodetic(r: Vec3) -> Vec3:
    """ECEF -> ``[lat, lon, h]``: Bowring's parametric-latitude start, then three Newton-like
    refinements of ``lat = atan2(z + e^2 R_N sin(lat), p)`` with the height from the normal.
    Sub-micrometre from the Earth's centre region to beyond GEO (tested against pymap3d)."""
    x, y, z = r[0], r[1], r[2]
    p = jnp.hypot(x, y)
    lon = jnp.arctan2(y, x)
    ep2 = WGS84_E2 / (1.0 - WGS84_E2)
    beta = jnp.arctan2(z * WGS84_A, p * WGS84_B)
    lat = jnp.arctan2(z + ep2 * WGS84_B * jnp.sin(beta) ** 3, p - WGS84_E2 * WGS84_A * jnp.cos(beta) ** 3)
    for _ in range(3):  # Bowring iterations (fixed count: jit-friendly)
        beta = jnp.arctan2((1.0 - WGS84_F) * jnp.sin(lat), jnp.cos(lat))
        lat = jnp.arctan2(z + ep2 * WGS84_B * jnp.sin(beta) ** 3, p - WGS84_E2 * WGS84_A * jnp.cos(beta) ** 3)
    _, rn = radii(lat)
    sl, cl = jnp.sin(lat), jnp.cos(lat)
    h = p * cl + z * sl - WGS84_A**2 / rn  # exact for any lat (Groves 2.113 variant)
    return jnp.stack([lat, lon, h])


@jax.jit
def dcm_ecef_from_ned(lat: Scalar, lon: Scalar) -> Float[ArrayLike, "3 3"]:
    """``C_n^e``: NED axes at ``(lat, lon)`` expressed in ECEF (Groves 2.150 transposed)."""
    sl, cl, so, co = jnp.sin(lat), jnp.cos(lat), jnp.sin(lon), jnp.cos(lon)
    return jnp.array([[-sl * co, -so, -cl * co], [-sl * so, co, -cl * so], [cl, jnp.zeros_like(cl), -sl]])


@jax.jit
def ned_offset(pos: Vec3, ref: Vec3) -> Vec3:
    """Curvilinear NED offset of ``pos`` from ``ref`` [m]: ``[dlat (RM+h), dlon (RN+h) cos lat,
    -dh]`` with the radii at ``ref`` (the error metric of KF-GINS; exact to first order)."""
    rm, rn = radii(ref[0])
    return jnp.stack(
        [
            (pos[0] - ref[0]) * (rm + ref[2]),
            (pos[1] - ref[1]) * (rn + ref[2]) * jnp.cos(ref[0]),
            -(pos[2] - ref[2]),
        ]
    )


@jax.jit
def ned_to_geodetic_offset(dn: Vec3, ref: Vec3) -> Vec3:
    """Inverse of :func:`ned_offset`: ``ref`` moved by the NED step ``dn`` [m]."""
    rm, rn = radii(ref[0])
    return ref + jnp.stack([dn[0] / (rm + ref[2]), dn[1] / ((rn + ref[2]) * jnp.cos(ref[0])), -dn[2]])


class EarthTerms(NamedTuple):
    """The latitude- and height-dependent terms of one strapdown step at ``(lat, h)``:
    ``sin lat``, ``cos lat``, ``1/(R_M+h)``, ``1/(R_N+h)``, ``tan lat/(R_N+h)``,
    ``1/((R_N+h) cos lat)`` and the normal gravity ``g``."""

    sin: Scalar
    cos: Scalar
    inv_rm_h: Scalar
    inv_rn_h: Scalar
    tan_rn_h: Scalar
    inv_rn_h_cos: Scalar
    g: Scalar


@jax.jit
def earth_terms(lat: Scalar, h: Scalar) -> EarthTerms:
    """:class:`EarthTerms` at ``(lat, h)``, exactly (Groves 2.105-2.106, 5.41, 5.44;
    TR8350.2 Eqs. 4-1, 4-3)."""
    sl, cl = jnp.sin(lat), jnp.cos(lat)
    w = 1.0 - WGS84_E2 * sl * sl
    sw = jnp.sqrt(w)
    rm, rn = WGS84_A * (1.0 - WGS84_E2) / (w * sw), WGS84_A / sw
    inv_rn_h = 1.0 / (rn + h)
    return EarthTerms(
        sin=sl,
        cos=cl,
        inv_rm_h=1.0 / (rm + h),
        inv_rn_h=inv_rn_h,
        tan_rn_h=sl / cl * inv_rn_h,
        inv_rn_h_cos=inv_rn_h / cl,
        g=gravity(lat, h),
    )


def _inv_one_plus(x):
    """``1 / (1 + x)`` for ``|x| << 1`` by its series to ``x^6`` (relative error ``x^7``)."""
    return 1.0 - x * (1.0 - x * (1.0 - x * (1.0 - x * (1.0 - x * (1.0 - x)))))


def _inv_sqrt_one_plus(x):
    """``(1 + x)^(-1/2)`` for ``|x| << 1`` by its series to ``x^4``."""
    return 1.0 - x * (0.5 - x * (0.375 - x * (0.3125 - x * 0.2734375)))


def local_earth(lat0: Scalar, h0: Scalar):
    """``(lat, h) -> EarthTerms`` for points near ``(lat0, h0)``: the sines, square roots and
    divisions of :func:`earth_terms` are taken once at ``(lat0, h0)``; at each point the
    addition theorems (``sin(lat0 + d) = sin lat0 cos d + cos lat0 sin d``) and short series
    in the small offsets (``cos d``, ``sin d`` to ``d^5``; ``(1 + x)^-1``, ``(1 + x)^(-1/2)`` to
    ``x^4`` and ``x^6``) give the terms with multiplies and adds only.

    The relative error is about ``x^5`` with ``x ~ (r / 6.4e6) max(1, tan lat)`` for points
    ``r`` metres away: round-off for sigma points metres or kilometres apart
    (``tests/test_ins_strapdown.py`` checks 1e-15 at 1 km and 1e-12 at 30 km). The sigma-point
    filters evaluate the INS process this way at their points (:meth:`InsProcess.points`).
    """
    terms_d = local_earth_offsets(lat0, h0)

    def terms(lat: Float[ArrayLike, "*N"], h: Float[ArrayLike, "*N"]) -> EarthTerms:
        return terms_d(lat - lat0, h)

    return terms


def local_earth_offsets(lat0: Scalar, h0: Scalar):
    """:func:`local_earth` taking the latitude as its offset ``d = lat - lat0`` from the
    expansion point: ``(d, h) -> EarthTerms``. For a state that holds latitude as an offset
    from a fixed origin (:class:`jaxnav.ins.InsSpace` ``origin``), the offset from the points'
    mean is then a difference of small numbers, exact in float32."""
    s0, c0 = jnp.sin(lat0), jnp.cos(lat0)
    w0 = 1.0 - WGS84_E2 * s0 * s0
    inv_sw0 = 1.0 / jnp.sqrt(w0)
    inv_w0 = inv_sw0 * inv_sw0
    rm0 = WGS84_A * (1.0 - WGS84_E2) * inv_sw0 * inv_w0
    rn0 = WGS84_A * inv_sw0
    inv_dm0, inv_dn0 = 1.0 / (rm0 + h0), 1.0 / (rn0 + h0)
    inv_c0 = 1.0 / c0
    t0 = s0 * inv_c0

    def terms(d: Float[ArrayLike, "*N"], h: Float[ArrayLike, "*N"]) -> EarthTerms:
        d2 = d * d
        cos_d = 1.0 - d2 * (0.5 - d2 / 24.0)
        sin_d = d * (1.0 - d2 * (1.0 / 6.0 - d2 / 120.0))
        sl = s0 * cos_d + c0 * sin_d
        cl = c0 * cos_d - s0 * sin_d
        # w = 1 - e^2 sin^2 lat = w0 (1 + eps)
        eps = WGS84_E2 * (s0 * s0 - sl * sl) * inv_w0
        inv_sw = inv_sw0 * _inv_sqrt_one_plus(eps)
        rn = WGS84_A * inv_sw
        rm = WGS84_A * (1.0 - WGS84_E2) * inv_sw * inv_sw * inv_sw
        inv_rm_h = inv_dm0 * _inv_one_plus((rm - rm0 + (h - h0)) * inv_dm0)
        inv_rn_h = inv_dn0 * _inv_one_plus((rn - rn0 + (h - h0)) * inv_dn0)
        inv_c = inv_c0 * _inv_one_plus((cos_d - 1.0) - t0 * sin_d)  # cos lat = c0 (cos d - t0 sin d)
        s2 = sl * sl
        g0 = _G_EQUATOR * (1.0 + _K_SOMIGLIANA * s2) * inv_sw
        g = g0 * (
            1.0 - 2.0 / WGS84_A * (1.0 + WGS84_F + _M - 2.0 * WGS84_F * s2) * h + 3.0 / WGS84_A**2 * h * h
        )
        return EarthTerms(
            sin=sl,
            cos=cl,
            inv_rm_h=inv_rm_h,
            inv_rn_h=inv_rn_h,
            tan_rn_h=sl * inv_c * inv_rn_h,
            inv_rn_h_cos=inv_rn_h * inv_c,
            g=g,
        )

    return terms
