"""Mission items on the wire: MISSION_ITEM_INT and the legacy MISSION_ITEM to and from
:class:`~.items.MissionItem` (pymavlink constants only, no sockets).

MISSION_ITEM_INT carries x/y as int32: degE7 in the global frames, metres * 1e4 in the local
ones, plain numbers in MAV_FRAME_MISSION; the legacy MISSION_ITEM carries them as float degrees
or metres (:func:`legacy_xy_scale`).
"""

from __future__ import annotations

from pymavlink.dialects.v20 import common as mavlink

from ..errors import InputError
from .items import FENCE, GLOBAL_FRAMES, MISSION, RALLY, MissionItem

#: The mission types of the protocol (MAVLink 2 ``mission_type``).
MISSION_TYPES = (MISSION, FENCE, RALLY)


def legacy_xy_scale(frame: int) -> float:
    """MISSION_ITEM_INT x/y over the legacy float MISSION_ITEM x/y in ``frame``: 1e7 (degE7)
    for global frames, 1 for MAV_FRAME_MISSION, 1e4 (metres * 1e4) for the others."""
    if frame in GLOBAL_FRAMES:
        return 1e7
    return 1.0 if frame == mavlink.MAV_FRAME_MISSION else 1e4


def item_from_message(m) -> MissionItem:
    """A MissionItem from a MISSION_ITEM_INT (or a legacy float MISSION_ITEM, converted with
    :func:`legacy_xy_scale`, as MISSION_ITEM_INT defines x/y; ValueError when its x or y do not
    convert to an int32: NaN, infinite or too large)."""
    x, y = m.x, m.y
    if m.get_type() == "MISSION_ITEM":
        scale = legacy_xy_scale(m.frame)
        if not (abs(x * scale) < 2**31 and abs(y * scale) < 2**31):  # NaN fails too
            raise ValueError(f"MISSION_ITEM x/y {x!r}, {y!r} do not fit MISSION_ITEM_INT's int32")
        x, y = round(x * scale), round(y * scale)
    return MissionItem(
        seq=m.seq,
        frame=m.frame,
        command=m.command,
        current=m.current,
        autocontinue=m.autocontinue,
        param1=m.param1,
        param2=m.param2,
        param3=m.param3,
        param4=m.param4,
        x=int(x),
        y=int(y),
        z=m.z,
        mission_type=getattr(m, "mission_type", MISSION),
    )


def check_mission_type(mission_type: int) -> int:
    if mission_type not in MISSION_TYPES:
        raise InputError("mission_type", mission_type, "must be MISSION (0), FENCE (1) or RALLY (2)")
    return mission_type


def item_int_fields(item: MissionItem) -> tuple:
    """The fields of MISSION_ITEM_INT after its target ids, in order, for ``item``
    (``mav.mission_item_int_send(target_system, target_component, *item_int_fields(item))``)."""
    return (
        item.seq,
        item.frame,
        item.command,
        item.current,
        item.autocontinue,
        item.param1,
        item.param2,
        item.param3,
        item.param4,
        int(item.x),
        int(item.y),
        item.z,
        item.mission_type,
    )


def item_float_fields(item: MissionItem) -> tuple:
    """The same for the legacy MISSION_ITEM: x/y scaled by :func:`legacy_xy_scale`."""
    scale = legacy_xy_scale(item.frame)
    return (
        item.seq,
        item.frame,
        item.command,
        item.current,
        item.autocontinue,
        item.param1,
        item.param2,
        item.param3,
        item.param4,
        item.x / scale,
        item.y / scale,
        item.z,
        item.mission_type,
    )
