"""The mission model: MAVLink mission items as they travel in MISSION_ITEM_INT.

A :class:`MissionItem` holds exactly the wire fields of MISSION_ITEM_INT (less the target ids):
``x`` and ``y`` are integers (degE7 for the global frames, rounded; local frames carry
metres * 1e4 as the message defines), ``z`` is a float in metres, params are floats.
Frames, commands and mission types are pymavlink's integer enum values; use
:func:`frame_name` / :func:`command_name` to show them by name.

This module knows nothing of planning, files or links.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

from pymavlink.dialects.v20 import common as mavlink

MISSION = mavlink.MAV_MISSION_TYPE_MISSION
FENCE = mavlink.MAV_MISSION_TYPE_FENCE
RALLY = mavlink.MAV_MISSION_TYPE_RALLY
MISSION_TYPE_NAMES = {MISSION: "mission", FENCE: "fence", RALLY: "rally"}

#: Frames whose x/y are latitude/longitude in degE7.
GLOBAL_FRAMES = frozenset(
    {
        mavlink.MAV_FRAME_GLOBAL,
        mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
        mavlink.MAV_FRAME_GLOBAL_INT,
        mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
        mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT,
        mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT,
    }
)


@dataclass(frozen=True)
class MissionItem:
    """One mission item, field for field as MISSION_ITEM_INT carries it."""

    seq: int
    frame: int
    command: int
    current: int = 0
    autocontinue: int = 1
    param1: float = 0.0
    param2: float = 0.0
    param3: float = 0.0
    param4: float = 0.0
    x: int = 0
    y: int = 0
    z: float = 0.0
    mission_type: int = MISSION

    @property
    def is_global(self) -> bool:
        return self.frame in GLOBAL_FRAMES

    @property
    def lat_deg(self) -> float:
        """Latitude in degrees (global frames only)."""
        return self.x / 1e7

    @property
    def lon_deg(self) -> float:
        """Longitude in degrees (global frames only)."""
        return self.y / 1e7

    def with_seq(self, seq: int) -> MissionItem:
        return replace(self, seq=seq)


@dataclass(frozen=True)
class Mission:
    """An ordered list of items of one mission type; ``items[i].seq == i`` always."""

    items: tuple[MissionItem, ...] = field(default_factory=tuple)
    mission_type: int = MISSION

    def __post_init__(self):
        items = tuple(self.items)
        object.__setattr__(self, "items", items)
        for i, it in enumerate(items):
            if it.seq != i:
                raise ValueError(f"items[{i}].seq is {it.seq}, expected {i}")
            if it.mission_type != self.mission_type:
                raise ValueError(f"items[{i}].mission_type is {it.mission_type}, expected {self.mission_type}")

    def __len__(self) -> int:
        return len(self.items)

    def __iter__(self):
        return iter(self.items)

    def __getitem__(self, i):
        return self.items[i]

    @classmethod
    def renumbered(cls, items, mission_type: int = MISSION) -> Mission:
        """A mission from items in order, seq set to 0..n-1 and mission_type to ``mission_type``."""
        return cls(tuple(replace(it, seq=i, mission_type=mission_type) for i, it in enumerate(items)), mission_type)


def home_item(lat_deg: float, lon_deg: float, alt_amsl_m: float) -> MissionItem:
    """A home item as a file holds it: seq 0, NAV_WAYPOINT, frame GLOBAL (altitude AMSL, m).

    >>> it = home_item(36.0, 127.0, 52.5)
    >>> (it.x, it.y, it.z, frame_name(it.frame))
    (360000000, 1270000000, 52.5, 'GLOBAL')
    """
    return MissionItem(
        seq=0,
        frame=mavlink.MAV_FRAME_GLOBAL,
        command=mavlink.MAV_CMD_NAV_WAYPOINT,
        x=round(lat_deg * 1e7),
        y=round(lon_deg * 1e7),
        z=float(alt_amsl_m),
    )


def frame_name(frame: int) -> str:
    """'GLOBAL_RELATIVE_ALT_INT' for 6; the number as text when unknown."""
    e = mavlink.enums["MAV_FRAME"].get(frame)
    return e.name.removeprefix("MAV_FRAME_") if e else str(frame)


def command_name(command: int) -> str:
    """'NAV_WAYPOINT' for 16; the number as text when unknown."""
    e = mavlink.enums["MAV_CMD"].get(command)
    return e.name.removeprefix("MAV_CMD_") if e else str(command)
