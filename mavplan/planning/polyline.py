"""Lengths and points along a route given as a polyline of waypoints (ENU km, shape (n, 2)).

>>> route_km = [[0.0, 0.0], [3.0, 0.0], [3.0, 4.0]]
>>> length_km(route_km)
7.0
>>> point_at_km(route_km, 5.0).tolist()
[3.0, 2.0]
>>> point_at_km(route_km, 99.0).tolist()  # clamped to the ends
[3.0, 4.0]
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
