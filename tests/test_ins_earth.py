"""WGS-84 Earth model against published values and pymap3d."""

import jax
import jax.numpy as jnp
import numpy as np
import pymap3d
import pytest

import jaxnav  # noqa: F401  (x64)
from jaxnav import ins


def test_normal_gravity_published_values():
    # NIMA TR8350.2 Table 3.4: equator 9.7803253359, pole 9.8321849378 m/s^2.
    assert abs(float(ins.gravity(0.0, 0.0)) - 9.7803253359) < 1e-10
    assert abs(float(ins.gravity(jnp.pi / 2, 0.0)) - 9.8321849378) < 1e-9
    # Free-air gradient about -3.086e-6 s^-2 at the equator (TR8350.2 Eq. 4-3).
    grad = jax.grad(lambda h: ins.gravity(0.0, h))(0.0)
    assert abs(float(grad) + 3.0877e-6) < 2e-9
    # Somigliana with TR8350.2's published constants k = 0.00193185265241, e^2 = 0.00669437999013.
    for lat in (0.3, np.pi / 4, 1.2):
        s2 = np.sin(lat) ** 2
        g = 9.7803253359 * (1 + 0.00193185265241 * s2) / np.sqrt(1 - 0.00669437999013 * s2)
        assert abs(float(ins.gravity(lat, 0.0)) - g) < 1e-10


def test_radii_definitions():
    lat = 0.7
    rm, rn = ins.radii(lat)
    e2, a = ins.WGS84_E2, ins.WGS84_A
    w = 1 - e2 * np.sin(lat) ** 2
    np.testing.assert_allclose(float(rm), a * (1 - e2) / w**1.5, rtol=1e-15)
    np.testing.assert_allclose(float(rn), a / np.sqrt(w), rtol=1e-15)
    assert float(rm) < float(rn)  # meridian radius is the smaller one except at the poles
    # R_M is the derivative of the meridian arc length: d(arc)/dlat via ECEF z/x-distances.
    f = lambda lat: ins.geodetic_to_ecef(jnp.array([lat, 0.0, 0.0]))
    dr = jax.jacfwd(f)(lat)
    np.testing.assert_allclose(float(jnp.linalg.norm(dr)), float(rm), rtol=1e-12)


@pytest.mark.parametrize("seed", range(3))
def test_geodetic_ecef_against_pymap3d(seed):
    rng = np.random.default_rng(seed)
    for _ in range(20):
        lat, lon = rng.uniform(-89.9, 89.9), rng.uniform(-180, 180)
        h = rng.uniform(-500, 5e5)
        x = np.asarray(ins.geodetic_to_ecef(jnp.array([np.radians(lat), np.radians(lon), h])))
        np.testing.assert_allclose(x, pymap3d.geodetic2ecef(lat, lon, h), rtol=0, atol=1e-6)
        back = np.asarray(ins.ecef_to_geodetic(jnp.asarray(x)))
        ref = pymap3d.ecef2geodetic(*x)
        # The round trip is exact; pymap3d's own iteration is good to ~1e-8 deg.
        np.testing.assert_allclose(np.degrees(back[:2]), [lat, lon], rtol=0, atol=1e-12)
        np.testing.assert_allclose(np.degrees(back[:2]), ref[:2], rtol=0, atol=2e-8)
        assert abs(back[2] - h) < 1e-6 and abs(back[2] - ref[2]) < 1e-3


def test_earth_and_transport_rate():
    lat, h = 0.5, 100.0
    w = np.asarray(ins.omega_ie_n(lat))
    np.testing.assert_allclose(np.linalg.norm(w), ins.OMEGA_IE, rtol=1e-15)
    v = jnp.array([10.0, 20.0, -1.0])
    rm, rn = ins.radii(lat)
    np.testing.assert_allclose(
        np.asarray(ins.omega_en_n(lat, h, v)),
        [20.0 / (rn + h), -10.0 / (rm + h), -20.0 * np.tan(lat) / (rn + h)],
    )


def test_ned_frame_and_offsets():
    ref = jnp.array([0.6, -1.9, 250.0])
    C = np.asarray(ins.dcm_ecef_from_ned(ref[0], ref[1]))
    np.testing.assert_allclose(C.T @ C, np.eye(3), atol=1e-15)
    # A small NED step maps to ECEF through C_n^e (pymap3d's ned2ecef is the reference).
    dn = np.array([3.0, -4.0, 1.5])
    p = ins.ned_to_geodetic_offset(jnp.asarray(dn), ref)
    x = np.asarray(ins.geodetic_to_ecef(p))
    lat0, lon0 = np.degrees(float(ref[0])), np.degrees(float(ref[1]))
    np.testing.assert_allclose(x, pymap3d.ned2ecef(*dn, lat0, lon0, 250.0), atol=2e-6)
    np.testing.assert_allclose(np.asarray(ins.ned_offset(p, ref)), dn, atol=1e-9)
