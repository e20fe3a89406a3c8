"""QGroundControl ``.plan`` files (JSON), written so that QGroundControl's ``PlanMasterController``
and MAVSDK's ``MissionRaw::import_qgroundcontrol_mission`` both load them.

What the two importers require (read from their sources), and what is written:

* top level: ``fileType`` "Plan", ``version`` 1, ``groundStation`` (a string: QGC refuses a file
  without it), and the three objects ``mission``, ``geoFence``, ``rallyPoints`` (QGC requires all
  three; MAVSDK fails the import without ``geoFence`` or ``rallyPoints``);
* ``mission``: ``version`` 2, ``firmwareType`` (MAV_AUTOPILOT: 3 ArduPilot, 12 PX4),
  ``vehicleType`` (MAV_TYPE, 1 fixed wing by default), ``cruiseSpeed`` (the route's speed, else
  15 m/s) and ``hoverSpeed`` (5 m/s), ``plannedHomePosition`` [lat, lon, alt AMSL m] and
  ``items``: one ``SimpleItem`` per mission item after home, with ``command``, ``frame``,
  ``autoContinue`` (bool), ``doJumpId`` (QGC's 1-based item number) and ``params``: 7 numbers
  ``[param1..param4, lat, lon, alt]`` (null for NaN, as QGC writes). Items with a position also
  carry QGC's ``AltitudeMode`` (1 relative, 2 absolute, 4 terrain frame), ``Altitude`` and
  ``AMSLAltAboveTerrain`` (null), which QGC needs to show the altitude with its frame;
* ``geoFence``: ``version`` 2, ``circles`` (each ``{"circle": {"center": [lat, lon], "radius": m},
  "inclusion": false, "version": 1}``), ``polygons`` (``{"inclusion", "polygon": [[lat, lon], ...],
  "version": 1}``); exported threats are exclusion circles (see
  :func:`mavplan.missionfiles.model.circles_from_scenario`). Each threat circle also keeps its
  ``mavplan_threat`` (``sigma_km``, ``pk_max``, ``id``) for mavplan; QGC and MAVSDK ignore it;
* ``rallyPoints``: ``version`` 2, ``points`` [[lat, lon, alt], ...] (empty on export).

Like QGC and MAVSDK (for ArduPilot), reading puts the home item back at seq 0 from
``plannedHomePosition`` (NAV_WAYPOINT, frame GLOBAL, ``current`` 1), whatever the firmware: the
mission comes back in the file layout. Only SimpleItems are read; a ComplexItem (survey,
corridor, landing pattern) is refused with a message naming it.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from pymavlink.dialects.v20 import common as mavlink

from ..atomic import write_atomic
from ..errors import InputError, MissionFileError
from ..mission.flavour import LAYOUTS, Flavour
from ..mission.items import MISSION, Mission, MissionItem
from .model import (
    FenceCircle,
    FencePolygon,
    MissionFile,
    check_item_numbers,
    flavour_of_firmware,
    position_from_file,
    position_to_file,
    wire_float,
)
from .textio import parse_json, read_text

GROUND_STATION = "mavplan"
DEFAULT_CRUISE_SPEED_M_S = 15.0
DEFAULT_HOVER_SPEED_M_S = 5.0

_ALT_MODE = {  # QGroundControlQmlGlobal::AltMode of a frame
    mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT: 1,
    mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT: 1,
    mavlink.MAV_FRAME_GLOBAL: 2,
    mavlink.MAV_FRAME_GLOBAL_INT: 2,
    mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT: 4,
    mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT: 4,
}


def _j(v: float):
    """A float for JSON: null for NaN/inf (QGC writes NaN as null)."""
    v = float(v)
    return v if math.isfinite(v) else None


def plan_dict(mf: MissionFile) -> dict[str, Any]:
    """The .plan JSON object for a mission file (mission in the file layout: home at seq 0)."""
    home = mf.home()
    try:
        flavour = Flavour.parse(mf.flavour or Flavour.ARDUPILOT, allowed=LAYOUTS)
    except InputError as e:
        raise MissionFileError(e.field, e.value, e.problem) from None
    items = []
    for n, it in enumerate(mf.mission.items[1:], start=1):
        x, y = position_to_file(it)
        d: dict[str, Any] = {
            "type": "SimpleItem",
            "autoContinue": bool(it.autocontinue),
            "command": it.command,
            "doJumpId": n,
            "frame": it.frame,
            "params": [_j(it.param1), _j(it.param2), _j(it.param3), _j(it.param4), x, y, _j(it.z)],
        }
        if it.frame in _ALT_MODE:
            d["AltitudeMode"] = _ALT_MODE[it.frame]
            d["Altitude"] = _j(it.z)
            d["AMSLAltAboveTerrain"] = None
        items.append(d)
    circles = []
    for c in mf.circles:
        cd: dict[str, Any] = {
            "circle": {"center": [c.lat_deg, c.lon_deg], "radius": float(c.radius_m)},
            "inclusion": bool(c.inclusion),
            "version": 1,
        }
        if c.sigma_km is not None or c.pk_max is not None or c.threat_id is not None:
            cd["mavplan_threat"] = {"sigma_km": c.sigma_km, "pk_max": c.pk_max, "id": c.threat_id}
        circles.append(cd)
    polygons = [
        {"inclusion": bool(p.inclusion), "polygon": [[la, lo] for la, lo in p.vertices_deg], "version": 1}
        for p in mf.polygons
    ]
    return {
        "fileType": "Plan",
        "version": 1,
        "groundStation": GROUND_STATION,
        "mission": {
            "version": 2,
            "firmwareType": flavour.autopilot,
            "vehicleType": int(mf.vehicle_type if mf.vehicle_type is not None else mavlink.MAV_TYPE_FIXED_WING),
            "cruiseSpeed": float(mf.cruise_speed_m_s if mf.cruise_speed_m_s is not None else DEFAULT_CRUISE_SPEED_M_S),
            "hoverSpeed": float(mf.hover_speed_m_s if mf.hover_speed_m_s is not None else DEFAULT_HOVER_SPEED_M_S),
            "plannedHomePosition": [home.x / 1e7, home.y / 1e7, _j(home.z)],
            "items": items,
        },
        "geoFence": {"version": 2, "circles": circles, "polygons": polygons},
        "rallyPoints": {"version": 2, "points": [[la, lo, float(al)] for la, lo, al in mf.rally]},
    }


def format_plan(mf: MissionFile) -> str:
    return json.dumps(plan_dict(mf), indent=2, allow_nan=False) + "\n"


def write_plan(path: str | Path, mf: MissionFile) -> Path:
    """Write a ``.plan`` file atomically."""
    return write_atomic(path, format_plan(mf))


# ------------------------------------------------------------------------------------ reading


def _get(obj: dict, key: str, where: str, kind, required: bool = True, default=None):
    name = f"{where}.{key}" if where else key
    if key not in obj:
        if required:
            raise MissionFileError(name, None, "is required")
        return default
    v = obj[key]
    ok = (isinstance(v, (int, float)) and not isinstance(v, bool)) if kind == "number" else isinstance(v, kind)
    if not ok:
        want = {"number": "a number", list: "a list", dict: "an object", str: "a string", bool: "true or false"}[kind]
        raise MissionFileError(name, v if not isinstance(v, (dict, list)) else type(v).__name__, f"must be {want}")
    return v


def _int(v, name: str) -> int:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v != int(v):
        raise MissionFileError(name, v, "must be an integer")
    return int(v)


def _param(v, name: str) -> float:
    if v is None:
        return math.nan
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise MissionFileError(name, v, "must be a number or null")
    return wire_float(float(v), name)


def _latlon(v, name: str, need_alt: bool) -> tuple[float, ...]:
    n = 3 if need_alt else 2
    if not isinstance(v, list) or len(v) < n:
        raise MissionFileError(
            name, v if not isinstance(v, (dict,)) else None, f"must be [lat, lon{', alt' if need_alt else ''}]"
        )
    out = []
    for i, c in enumerate(v[:n]):
        if isinstance(c, bool) or not isinstance(c, (int, float)) or not math.isfinite(c):
            raise MissionFileError(f"{name}[{i}]", c, "must be a finite number")
        out.append(float(c))
    if abs(out[0]) > 90.0:
        raise MissionFileError(f"{name}[0]", out[0], "latitude must be within [-90, 90]")
    if abs(out[1]) > 180.0:
        raise MissionFileError(f"{name}[1]", out[1], "longitude must be within [-180, 180]")
    return tuple(out)


def plan_from_dict(root: Any, source: str = "<plan>") -> MissionFile:
    """Validate a parsed .plan object and build the :class:`MissionFile`."""
    if not isinstance(root, dict):
        raise MissionFileError(source, type(root).__name__, "a .plan file must hold a JSON object")
    ftype = _get(root, "fileType", "", str)
    if ftype != "Plan":
        raise MissionFileError("fileType", ftype, "must be 'Plan'")
    version = _int(_get(root, "version", "", "number"), "version")
    if version != 1:
        raise MissionFileError("version", version, "unsupported .plan version (1 is supported)")

    m = _get(root, "mission", "", dict)
    mversion = _int(_get(m, "version", "mission", "number"), "mission.version")
    if mversion != 2:
        raise MissionFileError("mission.version", mversion, "unsupported mission version (2 is supported)")
    firmware = _get(m, "firmwareType", "mission", "number", required=False)
    vehicle = _get(m, "vehicleType", "mission", "number", required=False)
    cruise = _get(m, "cruiseSpeed", "mission", "number", required=False)
    hover = _get(m, "hoverSpeed", "mission", "number", required=False)
    hlat, hlon, halt = _latlon(_get(m, "plannedHomePosition", "mission", list), "mission.plannedHomePosition", True)
    wire_float(halt, "mission.plannedHomePosition[2]")
    home_x, home_y = position_from_file(mavlink.MAV_FRAME_GLOBAL, hlat, hlon, "mission.plannedHomePosition")
    items = [
        MissionItem(
            seq=0,
            frame=mavlink.MAV_FRAME_GLOBAL,
            command=mavlink.MAV_CMD_NAV_WAYPOINT,
            current=1,
            x=home_x,
            y=home_y,
            z=halt,
        )
    ]
    for i, obj in enumerate(_get(m, "items", "mission", list)):
        where = f"mission.items[{i}]"
        if not isinstance(obj, dict):
            raise MissionFileError(where, type(obj).__name__, "must be an object")
        kind = _get(obj, "type", where, str)
        if kind == "ComplexItem":
            ctype = obj.get("complexItemType")
            raise MissionFileError(
                f"{where}.complexItemType",
                ctype,
                "complex items (survey, corridor scan, landing pattern) are not supported",
            )
        if kind != "SimpleItem":
            raise MissionFileError(f"{where}.type", kind, "must be 'SimpleItem'")
        command = _int(_get(obj, "command", where, "number"), f"{where}.command")
        frame = _int(_get(obj, "frame", where, "number"), f"{where}.frame")
        autocontinue = 1 if _get(obj, "autoContinue", where, bool) else 0
        params = _get(obj, "params", where, list)
        if len(params) != 7:
            raise MissionFileError(f"{where}.params", len(params), "must hold 7 values")
        p = [_param(v, f"{where}.params[{k}]") for k, v in enumerate(params)]
        check_item_numbers(frame, command, 0, autocontinue, where)
        p5 = 0.0 if params[4] is None else p[4]
        p6 = 0.0 if params[5] is None else p[5]
        x, y = position_from_file(frame, p5, p6, f"{where}.params")
        items.append(
            MissionItem(
                seq=len(items),
                frame=frame,
                command=command,
                current=0,
                autocontinue=autocontinue,
                param1=p[0],
                param2=p[1],
                param3=p[2],
                param4=p[3],
                x=x,
                y=y,
                z=p[6],
            )
        )

    fence = _get(root, "geoFence", "", dict, required=False, default={})
    circles, polygons = [], []
    if fence:
        fversion = _int(_get(fence, "version", "geoFence", "number"), "geoFence.version")
        if fversion != 2:
            raise MissionFileError("geoFence.version", fversion, "unsupported geoFence version (2 is supported)")
        for i, c in enumerate(_get(fence, "circles", "geoFence", list, required=False, default=[])):
            where = f"geoFence.circles[{i}]"
            if not isinstance(c, dict):
                raise MissionFileError(where, type(c).__name__, "must be an object")
            circ = _get(c, "circle", where, dict)
            lat, lon = _latlon(_get(circ, "center", f"{where}.circle", list), f"{where}.circle.center", False)
            radius = float(_get(circ, "radius", f"{where}.circle", "number"))
            if not math.isfinite(radius) or radius < 0:
                raise MissionFileError(f"{where}.circle.radius", radius, "must be a finite number >= 0")
            wire_float(radius, f"{where}.circle.radius")
            extra = c.get("mavplan_threat") if isinstance(c.get("mavplan_threat"), dict) else {}
            circles.append(
                FenceCircle(
                    lat_deg=lat,
                    lon_deg=lon,
                    radius_m=radius,
                    inclusion=bool(_get(c, "inclusion", where, bool)),
                    sigma_km=_opt_float(extra.get("sigma_km")),
                    pk_max=_opt_float(extra.get("pk_max")),
                    threat_id=extra.get("id") if isinstance(extra.get("id"), int) else None,
                )
            )
        for i, poly in enumerate(_get(fence, "polygons", "geoFence", list, required=False, default=[])):
            where = f"geoFence.polygons[{i}]"
            if not isinstance(poly, dict):
                raise MissionFileError(where, type(poly).__name__, "must be an object")
            verts = _get(poly, "polygon", where, list)
            vs = tuple(_latlon(v, f"{where}.polygon[{k}]", False) for k, v in enumerate(verts))
            polygons.append(FencePolygon(vertices_deg=vs, inclusion=bool(_get(poly, "inclusion", where, bool))))

    rally_obj = _get(root, "rallyPoints", "", dict, required=False, default={})
    rally = []
    if rally_obj:
        rversion = _int(_get(rally_obj, "version", "rallyPoints", "number"), "rallyPoints.version")
        if rversion != 2:
            raise MissionFileError("rallyPoints.version", rversion, "unsupported rallyPoints version (2 is supported)")
        for i, pt in enumerate(_get(rally_obj, "points", "rallyPoints", list, required=False, default=[])):
            rally.append(_latlon(pt, f"rallyPoints.points[{i}]", True))
            wire_float(rally[-1][2], f"rallyPoints.points[{i}][2]")

    return MissionFile(
        mission=Mission(tuple(items), MISSION),
        flavour=flavour_of_firmware(firmware),
        circles=tuple(circles),
        polygons=tuple(polygons),
        rally=tuple(rally),
        cruise_speed_m_s=None if cruise is None else float(cruise),
        hover_speed_m_s=None if hover is None else float(hover),
        vehicle_type=None if vehicle is None else int(vehicle),
    )


def _opt_float(v) -> float | None:
    return float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else None


def parse_plan(text: str, source: str = "<plan>") -> MissionFile:
    return parse_json(text, source, plan_from_dict)


def read_plan(path: str | Path) -> MissionFile:
    """Read a QGroundControl ``.plan`` file."""
    return parse_plan(read_text(path), str(path))
