"""GeoJSON (RFC 7946) export of a mission for any map viewer, and reading it back.

One FeatureCollection; positions are [lon, lat] in WGS84 degrees (RFC 7946 order). Features,
told apart by ``properties.kind``:

* ``"route"``: a LineString through the home position and every NAV_WAYPOINT, in order
  (the planned route); properties ``name``, ``altitude_m`` (of the first waypoint);
* ``"mission_item"``: one Feature per mission item, in seq order. Items in a global frame
  are Points; the others (DO_CHANGE_SPEED, RTL) have a null geometry (RFC 7946 3.2) and keep
  their raw ``x``/``y`` in the properties. Properties: ``seq``, ``command``/``command_name``,
  ``frame``/``frame_name``, ``current``, ``autocontinue``, ``param1``..``param4`` (null for
  NaN), ``altitude_m`` (the item's z, in its frame);
* ``"threat"``: a Polygon approximating the threat's exclusion circle (72 vertices,
  counter-clockwise, drawn in the scenario's ENU frame when the origin is known, as
  ``mavplan.origin``, else in the tangent plane at the circle's centre), properties
  ``radius_m``, ``center_lat_deg``, ``center_lon_deg``, ``sigma_km``, ``pk_max``, ``id`` (null when
  unknown) and ``pk_level``
  (the kill probability at the circle's edge, 0.05 unless the file says otherwise);
* ``"fence_polygon"``: a Polygon fence zone read from a .plan, property ``inclusion``.

Reading is well-defined for files mavplan wrote: the ``mission_item`` features give the
mission item for item (a degE7 position survives as its float degrees), the ``threat``
features the fence circles; the route LineString is derived and ignored. GeoJSON from other
tools has no ``mission_item`` features and is refused with a clear error.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from ..atomic import write_atomic
from ..errors import MissionFileError
from ..geo import enu_km_to_geodetic, geodetic_to_enu_km
from ..mission.flavour import LAYOUT_NAMES, Flavour
from ..mission.items import MISSION, Mission, MissionItem, command_name, frame_name
from ..planning.threat_model import DEFAULT_FENCE_PK
from .model import (
    FenceCircle,
    FencePolygon,
    MissionFile,
    check_item_numbers,
    position_from_file,
    wire_float,
    wire_int32,
)
from .textio import parse_json, read_text

CIRCLE_VERTICES = 72
FORMAT_VERSION = 1


def _j(v):
    v = float(v)
    return v if math.isfinite(v) else None


def _circle_ring(lat: float, lon: float, radius_m: float, origin=None) -> list[list[float]]:
    """The circle as a closed counter-clockwise ring of [lon, lat]: drawn in the ENU frame of
    ``origin`` (the planner's frame) when given, else in the tangent plane at its centre."""
    theta = np.linspace(0.0, 2.0 * np.pi, CIRCLE_VERTICES, endpoint=False)
    r_km = radius_m / 1000.0
    if origin is None:
        origin, ce, cn = (lat, lon, 0.0), 0.0, 0.0
    else:
        ce, cn = geodetic_to_enu_km(lat, lon, origin)
    la, lo = enu_km_to_geodetic(ce + r_km * np.cos(theta), cn + r_km * np.sin(theta), origin)
    ring = [[round(float(b), 7), round(float(a), 7)] for a, b in zip(la, lo)]  # 1e-7 deg: ~1 cm
    ring.append(ring[0])
    return ring


def geojson_dict(mf: MissionFile, pk_level: float = DEFAULT_FENCE_PK) -> dict[str, Any]:
    features: list[dict[str, Any]] = []
    route = [
        it for it in mf.mission.items if it.is_global and (it.seq == 0 or it.command == mavlink.MAV_CMD_NAV_WAYPOINT)
    ]
    if len(route) >= 2:
        wp_alt = next((it.z for it in route[1:]), None)
        features.append(
            {
                "type": "Feature",
                "geometry": {"type": "LineString", "coordinates": [[it.y / 1e7, it.x / 1e7] for it in route]},
                "properties": {"kind": "route", "name": mf.name, "altitude_m": _j(wp_alt)},
            }
        )
    for it in mf.mission.items:
        props: dict[str, Any] = {
            "kind": "mission_item",
            "seq": it.seq,
            "command": it.command,
            "command_name": command_name(it.command),
            "frame": it.frame,
            "frame_name": frame_name(it.frame),
            "current": it.current,
            "autocontinue": it.autocontinue,
            "param1": _j(it.param1),
            "param2": _j(it.param2),
            "param3": _j(it.param3),
            "param4": _j(it.param4),
            "altitude_m": _j(it.z),
        }
        if it.is_global:
            geometry = {"type": "Point", "coordinates": [it.y / 1e7, it.x / 1e7]}
        else:
            geometry = None
            props["x"], props["y"] = it.x, it.y
        features.append({"type": "Feature", "geometry": geometry, "properties": props})
    for c in mf.circles:
        props = {
            "kind": "threat",
            "radius_m": float(c.radius_m),
            "center_lat_deg": c.lat_deg,
            "center_lon_deg": c.lon_deg,
            "sigma_km": c.sigma_km,
            "pk_max": c.pk_max,
            "id": c.threat_id,
            "inclusion": bool(c.inclusion),
            "pk_level": pk_level,
        }
        geometry = (
            {"type": "Polygon", "coordinates": [_circle_ring(c.lat_deg, c.lon_deg, c.radius_m, mf.origin)]}
            if c.radius_m > 0
            else {"type": "Point", "coordinates": [c.lon_deg, c.lat_deg]}
        )
        features.append({"type": "Feature", "geometry": geometry, "properties": props})
    for p in mf.polygons:
        ring = [[lo, la] for la, lo in p.vertices_deg]
        if ring:
            ring.append(ring[0])
        features.append(
            {
                "type": "Feature",
                "geometry": {"type": "Polygon", "coordinates": [ring]},
                "properties": {"kind": "fence_polygon", "inclusion": bool(p.inclusion)},
            }
        )
    return {
        "type": "FeatureCollection",
        "mavplan": {
            "format": FORMAT_VERSION,
            "name": mf.name,
            "flavour": mf.flavour,
            "cruise_speed_m_s": mf.cruise_speed_m_s,
            "origin": list(mf.origin) if mf.origin is not None else None,
        },
        "features": features,
    }


def format_geojson(mf: MissionFile) -> str:
    """The GeoJSON text: one feature a line (compact, and diff-friendly)."""
    d = geojson_dict(mf)
    head = json.dumps({"type": d["type"], "mavplan": d["mavplan"]}, allow_nan=False)[:-1]
    feats = ",\n".join(json.dumps(f, allow_nan=False) for f in d["features"])
    return f'{head}, "features": [\n{feats}\n]}}\n'


def write_geojson(path: str | Path, mf: MissionFile) -> Path:
    """Write a ``.geojson`` file atomically."""
    return write_atomic(path, format_geojson(mf))


# ------------------------------------------------------------------------------------ reading


def _int(props: dict, key: str, where: str, default=None) -> int:
    v = props.get(key, default)
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v != int(v):
        raise MissionFileError(f"{where}.{key}", v, "must be an integer")
    return int(v)


def _float(props: dict, key: str, where: str, nullable: bool = True) -> float:
    v = props.get(key)
    if v is None and nullable:
        return math.nan
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise MissionFileError(f"{where}.{key}", v, "must be a number" + (" or null" if nullable else ""))
    return wire_float(float(v), f"{where}.{key}")


def _point(geom: Any, where: str) -> tuple[float, float]:
    if not isinstance(geom, dict) or geom.get("type") != "Point":
        raise MissionFileError(f"{where}.geometry", None, "must be a Point for an item in a global frame")
    c = geom.get("coordinates")
    if (
        not isinstance(c, list)
        or len(c) < 2
        or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in c[:2])
    ):
        raise MissionFileError(f"{where}.geometry.coordinates", c, "must be [lon, lat]")
    return float(c[1]), float(c[0])


def geojson_from_dict(root: Any, source: str = "<geojson>") -> MissionFile:
    if not isinstance(root, dict) or root.get("type") != "FeatureCollection":
        raise MissionFileError(
            "type", root.get("type") if isinstance(root, dict) else None, "must be a GeoJSON FeatureCollection"
        )
    feats = root.get("features")
    if not isinstance(feats, list):
        raise MissionFileError("features", None, "must be a list")
    meta = root.get("mavplan") if isinstance(root.get("mavplan"), dict) else {}
    by_seq: dict[int, MissionItem] = {}
    circles, polygons = [], []
    for i, f in enumerate(feats):
        where = f"features[{i}]"
        if not isinstance(f, dict) or f.get("type") != "Feature":
            raise MissionFileError(f"{where}.type", f.get("type") if isinstance(f, dict) else None, "must be 'Feature'")
        props = f.get("properties")
        if not isinstance(props, dict):
            continue
        kind = props.get("kind")
        pw = f"{where}.properties"
        if kind == "mission_item":
            seq = _int(props, "seq", pw)
            frame, command = _int(props, "frame", pw), _int(props, "command", pw)
            current, autocontinue = _int(props, "current", pw, 0), _int(props, "autocontinue", pw, 1)
            check_item_numbers(frame, command, current, autocontinue, pw)
            if seq in by_seq:
                raise MissionFileError(f"{pw}.seq", seq, "appears twice")
            if MissionItem(0, frame, command).is_global:
                lat, lon = _point(f.get("geometry"), where)
                x, y = position_from_file(frame, lat, lon, f"{where}.geometry")
            else:
                x = wire_int32(_int(props, "x", pw, 0), f"{pw}.x")
                y = wire_int32(_int(props, "y", pw, 0), f"{pw}.y")
            z = _float(props, "altitude_m", pw)
            by_seq[seq] = MissionItem(
                seq=seq,
                frame=frame,
                command=command,
                current=current,
                autocontinue=autocontinue,
                param1=_float(props, "param1", pw),
                param2=_float(props, "param2", pw),
                param3=_float(props, "param3", pw),
                param4=_float(props, "param4", pw),
                x=x,
                y=y,
                z=z,
            )
        elif kind == "threat":
            lat = _float(props, "center_lat_deg", pw, nullable=False)
            lon = _float(props, "center_lon_deg", pw, nullable=False)
            radius = _float(props, "radius_m", pw, nullable=False)
            position_from_file(mavlink.MAV_FRAME_GLOBAL, lat, lon, pw)
            if not math.isfinite(radius) or radius < 0:
                raise MissionFileError(f"{pw}.radius_m", radius, "must be a finite number >= 0")
            sigma, pk = props.get("sigma_km"), props.get("pk_max")
            tid = props.get("id")
            circles.append(
                FenceCircle(
                    lat_deg=lat,
                    lon_deg=lon,
                    radius_m=radius,
                    inclusion=bool(props.get("inclusion", False)),
                    sigma_km=float(sigma) if isinstance(sigma, (int, float)) else None,
                    pk_max=float(pk) if isinstance(pk, (int, float)) else None,
                    threat_id=tid if isinstance(tid, int) and not isinstance(tid, bool) else None,
                )
            )
        elif kind == "fence_polygon":
            geom = f.get("geometry")
            try:
                ring = geom["coordinates"][0]
                verts = tuple((float(c[1]), float(c[0])) for c in ring)
            except (TypeError, KeyError, IndexError, ValueError):
                raise MissionFileError(f"{where}.geometry", None, "must be a Polygon") from None
            for k, (la, lo) in enumerate(verts):
                position_from_file(mavlink.MAV_FRAME_GLOBAL, la, lo, f"{where}.geometry.coordinates[0][{k}]")
            if len(verts) < 4 or verts[0] != verts[-1]:
                raise MissionFileError(
                    f"{where}.geometry.coordinates[0]",
                    len(verts),
                    "the polygon does not close: a ring needs 4 or more positions, "
                    "the last equal to the first (RFC 7946)",
                )
            verts = verts[:-1]
            polygons.append(FencePolygon(vertices_deg=verts, inclusion=bool(props.get("inclusion", True))))
    if not by_seq:
        raise MissionFileError(
            "features",
            None,
            "no mission items (Features with properties.kind = "
            "'mission_item'): only GeoJSON written by mavplan can be read as a mission",
        )
    missing = sorted(set(range(len(by_seq))) - set(by_seq))
    if missing:
        raise MissionFileError("features", missing[0], "mission item seq missing (seq must run 0, 1, 2, ...)")
    flavour = Flavour(meta["flavour"]) if meta.get("flavour") in LAYOUT_NAMES else None
    cruise = meta.get("cruise_speed_m_s")
    origin = meta.get("origin")
    if not (
        isinstance(origin, list)
        and len(origin) == 3
        and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in origin)
    ):
        origin = None
    return MissionFile(
        mission=Mission(tuple(by_seq[i] for i in range(len(by_seq))), MISSION),
        flavour=flavour,
        circles=tuple(circles),
        polygons=tuple(polygons),
        cruise_speed_m_s=float(cruise) if isinstance(cruise, (int, float)) else None,
        name=meta.get("name") if isinstance(meta.get("name"), str) else None,
        origin=tuple(float(v) for v in origin) if origin is not None else None,
    )


def parse_geojson(text: str, source: str = "<geojson>") -> MissionFile:
    return parse_json(text, source, geojson_from_dict)


def read_geojson(path: str | Path) -> MissionFile:
    return parse_geojson(read_text(path), str(path))
