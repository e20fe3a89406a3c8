"""Geodesy: the scenario's local ENU tangent plane (km) <-> WGS84 latitude/longitude (degrees).

The planner works in km in the East-North-Up tangent plane of the scenario's ``origin``
(the plane touches the WGS84 ellipsoid's normal at the origin, at the origin's height
``alt_m``). Following ``docs/conventions.md``:

* a route point (E, N) is the tangent-plane point (E, N, U = 0); its latitude and longitude
  are those of the *foot of the ellipsoid normal through that point*, i.e. its geodetic
  latitude and longitude (its geodetic height, negative away from the origin because the
  plane rises above the curved ellipsoid, is dropped: altitudes come from the route);
* the inverse takes (lat, lon), finds the point on that ellipsoid normal where U = 0 and
  returns its (E, N): the round trip returns the same (E, N) to well within 1 cm.

Everything goes through ECEF with pyproj, as one PROJ pipeline per origin
(``unitconvert`` deg->rad, ``cart`` geodetic->ECEF on WGS84, ``topocentric`` ECEF->ENU);
no flat-earth approximation. Functions are vectorised over numpy arrays. Transformers are
cached per origin and per thread (pyproj transformers must not be shared across threads).

Units: east/north in km, latitude/longitude in degrees, heights in m.
"""

from __future__ import annotations

import math
import threading
from typing import Any

import numpy as np
from pyproj import Transformer
from pyproj.enums import TransformDirection

from .errors import GeodesyError

#: Tangent-plane points whose ellipsoid normal meets the plane at less than this cosine
#: (about 78 degrees of arc from the origin) are refused by the inverse.
_MIN_NORMAL_COSINE = 0.2

_local = threading.local()


def origin_tuple(origin: Any) -> tuple[float, float, float]:
    """(lat_deg, lon_deg, alt_m) of an origin, checked.

    ``origin`` is a :class:`mavplan.planning.scenario.Origin` (or anything with ``lat_deg``, ``lon_deg``
    and optionally ``alt_m``) or a sequence ``(lat_deg, lon_deg[, alt_m])``. Raises
    :class:`GeodesyError` for NaN or infinite values, ``|lat| > 90`` or ``lon`` outside
    [-180, 180].
    """
    if hasattr(origin, "lat_deg") and hasattr(origin, "lon_deg"):
        values = (origin.lat_deg, origin.lon_deg, getattr(origin, "alt_m", 0.0))
    else:
        try:
            values = tuple(origin)
        except TypeError:
            raise GeodesyError("origin", origin, "must be an Origin or (lat_deg, lon_deg[, alt_m])") from None
        if len(values) == 2:
            values = (values[0], values[1], 0.0)
        if len(values) != 3:
            raise GeodesyError("origin", origin, "must be an Origin or (lat_deg, lon_deg[, alt_m])")
    out = []
    for name, v in zip(("lat_deg", "lon_deg", "alt_m"), values):
        try:
            f = float(v)
        except (TypeError, ValueError):
            raise GeodesyError(f"origin.{name}", v, "must be a number") from None
        if not math.isfinite(f):
            raise GeodesyError(f"origin.{name}", v, "must be finite")
        out.append(f)
    lat, lon, alt = out
    if not -90.0 <= lat <= 90.0:
        raise GeodesyError("origin.lat_deg", lat, "must be within [-90, 90]")
    if not -180.0 <= lon <= 180.0:
        raise GeodesyError("origin.lon_deg", lon, "must be within [-180, 180]")
    return lat, lon, alt


def _pipeline(lat: float, lon: float, alt: float) -> str:
    return (
        "+proj=pipeline"
        " +step +proj=unitconvert +xy_in=deg +xy_out=rad"
        " +step +proj=cart +ellps=WGS84"
        f" +step +proj=topocentric +ellps=WGS84 +lat_0={lat!r} +lon_0={lon!r} +h_0={alt!r}"
    )


def _transformer(origin_t: tuple[float, float, float]) -> Transformer:
    """The geodetic (lon deg, lat deg, h m) -> ENU (m) transformer of an origin, cached per thread."""
    cache = getattr(_local, "cache", None)
    if cache is None:
        cache = _local.cache = {}
    t = cache.get(origin_t)
    if t is None:
        if len(cache) >= 64:  # bounded: replanning may create origins, keep memory flat
            cache.clear()
        t = cache[origin_t] = Transformer.from_pipeline(_pipeline(*origin_t))
    return t


def _finite(name: str, a: np.ndarray) -> None:
    if not np.all(np.isfinite(a)):
        bad = a[~np.isfinite(a)].ravel()[0]
        raise GeodesyError(name, float(bad), "must be finite")


def _out(a: np.ndarray, scalar: bool):
    return float(a) if scalar else a


def enu_km_to_geodetic(east_km, north_km, origin):
    """Latitude and longitude (degrees, WGS84) of the tangent-plane points (E, N, U = 0).

    ``east_km``/``north_km``: km in the ENU frame of ``origin`` (arrays broadcast together).
    Returns ``(lat_deg, lon_deg)``, arrays of the broadcast shape (floats for scalar input):
    the foot of the ellipsoid normal through each point.

    >>> from mavplan.planning.scenario import Origin
    >>> lat, lon = enu_km_to_geodetic(0.0, 0.0, Origin(36.0, 127.0, 0.0))
    >>> round(lat, 9), round(lon, 9)
    (36.0, 127.0)
    """
    o = origin_tuple(origin)
    scalar = np.ndim(east_km) == 0 and np.ndim(north_km) == 0
    e_km, n_km = np.broadcast_arrays(np.asarray(east_km, dtype=float), np.asarray(north_km, dtype=float))
    _finite("east_km", e_km)
    _finite("north_km", n_km)
    e_m = (e_km * 1000.0).ravel()
    n_m = (n_km * 1000.0).ravel()
    lon, lat, _h = _transformer(o).transform(e_m, n_m, np.zeros_like(e_m), direction=TransformDirection.INVERSE)
    lat = np.asarray(lat, dtype=float).reshape(e_km.shape)
    lon = np.asarray(lon, dtype=float).reshape(e_km.shape)
    if not (np.all(np.isfinite(lat)) and np.all(np.isfinite(lon))):
        raise GeodesyError("east_km/north_km", None, "cannot be converted to latitude/longitude")
    return _out(lat, scalar), _out(lon, scalar)


def geodetic_to_enu_km(lat_deg, lon_deg, origin):
    """(E, N) in km of the points where the ellipsoid normals at (lat, lon) meet the tangent plane.

    The inverse of :func:`enu_km_to_geodetic`. ``lat_deg``/``lon_deg``: WGS84 degrees (arrays
    broadcast together). Returns ``(east_km, north_km)`` (floats for scalar input).

    ENU coordinates are affine in ECEF and ECEF is affine in the height along one normal, so
    U is exactly linear in that height: two pyproj evaluations per point (heights 0 and h1)
    give the height where U = 0 and the (E, N) there.
    """
    o = origin_tuple(origin)
    scalar = np.ndim(lat_deg) == 0 and np.ndim(lon_deg) == 0
    lat, lon = np.broadcast_arrays(np.asarray(lat_deg, dtype=float), np.asarray(lon_deg, dtype=float))
    _finite("lat_deg", lat)
    _finite("lon_deg", lon)
    if np.any(np.abs(lat) > 90.0):
        raise GeodesyError("lat_deg", float(lat[np.abs(lat) > 90.0].ravel()[0]), "must be within [-90, 90]")
    if np.any(np.abs(lon) > 180.0):
        raise GeodesyError("lon_deg", float(lon[np.abs(lon) > 180.0].ravel()[0]), "must be within [-180, 180]")
    t = _transformer(o)
    la, lo = lat.ravel(), lon.ravel()
    e0, n0, u0 = (np.asarray(v, dtype=float) for v in t.transform(lo, la, np.zeros_like(la)))
    h1 = 1000.0 - u0  # a second height near the solution, never equal to 0
    e1, n1, u1 = (np.asarray(v, dtype=float) for v in t.transform(lo, la, h1))
    slope = (u1 - u0) / h1  # cosine between the point's normal and the origin's Up
    if not np.all(np.isfinite(slope)) or np.any(slope < _MIN_NORMAL_COSINE):
        raise GeodesyError("lat_deg/lon_deg", None, "too far from the origin for its tangent plane")
    frac = (-u0 / slope) / h1  # where U = 0, as a fraction of the step 0 -> h1
    east_km = ((e0 + frac * (e1 - e0)) / 1000.0).reshape(lat.shape)
    north_km = ((n0 + frac * (n1 - n0)) / 1000.0).reshape(lat.shape)
    return _out(east_km, scalar), _out(north_km, scalar)


def deg_to_e7(deg):
    """Degrees -> integer degE7 as MISSION_ITEM_INT carries them, rounded to nearest (not truncated).

    Scalars give a Python int, arrays an int64 array.

    >>> deg_to_e7(36.12345675), deg_to_e7(-0.00000006)
    (361234568, -1)
    """
    a = np.rint(np.asarray(deg, dtype=float) * 1e7)
    if np.ndim(a) == 0:
        return int(a)
    return a.astype(np.int64)
