"""Geodesy against closed-form WGS84 equations written here (not pyproj)."""

import math

import numpy as np
import pytest

from mavplan import geo
from mavplan.errors import GeodesyError
from mavplan.planning.scenario import Origin

A = 6378137.0
F = 1.0 / 298.257223563
E2 = F * (2.0 - F)
B = A * (1.0 - F)
EP2 = (A * A - B * B) / (B * B)

ORIGINS = [
    Origin(36.0, 127.0, 0.0),
    Origin(-33.9, 151.2, 50.0),
    Origin(61.5, -150.0, 1000.0),
    Origin(0.0, 179.9, 0.0),
    Origin(88.5, 10.0, 0.0),
    Origin(-45.0, -60.0, -20.0),
]


def ecef(lat_deg, lon_deg, h_m):
    """Closed-form geodetic -> ECEF on WGS84."""
    phi, lam = np.radians(lat_deg), np.radians(lon_deg)
    n = A / np.sqrt(1.0 - E2 * np.sin(phi) ** 2)
    return np.stack(
        [
            (n + h_m) * np.cos(phi) * np.cos(lam),
            (n + h_m) * np.cos(phi) * np.sin(lam),
            (n * (1.0 - E2) + h_m) * np.sin(phi),
        ],
        axis=-1,
    )


def normal(lat_deg, lon_deg):
    phi, lam = np.radians(lat_deg), np.radians(lon_deg)
    return np.stack([np.cos(phi) * np.cos(lam), np.cos(phi) * np.sin(lam), np.sin(phi)], axis=-1)


def enu_basis(o):
    phi, lam = math.radians(o.lat_deg), math.radians(o.lon_deg)
    e = np.array([-math.sin(lam), math.cos(lam), 0.0])
    n = np.array([-math.sin(phi) * math.cos(lam), -math.sin(phi) * math.sin(lam), math.cos(phi)])
    u = np.array([math.cos(phi) * math.cos(lam), math.cos(phi) * math.sin(lam), math.sin(phi)])
    return e, n, u


def ecef_to_geodetic(p):
    """Heikkinen's closed-form ECEF -> geodetic (lat, lon in degrees)."""
    x, y, z = p[..., 0], p[..., 1], p[..., 2]
    r = np.hypot(x, y)
    f54 = 54.0 * B * B * z * z
    g = r * r + (1.0 - E2) * z * z - E2 * (A * A - B * B)
    c = E2 * E2 * f54 * r * r / g**3
    s = np.cbrt(1.0 + c + np.sqrt(c * c + 2.0 * c))
    k = s + 1.0 + 1.0 / s
    pp = f54 / (3.0 * k * k * g * g)
    q = np.sqrt(1.0 + 2.0 * E2 * E2 * pp)
    r0 = -(pp * E2 * r) / (1.0 + q) + np.sqrt(
        0.5 * A * A * (1.0 + 1.0 / q) - pp * (1.0 - E2) * z * z / (q * (1.0 + q)) - 0.5 * pp * r * r
    )
    v = np.sqrt((r - E2 * r0) ** 2 + (1.0 - E2) * z * z)
    z0 = B * B * z / (A * v)
    return np.degrees(np.arctan((z + EP2 * z0) / r)), np.degrees(np.arctan2(y, x))


def points_km(rng, n=200, radius_km=400.0):
    ang = rng.uniform(0, 2 * np.pi, n)
    rad = radius_km * np.sqrt(rng.uniform(0, 1, n))
    e, nn = rad * np.cos(ang), rad * np.sin(ang)
    # always include the far corners at exactly 400 km
    k = np.array([400.0, -400.0, 0.0, 0.0, 282.842712, -282.842712])
    m = np.array([0.0, 0.0, 400.0, -400.0, 282.842712, 282.842712])
    return np.concatenate([e, k]), np.concatenate([nn, m])


def metres_between(lat1, lon1, lat2, lon2):
    dlon = (np.asarray(lon1) - np.asarray(lon2) + 180.0) % 360.0 - 180.0
    return np.hypot(np.radians(lat1 - lat2) * 6.4e6, np.radians(dlon) * 6.4e6 * np.cos(np.radians(lat1)))


@pytest.mark.parametrize("o", ORIGINS, ids=lambda o: f"{o.lat_deg},{o.lon_deg}")
def test_enu_to_geodetic_is_the_foot_of_the_normal(o):
    rng = np.random.default_rng(1)
    e_km, n_km = points_km(rng)
    lat, lon = geo.enu_km_to_geodetic(e_km, n_km, o)
    ue, un, _ = enu_basis(o)
    origin_ecef = ecef(o.lat_deg, o.lon_deg, o.alt_m)
    p = origin_ecef + np.outer(e_km * 1000.0, ue) + np.outer(n_km * 1000.0, un)
    # 1) p lies on the ellipsoid normal through (lat, lon): distance to that line < 1 cm
    foot = ecef(lat, lon, 0.0)
    nrm = normal(lat, lon)
    d = p - foot
    off_line = d - np.sum(d * nrm, axis=1)[:, None] * nrm
    assert np.max(np.linalg.norm(off_line, axis=1)) < 0.01
    # 2) and the closed-form inverse of p gives the same lat/lon within 1 cm on the ground
    lat_ref, lon_ref = ecef_to_geodetic(p)
    assert np.max(metres_between(lat, lon, lat_ref, lon_ref)) < 0.01


@pytest.mark.parametrize("o", ORIGINS, ids=lambda o: f"{o.lat_deg},{o.lon_deg}")
def test_geodetic_to_enu_against_closed_form(o):
    rng = np.random.default_rng(2)
    # positions spread over about +-3.5 degrees (up to ~400 km) around the origin
    lat = np.clip(o.lat_deg + rng.uniform(-3.5, 3.5, 300), -89.9, 89.9)
    dlon = rng.uniform(-3.5, 3.5, 300) * min(1.0 / max(math.cos(math.radians(o.lat_deg)), 1e-6), 20.0)
    lon = (o.lon_deg + dlon + 180.0) % 360.0 - 180.0
    ue, un, uu = enu_basis(o)
    origin_ecef = ecef(o.lat_deg, o.lon_deg, o.alt_m)
    foot = ecef(lat, lon, 0.0)
    nrm = normal(lat, lon)
    t = -((foot - origin_ecef) @ uu) / (nrm @ uu)  # height along the normal where U = 0
    p = foot + t[:, None] * nrm
    e_ref, n_ref = (p - origin_ecef) @ ue / 1000.0, (p - origin_ecef) @ un / 1000.0
    e_km, n_km = geo.geodetic_to_enu_km(lat, lon, o)
    assert np.max(np.hypot(e_km - e_ref, n_km - n_ref)) * 1000.0 < 0.01


@pytest.mark.parametrize("o", ORIGINS, ids=lambda o: f"{o.lat_deg},{o.lon_deg}")
def test_round_trip_within_1cm_at_400km(o):
    e_km, n_km = points_km(np.random.default_rng(3))
    lat, lon = geo.enu_km_to_geodetic(e_km, n_km, o)
    e2, n2 = geo.geodetic_to_enu_km(lat, lon, o)
    assert np.max(np.hypot(e2 - e_km, n2 - n_km)) * 1e5 < 1.0  # cm
    # through degE7 (what the wire carries): rounding costs at most ~0.8 cm
    e3, n3 = geo.geodetic_to_enu_km(geo.deg_to_e7(lat) / 1e7, geo.deg_to_e7(lon) / 1e7, o)
    assert np.max(np.hypot(e3 - e_km, n3 - n_km)) * 1e5 < 1.0


def test_known_values_and_shapes():
    o = Origin(36.0, 127.0, 0.0)
    lat, lon = geo.enu_km_to_geodetic(0.0, 0.0, o)
    assert isinstance(lat, float) and abs(lat - 36.0) < 1e-12 and abs(lon - 127.0) < 1e-12
    # due north stays on the meridian, due east moves east at nearly the same latitude
    lat_n, lon_n = geo.enu_km_to_geodetic(0.0, 100.0, o)
    assert lat_n > 36.8 and abs(lon_n - 127.0) < 1e-9
    lat_e, lon_e = geo.enu_km_to_geodetic(100.0, 0.0, o)
    assert lon_e > 128.0 and abs(lat_e - 36.0) < 0.05
    e = np.arange(12.0).reshape(3, 4)
    la, lo = geo.enu_km_to_geodetic(e, 2.0 * e, (36.0, 127.0))
    assert la.shape == (3, 4) and lo.shape == (3, 4)
    ee, nn = geo.geodetic_to_enu_km(la, lo, (36.0, 127.0, 0.0))
    assert ee.shape == (3, 4) and np.allclose(ee, e, atol=1e-8) and np.allclose(nn, 2 * e, atol=1e-8)


def test_transformer_cached_per_origin():
    t1 = geo._transformer(geo.origin_tuple(Origin(10.0, 20.0, 5.0)))
    t2 = geo._transformer(geo.origin_tuple((10.0, 20.0, 5.0)))
    t3 = geo._transformer(geo.origin_tuple((10.0, 20.0, 6.0)))
    assert t1 is t2 and t1 is not t3


def test_deg_to_e7_rounds_not_truncates():
    assert geo.deg_to_e7(36.00000008) == 360000001
    assert geo.deg_to_e7(-36.00000008) == -360000001
    assert list(geo.deg_to_e7(np.array([0.00000004, 0.00000006, -0.00000006]))) == [0, 1, -1]


@pytest.mark.parametrize(
    "origin, field",
    [
        (Origin(float("nan"), 127.0, 0.0), "origin.lat_deg"),
        (Origin(36.0, float("nan"), 0.0), "origin.lon_deg"),
        (Origin(91.0, 127.0, 0.0), "origin.lat_deg"),
        (Origin(-90.5, 127.0, 0.0), "origin.lat_deg"),
        (Origin(36.0, 180.5, 0.0), "origin.lon_deg"),
        (Origin(36.0, -181.0, 0.0), "origin.lon_deg"),
        (Origin(36.0, 127.0, float("inf")), "origin.alt_m"),
        ((36.0,), "origin"),
        ("north", "origin"),
        (("north", 127.0), "origin.lat_deg"),
    ],
)
def test_invalid_origin_is_a_clear_error(origin, field):
    with pytest.raises(GeodesyError) as ei:
        geo.enu_km_to_geodetic(1.0, 1.0, origin)
    assert ei.value.field == field
    with pytest.raises(GeodesyError):
        geo.geodetic_to_enu_km(36.0, 127.0, origin)


def test_invalid_coordinates_are_clear_errors():
    o = Origin(36.0, 127.0, 0.0)
    with pytest.raises(GeodesyError, match="east_km"):
        geo.enu_km_to_geodetic([1.0, float("nan")], [0.0, 0.0], o)
    with pytest.raises(GeodesyError, match="lat_deg"):
        geo.geodetic_to_enu_km(95.0, 127.0, o)
    with pytest.raises(GeodesyError, match="too far"):
        geo.geodetic_to_enu_km(-36.0, -53.0, o)  # the antipode has no point on the tangent plane
