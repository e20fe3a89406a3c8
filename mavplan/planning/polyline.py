"""Lengths and points along a route given as a polyline of waypoints (ENU km, shape (n, 2)).

>>> route_km = [[0.0, 0.0], [3.0, 0.0], [3.0, 4.0]]
>>> length_km(route_km)
7.0
>>> point_at_km(route_km, 5.0).tolist()
[3.0, 2.0]
>>> point_at_km(route_km, 99.0).tolist()  # clamped to the ends
[3.0, 4.0]
>>> same_route(route_km, [[0.0, 0.0], [3.0, 0.5], [3.0, 4.0]], 1.0)
True
"""

from __future__ import annotations

import numpy as np


def leg_lengths_km(route_km) -> np.ndarray:
    """The length of each leg (km), shape (n - 1,)."""
    r = np.asarray(route_km, dtype=float)
    return np.hypot(*np.diff(r, axis=0).T)


def length_km(route_km) -> float:
    """The route's length (km)."""
    return float(leg_lengths_km(route_km).sum())


def point_at_km(route_km, dist_km: float) -> np.ndarray:
    """The point ``dist_km`` along the route from its first waypoint (ENU km, shape (2,)),
    clamped to its ends."""
    r = np.asarray(route_km, dtype=float)
    if len(r) < 2:
        raise ValueError(f"route_km: a route needs at least 2 waypoints, got {len(r)}")
    seg = leg_lengths_km(r)
    cum = np.r_[0.0, np.cumsum(seg)]
    d = float(np.clip(dist_km, 0.0, cum[-1]))
    i = min(int(np.searchsorted(cum, d, side="right")) - 1, len(seg) - 1)
    return r[i] + (r[i + 1] - r[i]) * (d - cum[i]) / max(seg[i], 1e-12)


def point_at_fraction(route_km, fraction: float) -> np.ndarray:
    """The point ``fraction`` (0 to 1) of the way along the route (ENU km, shape (2,))."""
    return point_at_km(route_km, fraction * length_km(route_km))


def distance_to_km(points_km, route_km) -> np.ndarray:
    """Each point's distance (km) to the route (the nearest point of any leg), shape (m,)."""
    p = np.asarray(points_km, dtype=float).reshape(-1, 1, 2)
    r = np.asarray(route_km, dtype=float)
    a, e = r[:-1][None], np.diff(r, axis=0)[None]
    L2 = np.maximum((e * e).sum(-1), 1e-300)
    t = np.clip(((p - a) * e).sum(-1) / L2, 0.0, 1.0)
    return np.hypot(*(p - a - t[..., None] * e).transpose(2, 0, 1)).min(axis=1)


def same_route(a_km, b_km, tol_km: float) -> bool:
    """Whether two routes run within ``tol_km`` of each other all along (the Hausdorff distance
    of the polylines, from points every ``tol_km`` / 2 along each, is at most ``tol_km``)."""

    def samples(r):
        cum = np.r_[0.0, np.cumsum(leg_lengths_km(r))]
        d = np.linspace(0.0, cum[-1], max(2, int(np.ceil(2.0 * cum[-1] / tol_km)) + 1))
        return np.c_[np.interp(d, cum, r[:, 0]), np.interp(d, cum, r[:, 1])]

    a, b = np.asarray(a_km, dtype=float), np.asarray(b_km, dtype=float)
    return bool(distance_to_km(samples(a), b).max() <= tol_km and distance_to_km(samples(b), a).max() <= tol_km)
