"""The checks of a scenario's fields: tables of known keys, numbers in range, points, intervals,
and the reach of the tangent plane. Each failure is a :class:`mavplan.errors.ScenarioError`
naming the field (``route.altitude_m``, ``threats[3].sigma_km``) and the value.

The planner measures distances in the ENU tangent plane of the scenario's origin, and a route
point becomes a latitude and longitude as the foot of the ellipsoid normal through it. Away
from the origin, planar distances grow longer than the geodesic ones: for a point at planar
distance d from the origin the geodesic is shorter by about d^3 / (3 R^2), and the plane's
scale there is off by about d^2 / R^2 (R the Earth's radius). :data:`MAX_PLANE_RADIUS_KM` is
how far the area's corners and the threats may lie from the origin: within it the planar
distance from the origin is within 1% of the geodesic (0.83% at 1000 km, WGS84, every latitude
and bearing) and short distances near the edge within 2.5% (``tests/test_scenario_limits.py``
measures both with pyproj's Geod). ``docs/scenario.md`` has the table.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from ..errors import ScenarioError

#: How far (km) the area's farthest corner and every threat may lie from the origin.
MAX_PLANE_RADIUS_KM = 1000.0
#: A threat's largest sigma (km): the model is a plane's, and its fence circle (about 2.45
#: sigma) must be a radius a FENCE item's float32 param1 can carry (in m).
MAX_SIGMA_KM = 10_000.0
#: Threat ids travel as THREAT.threat_id, a uint32.
MAX_THREAT_ID = 2**32 - 1


def table(value: Any, where: str, required: tuple = (), optional: tuple = ()) -> Mapping:
    if not isinstance(value, Mapping):
        raise ScenarioError(where, type(value).__name__, "must be a table of keys")
    unknown = sorted(set(value) - set(required) - set(optional), key=str)
    if unknown:
        raise ScenarioError(
            f"{where}.{unknown[0]}" if where != "scenario" else str(unknown[0]),
            None,
            f"unknown key (allowed: {', '.join(required + optional)})",
        )
    for k in required:
        if k not in value:
            raise ScenarioError(f"{where}.{k}" if where != "scenario" else k, None, "is required")
    return value


MISSING = object()


def _finite_float(v: Any) -> float | None:
    """``v`` as a finite float, or None (also for an integer too large for a float)."""
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        return None
    try:
        f = float(v)
    except OverflowError:
        return None
    return f if math.isfinite(f) else None


def number(
    t: Mapping,
    key: str,
    where: str,
    default: Any = MISSING,
    lo: float | None = None,
    hi: float | None = None,
    lo_open: bool = False,
) -> Any:
    name = f"{where}.{key}"
    if key not in t:
        if default is MISSING:
            raise ScenarioError(name, None, "is required")
        return default
    v = t[key]
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ScenarioError(name, v, "must be a number")
    f = _finite_float(v)
    if f is None:
        raise ScenarioError(name, v, "must be finite")
    if lo is not None and (f < lo or (lo_open and f == lo)):
        raise ScenarioError(
            name, f, f"must be {'>' if lo_open else '>='} {lo:g}" + (f" and <= {hi:g}" if hi is not None else "")
        )
    if hi is not None and f > hi:
        raise ScenarioError(name, f, f"must be <= {hi:g}")
    return f


def point(t: Mapping, key: str, where: str) -> tuple[float, float]:
    name = f"{where}.{key}"
    v = t[key]
    if not isinstance(v, (list, tuple)) or len(v) != 2:
        raise ScenarioError(name, v, "must be a pair of numbers [x, y]")
    out = []
    for i, c in enumerate(v):
        f = _finite_float(c)
        if f is None:
            raise ScenarioError(f"{name}[{i}]", c, "must be a finite number")
        out.append(f)
    return (out[0], out[1])


def interval(t: Mapping, key: str, where: str) -> tuple[float, float]:
    lo, hi = point(t, key, where)
    if not hi > lo:
        raise ScenarioError(f"{where}.{key}", [lo, hi], "must be [min, max] with max > min")
    return (lo, hi)


def _plane_reason(d_km: float) -> str:
    return (
        f"lies {d_km:.0f} km from the origin; the planner's tangent plane is used within "
        f"{MAX_PLANE_RADIUS_KM:g} km of the origin, where its distances are within "
        "1% of the geodesic: move the origin or split the area (docs/scenario.md)"
    )


def check_area_in_plane(x_km: tuple[float, float], y_km: tuple[float, float]) -> None:
    """The area's farthest corner within :data:`MAX_PLANE_RADIUS_KM` of the origin."""
    d = math.hypot(max(abs(x_km[0]), abs(x_km[1])), max(abs(y_km[0]), abs(y_km[1])))
    if d > MAX_PLANE_RADIUS_KM:
        raise ScenarioError("area", {"x_km": list(x_km), "y_km": list(y_km)}, f"its farthest corner {_plane_reason(d)}")


def check_point_in_plane(where: str, x_km: float, y_km: float) -> None:
    d = math.hypot(x_km, y_km)
    if d > MAX_PLANE_RADIUS_KM:
        raise ScenarioError(where, [x_km, y_km], _plane_reason(d))


def threat_id(tt: Mapping, index: int, seen: dict) -> int | None:
    """The optional ``id`` of ``threats[index]``: an integer in 0 .. 2^32 - 1 (THREAT.threat_id),
    not the id of an earlier threat (``seen``: id -> index, updated)."""
    where = f"threats[{index}]"
    tid = tt.get("id")
    if tid is None:
        return None
    if isinstance(tid, bool) or not isinstance(tid, int):
        raise ScenarioError(f"{where}.id", tid, "must be an integer")
    if not 0 <= tid <= MAX_THREAT_ID:
        raise ScenarioError(f"{where}.id", tid, f"must be in 0 .. {MAX_THREAT_ID} (THREAT.threat_id is a uint32)")
    if tid in seen:
        raise ScenarioError(f"{where}.id", tid, f"is the id of threats[{seen[tid]}] too: threat ids must be unique")
    seen[tid] = index
    return tid


def check_range(route) -> None:
    """A range limit must leave the straight line from start to goal (ScenarioError naming the
    field and both numbers); an endurance needs a speed."""
    if route.endurance_s is not None and route.speed_m_s is None:
        raise ScenarioError("route.endurance_s", route.endurance_s, "needs route.speed_m_s to give a range")
    limit = route.length_limit_km
    direct = math.hypot(route.goal_km[0] - route.start_km[0], route.goal_km[1] - route.start_km[1])
    if limit is not None and limit < direct:
        key = "max_length_km" if route.max_length_km == limit else "endurance_s"
        raise ScenarioError(
            f"route.{key}",
            getattr(route, key),
            f"allows {limit:.3f} km, shorter than the straight line from start to goal ({direct:.3f} km)",
        )
