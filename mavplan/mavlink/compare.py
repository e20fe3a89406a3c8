"""Compare missions as MISSION_ITEM_INT carries them (the read-back verification of an upload).

The wire holds params and z as float32 and x/y as int32, so two items are equal when their
frame, command, autocontinue and mission type are equal, x and y are equal, and params and z are
equal once rounded to float32 (NaN equals NaN: PX4 uses NaN for "unchanged"). ``current`` is
vehicle state, not mission content, and is not compared. A frame and its ``_INT`` twin compare
equal (:func:`frames_equivalent`): in MISSION_ITEM_INT both mean integer degE7 positions.
"""

from __future__ import annotations

import math
import struct

from pymavlink.dialects.v20 import common as mavlink

from ..mission.items import Mission, MissionItem, command_name

#: Frames that mean the same in MISSION_ITEM_INT (MAVLink deprecates the *_INT ones there;
#: ArduPilot answers with the plain ones whichever was sent).
_FRAME_CLASS = {
    mavlink.MAV_FRAME_GLOBAL_INT: mavlink.MAV_FRAME_GLOBAL,
    mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT: mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
    mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT: mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT,
}


def frames_equivalent(a: int, b: int) -> bool:
    """True when frames ``a`` and ``b`` mean the same in MISSION_ITEM_INT (GLOBAL_INT and
    GLOBAL, GLOBAL_RELATIVE_ALT_INT and GLOBAL_RELATIVE_ALT, ...)."""
    return _FRAME_CLASS.get(a, a) == _FRAME_CLASS.get(b, b)


def f32(v: float) -> float:
    """``v`` rounded to float32, as a MAVLink float field carries it."""
    return struct.unpack("<f", struct.pack("<f", float(v)))[0]


def _f32_equal(a: float, b: float) -> bool:
    fa, fb = f32(a), f32(b)
    return fa == fb or (math.isnan(fa) and math.isnan(fb))


def item_differences(a: MissionItem, b: MissionItem, *, home: bool = False) -> list[str]:
    """What differs between two items on the wire (empty when equal). With ``home=True`` only
    the command and mission type are compared: ArduPilot answers item 0 with its own home."""
    out = []
    for name in ("command", "mission_type") if home else ("command", "autocontinue", "mission_type"):
        if getattr(a, name) != getattr(b, name):
            out.append(f"{name} {getattr(a, name)} != {getattr(b, name)}")
    if home:
        return out
    if not frames_equivalent(a.frame, b.frame):
        out.append(f"frame {a.frame} != {b.frame}")
    for name in ("param1", "param2", "param3", "param4"):
        if not _f32_equal(getattr(a, name), getattr(b, name)):
            out.append(f"{name} {getattr(a, name)!r} != {getattr(b, name)!r}")
    for name in ("x", "y"):
        if int(getattr(a, name)) != int(getattr(b, name)):
            out.append(f"{name} {getattr(a, name)} != {getattr(b, name)}")
    if not _f32_equal(a.z, b.z):
        out.append(f"z {a.z!r} != {b.z!r}")
    return out


def mission_differences(sent: Mission, got: Mission, *, ignore_home: bool = False, limit: int = 5) -> list[str]:
    """The first ``limit`` differences between two missions (empty when they are equal on the
    wire). ``ignore_home`` compares only the command of item 0 (ArduPilot's home item)."""
    out: list[str] = []
    if sent.mission_type != got.mission_type:
        out.append(f"mission_type {sent.mission_type} != {got.mission_type}")
    if len(sent) != len(got):
        out.append(f"{len(sent)} items sent, {len(got)} read back")
    for a, b in zip(sent.items, got.items):
        d = item_differences(a, b, home=ignore_home and a.seq == 0)
        if d:
            out.append(f"item {a.seq} ({command_name(a.command)}): " + ", ".join(d))
        if len(out) >= limit:
            break
    return out[:limit]


def missions_equal(a: Mission, b: Mission) -> bool:
    """True when the two missions are equal on the wire, item by item."""
    return not mission_differences(a, b, limit=1)
