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
    points = np.asarray(points_km, dtype=float).reshape(-1, 2)
    line = np.asarray(route_km, dtype=float).reshape(-1, 2)
    if len(line) == 1:
        return np.hypot(*(points - line[0]).T)
    a, b = line[:-1], line[1:]
    ab = b - a
    L2 = np.maximum((ab**2).sum(1), 1e-18)
    ap = points[:, None, :] - a[None, :, :]
    t = np.clip((ap * ab[None]).sum(2) / L2[None], 0.0, 1.0)
    d = ap - t[..., None] * ab[None]
    return np.sqrt((d**2).sum(2)).min(1)


def densify_km(route_km, step_km: float) -> np.ndarray:
    """The route's waypoints with points inserted every ``step_km`` at most along each leg."""
    line = np.asarray(route_km, dtype=float).reshape(-1, 2)
    d = np.diff(line, axis=0)
    n = np.maximum(1, np.ceil(np.hypot(d[:, 0], d[:, 1]) / step_km).astype(np.int64))
    leg = np.repeat(np.arange(len(d)), n)
    k = np.arange(1, len(leg) + 1) - np.repeat(np.cumsum(n) - n, n)  # 1 .. n on each leg
    t = k * (1.0 / n[leg])  # (numpy's linspace: k times the step, the last point exactly 1)
    t[k == n[leg]] = 1.0
    return np.vstack([line[:1], line[:-1][leg] + t[:, None] * d[leg]])


def route_distance_km(a_km, b_km, step_km: float = 0.25) -> float:
    """Symmetric Hausdorff distance (km) between two polylines, sampled every ``step_km``."""
    a, b = np.asarray(a_km, dtype=float), np.asarray(b_km, dtype=float)
    return float(max(distance_to_km(densify_km(a, step_km), b).max(), distance_to_km(densify_km(b, step_km), a).max()))


def same_route(a_km, b_km, tol_km: float) -> bool:
    """True when the two routes lie within ``tol_km`` of each other everywhere (their
    :func:`route_distance_km`, sampled every ``tol_km`` / 2, is at most ``tol_km``)."""
    return route_distance_km(a_km, b_km, step_km=max(tol_km / 2.0, 1e-3)) <= tol_km


def distinct(routes: list) -> list:
    """``routes`` without repeats (the same waypoints), in order."""
    out = []
    for P in routes:
        if not any(len(P) == len(Q) and np.array_equal(P, Q) for Q in out):
            out.append(P)
    return out


def distinct_lowest(routes: dict, costs: dict, tol_km: float) -> list:
    """The keys of ``routes`` (key: polyline) whose route does not run within ``tol_km`` of one
    of lower cost (``costs[key]``; ties by key), sorted (:func:`same_route`)."""
    kept = []
    for i in sorted(routes, key=lambda i: (costs[i], i)):
        if not any(same_route(routes[i], routes[j], tol_km) for j in kept):
            kept.append(i)
    return sorted(kept)
