"""Compare missions as MISSION_ITEM_INT carries them (the read-back verification of an upload).

The wire holds params and z as float32 and x/y as int32, so two items are equal when their
frame, command, autocontinue and mission type are equal, x and y are equal, and params and z are
equal once rounded to float32 (NaN equals NaN: PX4 uses NaN for "unchanged"). ``current`` is
vehicle state, not mission content, and is not compared. A frame and its ``_INT`` twin compare
equal (:func:`frames_equivalent`): in MISSION_ITEM_INT both mean integer degE7 positions.

A read-back is compared with what the autopilot stores of the mission sent, not with the
mission itself (:func:`mission_differences` with a ``profile``,
:meth:`mavplan.mavlink.autopilots.AutopilotProfile.stored`): ArduPilot keeps only some params of
each command, as whole numbers, and the altitude in cm; it answers item 0 with its home. A
difference the autopilot always makes is then no difference; any other is.
"""

from __future__ import annotations

import math

from pymavlink.dialects.v20 import common as mavlink

from ..mission.items import Mission, MissionItem, command_name
from .autopilots import AutopilotProfile, f32

__all__ = ["f32", "frames_equivalent", "item_differences", "mission_differences", "missions_equal"]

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


def _f32_equal(a: float, b: float, tol: float = 0.0) -> bool:
    fa, fb = f32(a), f32(b)
    return fa == fb or (math.isnan(fa) and math.isnan(fb)) or abs(fa - fb) <= tol


def item_differences(a: MissionItem, b: MissionItem, *, home: bool = False, z_tol_m: float = 0.0) -> list[str]:
    """What differs between two items on the wire (empty when equal). With ``home=True`` only
    the command and mission type are compared: ArduPilot answers item 0 with its own home.
    ``z_tol_m``: how far the altitudes may differ (m)."""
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
    if not _f32_equal(a.z, b.z, z_tol_m):
        out.append(f"z {a.z!r} != {b.z!r}")
    return out


def mission_differences(
    sent: Mission, got: Mission, *, ignore_home: bool = False, profile: AutopilotProfile | None = None, limit: int = 5
) -> list[str]:
    """The first ``limit`` differences between two missions (empty when they are equal on the
    wire). With ``profile``, ``got`` is compared with what that autopilot stores of ``sent``
    (and item 0 of an ArduPilot MISSION by its command only); ``ignore_home`` compares only the
    command of item 0 in any case."""
    out: list[str] = []
    expect = sent if profile is None else profile.stored_mission(sent)
    home = ignore_home or (profile is not None and profile.home_at_seq0 and sent.mission_type == 0)
    if sent.mission_type != got.mission_type:
        out.append(f"mission_type {sent.mission_type} != {got.mission_type}")
    if len(sent) != len(got):
        out.append(f"{len(sent)} items sent, {len(got)} read back")
    for a, b in zip(expect.items, got.items):
        tol = profile.z_tolerance_m(a) if profile is not None else 0.0
        d = item_differences(a, b, home=home and a.seq == 0, z_tol_m=tol)
        if d:
            out.append(f"item {a.seq} ({command_name(a.command)}): " + ", ".join(d))
        if len(out) >= limit:
            break
    return out[:limit]


def missions_equal(a: Mission, b: Mission, profile: AutopilotProfile | None = None) -> bool:
    """True when the two missions are equal on the wire, item by item (``b`` read back from an
    autopilot of ``profile``, if given)."""
    return not mission_differences(a, b, profile=profile, limit=1)
