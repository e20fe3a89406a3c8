"""What a mission file holds: the mission (in the file layout) plus what some formats add.

*File layout*: every mission file mavplan reads or writes holds the mission with the home
item at seq 0 (the ArduPilot layout of ``docs/conventions.md``): a ``.waypoints`` file carries it
as its first line, a ``.plan`` as ``plannedHomePosition`` (QGroundControl's convention: its
``items`` never include home), a ``.geojson`` as its seq 0 mission-item feature. A PX4 vehicle
gets the mission without it (the link layer drops it, as QGroundControl does).
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass, field

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from ..errors import MissionFileError
from ..geo import deg_to_e7, enu_km_to_geodetic
from ..mission.flavour import LAYOUTS, Flavour
from ..mission.items import FENCE, GLOBAL_FRAMES, MISSION, RALLY, Mission, MissionItem
from ..planning.threat_model import DEFAULT_FENCE_PK, exclusion_radius_km


def flavour_of_firmware(firmware_type) -> Flavour | None:
    """The flavour of a .plan ``firmwareType`` (MAV_AUTOPILOT): ARDUPILOT for
    MAV_AUTOPILOT_ARDUPILOTMEGA, PX4 for MAV_AUTOPILOT_PX4, else None."""
    if isinstance(firmware_type, bool) or not isinstance(firmware_type, int):
        return None
    f = Flavour.of_autopilot(firmware_type)
    return f if f in LAYOUTS else None


@dataclass(frozen=True)
class FenceCircle:
    """A circular fence zone: centre in WGS84 degrees, radius in m.

    For a threat exported by mavplan, ``sigma_km``, ``pk_max`` and ``threat_id`` say which
    threat it is and ``radius_m`` is where its kill probability falls to the fence level.
    """

    lat_deg: float
    lon_deg: float
    radius_m: float
    inclusion: bool = False
    sigma_km: float | None = None
    pk_max: float | None = None
    threat_id: int | None = None


@dataclass(frozen=True)
class FencePolygon:
    """A polygon fence zone: vertices as (lat_deg, lon_deg), not closed (first != last)."""

    vertices_deg: tuple[tuple[float, float], ...]
    inclusion: bool = True


@dataclass(frozen=True)
class MissionFile:
    """The contents of a mission file.

    ``mission``: the mission, file layout (home at seq 0). ``flavour``: 'ardupilot', 'px4' or
    None when the format does not say (.waypoints). ``circles``/``polygons``: the fence
    (threats as exclusion circles). ``rally``: rally points (lat_deg, lon_deg, alt_m above home).
    ``cruise_speed_m_s``/``hover_speed_m_s``/``vehicle_type`` (MAV_TYPE): .plan settings.
    ``origin``: (lat_deg, lon_deg, alt_m) of the scenario's ENU frame when known; the GeoJSON
    threat circles are then drawn in that frame, where the planner's threat model lives.
    """

    mission: Mission
    flavour: str | None = None
    circles: tuple[FenceCircle, ...] = field(default_factory=tuple)
    polygons: tuple[FencePolygon, ...] = field(default_factory=tuple)
    rally: tuple[tuple[float, float, float], ...] = field(default_factory=tuple)
    cruise_speed_m_s: float | None = None
    hover_speed_m_s: float | None = None
    vehicle_type: int | None = None
    name: str | None = None
    origin: tuple[float, float, float] | None = None

    def home(self) -> MissionItem:
        """The home item (seq 0); MissionFileError when the mission is empty or item 0 has no position."""
        if len(self.mission) == 0:
            raise MissionFileError("mission", None, "is empty: a mission file needs the home item at seq 0")
        h = self.mission[0]
        if not h.is_global:
            raise MissionFileError("mission[0].frame", h.frame, "item 0 must be the home position, in a global frame")
        return h

    def fence_mission(self) -> Mission:
        """The fence as FENCE mission items (frame GLOBAL, degE7): polygon vertices (param1 =
        vertex count) then circles (param1 = radius m), the order MAVSDK's .plan import uses."""
        items = []
        for poly in self.polygons:
            cmd = (
                mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION
                if poly.inclusion
                else mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION
            )
            for lat, lon in poly.vertices_deg:
                items.append(
                    MissionItem(
                        seq=0,
                        frame=mavlink.MAV_FRAME_GLOBAL,
                        command=cmd,
                        param1=float(len(poly.vertices_deg)),
                        x=deg_to_e7(lat),
                        y=deg_to_e7(lon),
                        mission_type=FENCE,
                    )
                )
        for c in self.circles:
            cmd = (
                mavlink.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION
                if c.inclusion
                else mavlink.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION
            )
            items.append(
                MissionItem(
                    seq=0,
                    frame=mavlink.MAV_FRAME_GLOBAL,
                    command=cmd,
                    param1=float(c.radius_m),
                    x=deg_to_e7(c.lat_deg),
                    y=deg_to_e7(c.lon_deg),
                    mission_type=FENCE,
                )
            )
        return Mission.renumbered(items, FENCE)

    def rally_mission(self) -> Mission:
        """The rally points as RALLY mission items (NAV_RALLY_POINT, frame GLOBAL_RELATIVE_ALT)."""
        items = [
            MissionItem(
                seq=0,
                frame=mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
                command=mavlink.MAV_CMD_NAV_RALLY_POINT,
                x=deg_to_e7(lat),
                y=deg_to_e7(lon),
                z=float(alt),
                mission_type=RALLY,
            )
            for lat, lon, alt in self.rally
        ]
        return Mission.renumbered(items, RALLY)


def circles_from_scenario(scenario, level: float = DEFAULT_FENCE_PK) -> tuple[FenceCircle, ...]:
    """Every threat of ``scenario`` as an exclusion circle: centre from the ENU position, radius
    where ``pk_max * exp(-r^2 / (2 sigma^2))`` falls to ``level`` (default
    :data:`mavplan.planning.threat_model.DEFAULT_FENCE_PK` = 0.05). A threat whose ``pk_max`` never
    exceeds ``level`` has radius 0 and is left out (no zone to avoid)."""
    if not scenario.threats:
        return ()
    xy = scenario.threat_xy_km
    lat, lon = enu_km_to_geodetic(xy[:, 0], xy[:, 1], scenario.origin)
    radius_km = np.atleast_1d(exclusion_radius_km(scenario.threat_sigma_km, scenario.threat_pk_max, level))
    out = []
    for t, la, lo, r in zip(scenario.threats, np.atleast_1d(lat), np.atleast_1d(lon), radius_km):
        if r > 0.0:
            out.append(
                FenceCircle(
                    lat_deg=float(la),
                    lon_deg=float(lo),
                    radius_m=float(r) * 1000.0,
                    inclusion=False,
                    sigma_km=t.sigma_km,
                    pk_max=t.pk_max,
                    threat_id=t.id,
                )
            )
    return tuple(out)


# ----------------------------------------------------------------- helpers for the readers/writers


def position_to_file(item: MissionItem) -> tuple[float, float]:
    """x, y as the file formats write them (param5/param6): degrees for global frames,
    metres for local frames (MISSION_ITEM_INT carries m * 1e4), raw values otherwise."""
    if item.is_global:
        return item.x / 1e7, item.y / 1e7
    if item.frame in _LOCAL_FRAMES:
        return item.x / 1e4, item.y / 1e4
    return float(item.x), float(item.y)


def position_from_file(frame: int, p5: float, p6: float, where: str) -> tuple[int, int]:
    """Inverse of :func:`position_to_file`: the MISSION_ITEM_INT x, y of a file's param5/param6."""
    if not (math.isfinite(p5) and math.isfinite(p6)):
        raise MissionFileError(where, [p5, p6], "position must be finite")
    if frame in GLOBAL_FRAMES:
        if abs(p5) > 90.0:
            raise MissionFileError(where, p5, "latitude must be within [-90, 90]")
        if abs(p6) > 180.0:
            raise MissionFileError(where, p6, "longitude must be within [-180, 180]")
        return deg_to_e7(p5), deg_to_e7(p6)
    scale = 1e4 if frame in _LOCAL_FRAMES else 1.0
    x, y = round(p5 * scale), round(p6 * scale)
    if max(x, y) > 2**31 - 1 or min(x, y) < -(2**31):
        raise MissionFileError(where, [p5, p6], "position out of range for MISSION_ITEM_INT's int32")
    return int(x), int(y)


_LOCAL_FRAMES = frozenset(
    {
        mavlink.MAV_FRAME_LOCAL_NED,
        mavlink.MAV_FRAME_LOCAL_ENU,
        mavlink.MAV_FRAME_LOCAL_OFFSET_NED,
        mavlink.MAV_FRAME_BODY_NED,
        mavlink.MAV_FRAME_BODY_OFFSET_NED,
        mavlink.MAV_FRAME_BODY_FRD,
        mavlink.MAV_FRAME_LOCAL_FRD,
        mavlink.MAV_FRAME_LOCAL_FLU,
    }
)


def wire_float(v: float, where: str) -> float:
    """``v`` when MAVLink's float (float32) carries it: NaN and infinities pass (the protocol
    has them; NaN is "unset" in a mission item's params), a finite value beyond float32's range
    (about 3.4e38) is refused, as the wire could not carry it."""
    try:
        struct.pack("<f", v)
    except OverflowError:
        raise MissionFileError(where, v, "out of range for MAVLink's float32 (|value| <= 3.4028235e38)") from None
    return v


def wire_int32(v: int, where: str) -> int:
    """``v`` when it fits MISSION_ITEM_INT's int32 x/y."""
    if not -(2**31) <= v <= 2**31 - 1:
        raise MissionFileError(where, v, "out of range for MISSION_ITEM_INT's int32")
    return v


def check_item_numbers(frame: int, command: int, current: int, autocontinue: int, where: str) -> None:
    """Range checks shared by the readers (uint8 frame, uint16 command, 0/1 flags)."""
    if not 0 <= frame <= 255:
        raise MissionFileError(where, frame, "frame must be 0..255")
    if not 0 <= command <= 65535:
        raise MissionFileError(where, command, "command must be 0..65535")
    if current not in (0, 1):
        raise MissionFileError(where, current, "current must be 0 or 1")
    if autocontinue not in (0, 1):
        raise MissionFileError(where, autocontinue, "autocontinue must be 0 or 1")


__all__ = [
    "FenceCircle",
    "FencePolygon",
    "MissionFile",
    "MISSION",
    "FENCE",
    "RALLY",
    "circles_from_scenario",
    "flavour_of_firmware",
    "position_to_file",
    "position_from_file",
    "wire_float",
    "wire_int32",
]
