"""Mission files: QGC WPL 110 ``.waypoints``, QGroundControl ``.plan``, ``.geojson``.

The format is picked from the file's suffix (case-insensitive). Every file is written
atomically (:func:`mavplan.atomic.write_atomic`) and can be read back; a mission read from
any of them is in the *file layout*, home at seq 0 (see :mod:`mavplan.missionfiles.model`).

>>> sorted(SUFFIXES)
['.geojson', '.plan', '.waypoints']
"""

from __future__ import annotations

from dataclasses import fields
from pathlib import Path

from ..errors import InputError
from ..mission.builder import build_mission
from ..mission.flavour import LAYOUTS, Flavour
from ..mission.items import Mission
from ..planning.threat_model import DEFAULT_FENCE_PK
from . import geojson, qgcplan, waypoints
from .model import FenceCircle, FencePolygon, MissionFile, circles_from_scenario

_READERS = {".waypoints": waypoints.read_waypoints, ".plan": qgcplan.read_plan, ".geojson": geojson.read_geojson}
_WRITERS = {".waypoints": waypoints.write_waypoints, ".plan": qgcplan.write_plan, ".geojson": geojson.write_geojson}
SUFFIXES = tuple(_READERS)


def suffix_of(path: str | Path, field: str = "file") -> str:
    """The mission-file suffix of ``path``; InputError naming the suffix when it is not one."""
    s = Path(path).suffix.lower()
    if s not in _READERS:
        raise InputError(field, str(path), f"unknown mission file suffix {s or '(none)'!r}: use {', '.join(SUFFIXES)}")
    return s


def read_mission_file(path: str | Path) -> MissionFile:
    """Read a mission file of any supported format (by suffix), with its fence and settings."""
    return _READERS[suffix_of(path)](path)


def read_mission(path: str | Path) -> Mission:
    """The mission of a mission file (file layout: home at seq 0).

    Raises :class:`mavplan.errors.MissionFileError` naming the line (.waypoints) or the key
    (.plan, .geojson) of a problem, :class:`mavplan.errors.InputError` for an unknown suffix.
    """
    return read_mission_file(path).mission


def write_mission_file(path: str | Path, mf: MissionFile) -> Path:
    """Write ``mf`` in the format of ``path``'s suffix; returns the path."""
    return _WRITERS[suffix_of(path)](path, mf)


def write_mission(path: str | Path, mission: Mission, scenario=None, **context) -> Path:
    """Write ``mission`` (file layout: home at seq 0) to ``path`` in the format of its suffix.

    ``context`` takes the other :class:`MissionFile` fields (``flavour``, ``circles``,
    ``polygons``, ``rally``, ``cruise_speed_m_s``, ``hover_speed_m_s``, ``vehicle_type``,
    ``name``, ``origin``). With ``scenario``, its threats become the fence's exclusion circles
    (unless ``circles`` is given), its name the file's name, its route speed the cruise speed
    and its origin the frame the GeoJSON threat circles are drawn in.
    """
    allowed = {f.name for f in fields(MissionFile)} - {"mission"}
    unknown = sorted(set(context) - allowed)
    if unknown:
        raise TypeError(f"write_mission() got unexpected keyword argument {unknown[0]!r}")
    if scenario is not None:
        context.setdefault("circles", circles_from_scenario(scenario, DEFAULT_FENCE_PK))
        context.setdefault("name", scenario.name)
        context.setdefault("cruise_speed_m_s", scenario.route.speed_m_s)
        context.setdefault("origin", (scenario.origin.lat_deg, scenario.origin.lon_deg, scenario.origin.alt_m))
    return write_mission_file(path, MissionFile(mission=mission, **context))


def export_route(path: str | Path, scenario, route_km, flavour: Flavour | str = Flavour.ARDUPILOT) -> Path:
    """Build the mission of a planned route and write it in the format of ``path``'s suffix.

    ``route_km``: (N, 2) km in the scenario's ENU frame, start and goal included. The file
    holds the file layout (home at seq 0, the items of :func:`mavplan.mission.builder.build_mission`
    in the ArduPilot flavour); ``flavour`` is recorded where the format has a place for it (the
    .plan ``firmwareType``, the GeoJSON ``mavplan.flavour``). The fence is every threat as an
    exclusion circle at kill probability :data:`mavplan.planning.threat_model.DEFAULT_FENCE_PK` (0.05).
    An unknown suffix is an InputError naming it (checked before anything is built).
    """
    suffix_of(path, "output")
    flavour = Flavour.parse(flavour, allowed=LAYOUTS)
    mission = build_mission(route_km, scenario, Flavour.ARDUPILOT)
    return write_mission(path, mission, scenario=scenario, flavour=flavour)


__all__ = [
    "SUFFIXES",
    "FenceCircle",
    "FencePolygon",
    "MissionFile",
    "export_route",
    "read_mission",
    "read_mission_file",
    "suffix_of",
    "write_mission",
    "write_mission_file",
]
