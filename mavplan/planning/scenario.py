"""Scenario files: the threat field, the area and the route to plan, read from TOML or JSON.

The schema is documented in ``docs/scenario.md``. Every field is checked; a bad one raises
:class:`mavplan.errors.ScenarioError` naming the field (``threats[3].sigma_km``) and its value.
Unknown keys are rejected so that a typo never silently falls back to a default.

Units: positions and sigma in km in the local ENU frame of ``origin``; altitudes in m;
speed in m/s; angles in degrees.

>>> s = scenario_from_dict({"origin": {"lat_deg": 36.0, "lon_deg": 127.0},
...     "area": {"x_km": [0, 30], "y_km": [0, 30]},
...     "route": {"start_km": [1, 1], "goal_km": [29, 29], "altitude_m": 500},
...     "threats": [{"x_km": 15, "y_km": 15, "sigma_km": 2}]}, name="demo")
>>> s.threat_xy_km.shape, s.route.final_action
((1, 2), 'RTL')
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ScenarioError
from .scenario_fields import (
    MAX_SIGMA_KM,
    check_area_in_plane,
    check_point_in_plane,
    check_range,
    interval,
    number,
    point,
    table,
    threat_id,
)

try:  # Python 3.11+
    import tomllib as _toml
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    import tomli as _toml

AGGREGATIONS = ("independent", "worst")
FINAL_ACTIONS = ("RTL", "LAND", "LOITER")


@dataclass(frozen=True)
class Origin:
    """Origin of the local ENU frame: WGS84 latitude and longitude in degrees, altitude in m."""

    lat_deg: float
    lon_deg: float
    alt_m: float = 0.0


@dataclass(frozen=True)
class Area:
    """The rectangle waypoints must stay in, in km of the ENU frame: (min, max) on each axis."""

    x_km: tuple[float, float]
    y_km: tuple[float, float]

    @property
    def lower_km(self) -> np.ndarray:
        return np.array([self.x_km[0], self.y_km[0]], dtype=float)

    @property
    def upper_km(self) -> np.ndarray:
        return np.array([self.x_km[1], self.y_km[1]], dtype=float)

    def contains(self, p_km) -> bool:
        x, y = float(p_km[0]), float(p_km[1])
        return self.x_km[0] <= x <= self.x_km[1] and self.y_km[0] <= y <= self.y_km[1]


#: The shortest route (km) from start to goal: 1 m (a mission's positions are degE7, about 1 cm).
MIN_ROUTE_KM = 0.001

#: The NAV_TAKEOFF altitude above home (m) when the scenario gives none (at most the cruise altitude).
DEFAULT_TAKEOFF_ALT_M = 30.0


@dataclass(frozen=True)
class Route:
    """What to fly: start and goal in km (ENU), cruise altitude above home in m, and options.

    ``takeoff_alt_m``: the NAV_TAKEOFF's altitude (m above home); None gives
    :attr:`takeoff_altitude_m`'s default. ``airborne``: the route starts in the air (no
    NAV_TAKEOFF); a vehicle that starts on the ground needs one (``docs/conventions.md``).
    ``acceptance_radius_m``: NAV_WAYPOINT acceptance radius (param2), m.
    ``final_action``: what the mission ends with after the goal: RTL, LAND or LOITER.
    Range (km): ``max_length_km``, and ``endurance_s`` (s, with ``speed_m_s``) less
    ``reserve_fraction`` of it; the plan is the most survivable route within the shorter of the
    two (:attr:`length_limit_km`, :mod:`mavplan.planning.range_limit`).
    """

    start_km: tuple[float, float]
    goal_km: tuple[float, float]
    altitude_m: float
    speed_m_s: float | None = None
    takeoff_alt_m: float | None = None
    acceptance_radius_m: float = 50.0
    final_action: str = "RTL"
    airborne: bool = False
    max_length_km: float | None = None
    endurance_s: float | None = None
    reserve_fraction: float = 0.0

    @property
    def length_limit_km(self) -> float | None:
        """The route's length limit (km): ``max_length_km`` and what ``endurance_s`` at
        ``speed_m_s`` flies less the reserve, the shorter; None without either."""
        limits = [] if self.max_length_km is None else [self.max_length_km]
        if self.endurance_s is not None and self.speed_m_s is not None:
            limits.append(self.endurance_s * self.speed_m_s / 1000.0 * (1.0 - self.reserve_fraction))
        return min(limits) if limits else None

    @property
    def takeoff_altitude_m(self) -> float | None:
        """The NAV_TAKEOFF altitude above home (m): ``takeoff_alt_m``, by default the lower of
        :data:`DEFAULT_TAKEOFF_ALT_M` and the cruise altitude; None for an airborne start."""
        if self.airborne:
            return None
        if self.takeoff_alt_m is not None:
            return self.takeoff_alt_m
        return min(DEFAULT_TAKEOFF_ALT_M, self.altitude_m)


@dataclass(frozen=True)
class Threat:
    """A threat site at (x_km, y_km) with kill probability pk_max * exp(-d^2 / (2 sigma_km^2))."""

    x_km: float
    y_km: float
    sigma_km: float
    pk_max: float = 1.0
    id: int | None = None
    #: how well the threat is known: an isotropic error of its position (km, one sigma) and of
    #: its pk_max (one sigma, samples clipped to (0, 1]); :mod:`mavplan.planning.uncertainty`
    position_sigma_km: float = 0.0
    pk_max_sigma: float = 0.0


@dataclass(frozen=True)
class Uncertainty:
    """``[uncertainty]``: how many threat fields to sample to judge a route, and the seed."""

    samples: int
    seed: int = 0


@dataclass(frozen=True)
class Scenario:
    name: str
    origin: Origin
    area: Area
    route: Route
    threats: tuple[Threat, ...] = field(default_factory=tuple)
    aggregation: str = "independent"
    uncertainty: Uncertainty | None = None

    @property
    def threat_xy_km(self) -> np.ndarray:
        """Threat sites as an (M, 2) array in km."""
        if not self.threats:
            return np.zeros((0, 2))
        return np.array([(t.x_km, t.y_km) for t in self.threats], dtype=float)

    @property
    def threat_sigma_km(self) -> np.ndarray:
        return np.array([t.sigma_km for t in self.threats], dtype=float)

    @property
    def threat_pk_max(self) -> np.ndarray:
        return np.array([t.pk_max for t in self.threats], dtype=float)

    def with_threats(self, threats) -> Scenario:
        return replace(self, threats=tuple(threats))

    def with_start(self, start_km) -> Scenario:
        return replace(self, route=replace(self.route, start_km=(float(start_km[0]), float(start_km[1]))))

    def to_dict(self) -> dict[str, Any]:
        """The scenario as the dict a scenario file holds (JSON-ready, round-trips)."""
        route = {
            "start_km": list(self.route.start_km),
            "goal_km": list(self.route.goal_km),
            "altitude_m": self.route.altitude_m,
            "acceptance_radius_m": self.route.acceptance_radius_m,
            "final_action": self.route.final_action,
        }
        if self.route.speed_m_s is not None:
            route["speed_m_s"] = self.route.speed_m_s
        if self.route.takeoff_alt_m is not None:
            route["takeoff_alt_m"] = self.route.takeoff_alt_m
        if self.route.airborne:
            route["airborne"] = True
        for key in ("max_length_km", "endurance_s"):
            if getattr(self.route, key) is not None:
                route[key] = getattr(self.route, key)
        if self.route.reserve_fraction:
            route["reserve_fraction"] = self.route.reserve_fraction
        threats = []
        for t in self.threats:
            d = {"x_km": t.x_km, "y_km": t.y_km, "sigma_km": t.sigma_km, "pk_max": t.pk_max}
            if t.id is not None:
                d["id"] = t.id
            for key in ("position_sigma_km", "pk_max_sigma"):
                if getattr(t, key):
                    d[key] = getattr(t, key)
            threats.append(d)
        extra = {}
        if self.uncertainty is not None:
            extra["uncertainty"] = {"samples": self.uncertainty.samples, "seed": self.uncertainty.seed}
        return {
            "name": self.name,
            "aggregation": self.aggregation,
            "origin": {"lat_deg": self.origin.lat_deg, "lon_deg": self.origin.lon_deg, "alt_m": self.origin.alt_m},
            "area": {"x_km": list(self.area.x_km), "y_km": list(self.area.y_km)},
            "route": route,
            "threats": threats,
            **extra,
        }


# --------------------------------------------------------------------------- reading


def load_scenario(path: str | Path) -> Scenario:
    """Read a scenario from a ``.toml`` or ``.json`` file (by suffix; TOML otherwise)."""
    p = Path(path)
    try:
        raw = p.read_bytes()
    except OSError as e:
        raise ScenarioError("scenario", str(p), f"cannot read file: {e.strerror or e}") from None
    kind = "JSON" if p.suffix.lower() == ".json" else "TOML"
    try:
        text = raw.decode("utf-8")
        data = json.loads(text, parse_int=_json_int) if kind == "JSON" else _toml.loads(text)
    except UnicodeDecodeError as e:
        raise ScenarioError(str(p), None, f"not UTF-8 text ({e})") from None
    except json.JSONDecodeError as e:
        raise ScenarioError(f"{p}: line {e.lineno} column {e.colno}", None, f"malformed JSON: {e.msg}") from None
    except _toml.TOMLDecodeError as e:
        raise ScenarioError(str(p), None, f"malformed TOML: {e}") from None
    except RecursionError:
        raise ScenarioError(str(p), None, f"malformed {kind} (nesting too deep)") from None
    except ValueError as e:  # an integer of thousands of digits (Python's int conversion limit)
        raise ScenarioError(str(p), None, f"malformed {kind}: {e}") from None
    try:
        return scenario_from_dict(data, name=p.stem)
    except RecursionError:
        raise ScenarioError(str(p), None, f"malformed {kind} (nesting too deep)") from None


def _json_int(text: str):
    """JSON integers: beyond 18 digits as floats (no scenario field needs more, and Python
    refuses to convert integers of thousands of digits)."""
    return int(text) if len(text.lstrip("-")) <= 18 else float(text)


def scenario_from_dict(data: Any, name: str = "scenario") -> Scenario:
    """Validate a parsed scenario mapping and build a :class:`Scenario`."""
    top = table(
        data,
        "scenario",
        required=("origin", "area", "route"),
        optional=("name", "aggregation", "threats", "uncertainty"),
    )
    sc_name = top.get("name", name)
    if not isinstance(sc_name, str) or not sc_name:
        raise ScenarioError("name", sc_name, "must be a non-empty string")
    aggregation = top.get("aggregation", "independent")
    if aggregation not in AGGREGATIONS:
        raise ScenarioError("aggregation", aggregation, f"must be one of {', '.join(AGGREGATIONS)}")

    o = table(top["origin"], "origin", required=("lat_deg", "lon_deg"), optional=("alt_m",))
    origin = Origin(
        lat_deg=number(o, "lat_deg", "origin", lo=-90.0, hi=90.0),
        lon_deg=number(o, "lon_deg", "origin", lo=-180.0, hi=180.0),
        alt_m=number(o, "alt_m", "origin", default=0.0, lo=-1000.0, hi=100_000.0),
    )

    a = table(top["area"], "area", required=("x_km", "y_km"))
    area = Area(x_km=interval(a, "x_km", "area"), y_km=interval(a, "y_km", "area"))
    check_area_in_plane(area.x_km, area.y_km)

    r = table(
        top["route"],
        "route",
        required=("start_km", "goal_km", "altitude_m"),
        optional=(
            "speed_m_s",
            "takeoff_alt_m",
            "acceptance_radius_m",
            "final_action",
            "airborne",
            "max_length_km",
            "endurance_s",
            "reserve_fraction",
        ),  # fmt: skip
    )
    start = point(r, "start_km", "route")
    goal = point(r, "goal_km", "route")
    for key, p in (("start_km", start), ("goal_km", goal)):
        if not area.contains(p):
            raise ScenarioError(
                f"route.{key}", list(p), f"lies outside the area x_km={list(area.x_km)}, y_km={list(area.y_km)}"
            )
    if math.hypot(goal[0] - start[0], goal[1] - start[1]) < MIN_ROUTE_KM:
        raise ScenarioError(
            "route.goal_km", list(goal), f"must be at least {MIN_ROUTE_KM * 1000:g} m from route.start_km {list(start)}"
        )
    final_action = r.get("final_action", "RTL")
    if not isinstance(final_action, str) or final_action.upper() not in FINAL_ACTIONS:
        raise ScenarioError("route.final_action", final_action, f"must be one of {', '.join(FINAL_ACTIONS)}")
    airborne = r.get("airborne", False)
    if not isinstance(airborne, bool):
        raise ScenarioError("route.airborne", airborne, "must be true or false")
    if airborne and "takeoff_alt_m" in r:
        raise ScenarioError(
            "route.takeoff_alt_m", r["takeoff_alt_m"], "an airborne route (route.airborne = true) has no takeoff"
        )
    route = Route(
        start_km=start,
        goal_km=goal,
        altitude_m=number(r, "altitude_m", "route", lo=0.0, lo_open=True, hi=100_000.0),
        speed_m_s=number(r, "speed_m_s", "route", default=None, lo=0.0, lo_open=True, hi=1000.0),
        takeoff_alt_m=number(r, "takeoff_alt_m", "route", default=None, lo=0.0, lo_open=True, hi=100_000.0),
        acceptance_radius_m=number(r, "acceptance_radius_m", "route", default=50.0, lo=0.0, hi=100_000.0),
        final_action=final_action.upper(),
        airborne=airborne,
        max_length_km=number(r, "max_length_km", "route", default=None, lo=0.0, lo_open=True, hi=1e6),
        endurance_s=number(r, "endurance_s", "route", default=None, lo=0.0, lo_open=True, hi=1e7),
        reserve_fraction=number(r, "reserve_fraction", "route", default=0.0, lo=0.0, hi=0.9),
    )
    check_range(route)

    raw_threats = top.get("threats", [])
    if not isinstance(raw_threats, list):
        raise ScenarioError("threats", type(raw_threats).__name__, "must be a list of tables ([[threats]])")
    threats, ids = [], {}
    for i, t in enumerate(raw_threats):
        where = f"threats[{i}]"
        tt = table(
            t,
            where,
            required=("x_km", "y_km", "sigma_km"),
            optional=("pk_max", "id", "position_sigma_km", "pk_max_sigma"),
        )
        threat = Threat(
            x_km=number(tt, "x_km", where),
            y_km=number(tt, "y_km", where),
            sigma_km=number(tt, "sigma_km", where, lo=0.0, lo_open=True, hi=MAX_SIGMA_KM),
            pk_max=number(tt, "pk_max", where, default=1.0, lo=0.0, lo_open=True, hi=1.0),
            id=threat_id(tt, i, ids),
            position_sigma_km=number(tt, "position_sigma_km", where, default=0.0, lo=0.0, hi=MAX_SIGMA_KM),
            pk_max_sigma=number(tt, "pk_max_sigma", where, default=0.0, lo=0.0, hi=1.0),
        )
        check_point_in_plane(where, threat.x_km, threat.y_km)
        threats.append(threat)
    return Scenario(
        name=sc_name,
        origin=origin,
        area=area,
        route=route,
        threats=tuple(threats),
        aggregation=aggregation,
        uncertainty=uncertainty_of(top.get("uncertainty")),
    )


def uncertainty_of(raw) -> Uncertainty | None:
    """``[uncertainty] samples = N (1 .. 100000), seed = S (0 .. 2**53, default 0)``."""
    if raw is None:
        return None
    u = table(raw, "uncertainty", required=("samples",), optional=("seed",))
    samples = number(u, "samples", "uncertainty", lo=1, hi=100_000)
    seed = number(u, "seed", "uncertainty", default=0, lo=0, hi=2**53)
    for key, v in (("samples", samples), ("seed", seed)):
        if v != int(v):
            raise ScenarioError(f"uncertainty.{key}", v, "must be a whole number")
    return Uncertainty(int(samples), int(seed))
