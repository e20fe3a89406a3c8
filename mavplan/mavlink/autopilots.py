"""What each autopilot does with a mission, as its own source says and its SITL shows.

An :class:`AutopilotProfile` is one flavour (ArduPilot, PX4, GENERIC) and one kind of vehicle
(:class:`VehicleKind`, from HEARTBEAT.type: ArduPilot runs different firmware on a copter and
on a plane). It answers what the autopilot *stores* of a mission item, so that a read-back can
be compared with what the vehicle keeps rather than with what was sent
(:meth:`AutopilotProfile.stored`), and the rules of its side of the protocol that a ground
station must follow. mavplan's simulated vehicle takes the same profile to store what the
real one stores; the differential test against SITL (``tests/test_sitl_differential.py``)
checks both against the real autopilot.

ArduPilot (``libraries/AP_Mission/AP_Mission.cpp``, ``mavlink_int_to_mission_cmd`` and
``mission_cmd_to_mavlink_int``; ``libraries/GCS_MAVLink/MissionItemProtocol_Fence.cpp``,
``MissionItemProtocol_Rally.cpp``):

- positions are kept as given (degE7); the altitude in cm (truncated), with a flag for
  relative or terrain altitude, so frames come back as GLOBAL (0), GLOBAL_RELATIVE_ALT (3) or
  GLOBAL_TERRAIN_ALT (10) whichever twin was sent; commands without a position (DO_*, RTL)
  come back in frame GLOBAL (0) with no position;
- each command keeps only some params, as whole numbers where it stores an integer: Copter's
  NAV_WAYPOINT keeps its hold time (param1), Plane's its acceptance and pass radii (param2,
  param3) as whole numbers up to 255; NAV_LAND's param4 comes back +1 or -1;
- autocontinue comes back 1 for MISSION items and 0 for FENCE and RALLY items; item 0 is the
  vehicle's home, whatever was uploaded there;
- FENCE items come back in frame GLOBAL (0) with z = 0; RALLY items with the altitude in whole
  metres and no params.

PX4 (``src/modules/mavlink/mavlink_mission.cpp``, ``parse_mavlink_mission_item`` and
``format_mavlink_mission_item``): frames come back as their ``_INT`` twins (GLOBAL -> GLOBAL_INT,
GLOBAL_RELATIVE_ALT -> GLOBAL_RELATIVE_ALT_INT); a NAV command keeps only the params PX4
stores for it (the others come back 0); FENCE items come back in GLOBAL_INT with autocontinue 0.

A GENERIC autopilot is expected to store what it was sent.

>>> from pymavlink.dialects.v20 import common as mav
>>> p = profile_of(Flavour.ARDUPILOT, mav.MAV_TYPE_QUADROTOR)
>>> (p.kind, p.name)
(<VehicleKind.COPTER: 'copter'>, 'ArduCopter')
>>> wp = MissionItem(3, mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, mav.MAV_CMD_NAV_WAYPOINT, param2=30.5, x=1, y=2, z=100.0)
>>> s = p.stored(wp)
>>> (s.frame, s.param2, s.z)
(3, 0.0, 100.0)
>>> profile_of(Flavour.ARDUPILOT, mav.MAV_TYPE_FIXED_WING).stored(wp).param2
30.0
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass, replace
from functools import cache

from pymavlink.dialects.v20 import common as mav

from ..enums import TextEnum
from ..mission.flavour import Flavour
from ..mission.items import FENCE, MISSION, RALLY, Mission, MissionItem


class VehicleKind(TextEnum):
    """The kind of vehicle, which decides ArduPilot's firmware (and its mode numbers)."""

    COPTER = "copter"
    PLANE = "plane"
    ROVER = "rover"
    SUB = "sub"
    OTHER = "other"


_COPTERS = {
    mav.MAV_TYPE_QUADROTOR, mav.MAV_TYPE_HEXAROTOR, mav.MAV_TYPE_OCTOROTOR, mav.MAV_TYPE_TRICOPTER,
    mav.MAV_TYPE_COAXIAL, mav.MAV_TYPE_HELICOPTER, mav.MAV_TYPE_DODECAROTOR, mav.MAV_TYPE_DECAROTOR,
}  # fmt: skip
#: Fixed wings and the VTOL types (ArduPlane's QuadPlane); VTOL names differ between pymavlink versions.
_PLANES = {mav.MAV_TYPE_FIXED_WING} | {
    v for k, v in vars(mav).items() if k.startswith("MAV_TYPE_VTOL_") and isinstance(v, int)
}
_ROVERS = {mav.MAV_TYPE_GROUND_ROVER, mav.MAV_TYPE_SURFACE_BOAT}


def vehicle_kind(mav_type: int) -> VehicleKind:
    """The kind of a HEARTBEAT ``type`` (MAV_TYPE): quadrotors, helicopters ... are COPTER; fixed
    wings and VTOLs (ArduPlane's QuadPlane) are PLANE.

    >>> vehicle_kind(2), vehicle_kind(1), vehicle_kind(20)
    (<VehicleKind.COPTER: 'copter'>, <VehicleKind.PLANE: 'plane'>, <VehicleKind.PLANE: 'plane'>)
    """
    t = int(mav_type)
    if t in _COPTERS:
        return VehicleKind.COPTER
    if t in _PLANES:
        return VehicleKind.PLANE
    if t in _ROVERS:
        return VehicleKind.ROVER
    if t == mav.MAV_TYPE_SUBMARINE:
        return VehicleKind.SUB
    return VehicleKind.OTHER


#: A HEARTBEAT ``type`` for each kind, for a simulated vehicle that claims to be one.
MAV_TYPE_OF = {
    VehicleKind.COPTER: mav.MAV_TYPE_QUADROTOR,
    VehicleKind.PLANE: mav.MAV_TYPE_FIXED_WING,
    VehicleKind.ROVER: mav.MAV_TYPE_GROUND_ROVER,
    VehicleKind.SUB: mav.MAV_TYPE_SUBMARINE,
    VehicleKind.OTHER: mav.MAV_TYPE_GENERIC,
}

# -- ArduPilot's storage ------------------------------------------------------------------------

#: Commands ArduPilot stores with a location (AP_Mission::stored_in_location).
_AP_LOCATION_COMMANDS = frozenset({
    mav.MAV_CMD_NAV_WAYPOINT, mav.MAV_CMD_NAV_LOITER_UNLIM, mav.MAV_CMD_NAV_LOITER_TURNS, mav.MAV_CMD_NAV_LOITER_TIME,
    mav.MAV_CMD_NAV_LAND, mav.MAV_CMD_NAV_TAKEOFF, mav.MAV_CMD_NAV_CONTINUE_AND_CHANGE_ALT,
    mav.MAV_CMD_NAV_LOITER_TO_ALT, mav.MAV_CMD_NAV_SPLINE_WAYPOINT, mav.MAV_CMD_NAV_GUIDED_ENABLE,
    mav.MAV_CMD_DO_SET_HOME, mav.MAV_CMD_DO_LAND_START, mav.MAV_CMD_DO_GO_AROUND, mav.MAV_CMD_DO_SET_ROI,
    mav.MAV_CMD_NAV_VTOL_TAKEOFF, mav.MAV_CMD_NAV_VTOL_LAND, mav.MAV_CMD_NAV_PAYLOAD_PLACE,
})  # fmt: skip
#: The frame ArduPilot answers for the frame an item was sent in (relative_alt / terrain_alt flags).
_AP_FRAME = {
    mav.MAV_FRAME_GLOBAL: mav.MAV_FRAME_GLOBAL, mav.MAV_FRAME_GLOBAL_INT: mav.MAV_FRAME_GLOBAL,
    mav.MAV_FRAME_MISSION: mav.MAV_FRAME_GLOBAL,
    mav.MAV_FRAME_GLOBAL_RELATIVE_ALT: mav.MAV_FRAME_GLOBAL_RELATIVE_ALT,
    mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT: mav.MAV_FRAME_GLOBAL_RELATIVE_ALT,
    mav.MAV_FRAME_GLOBAL_TERRAIN_ALT: mav.MAV_FRAME_GLOBAL_TERRAIN_ALT,
    mav.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT: mav.MAV_FRAME_GLOBAL_TERRAIN_ALT,
}  # fmt: skip


def f32(v: float) -> float:
    """``v`` rounded to float32, as a MAVLink float field carries it."""
    return struct.unpack("<f", struct.pack("<f", float(v)))[0]


def _uint(v: float, bits: int = 16) -> float:
    """A float param stored in an unsigned integer field (C truncation toward zero), as a float."""
    if not math.isfinite(v) or v <= 0:
        return 0.0
    return float(min(int(v), (1 << bits) - 1))


def _cm(z: float) -> float:
    """An altitude in m stored in cm (``packet.z * 100.0f`` truncated) and read back in m."""
    return f32(math.trunc(f32(f32(z) * 100.0)) / 100.0)


def _ap_params(cmd: int, p: tuple, kind: VehicleKind) -> tuple[float, float, float, float] | None:
    """The params ArduPilot returns for a command it stores (None: a command not modelled here;
    its params are expected back as sent)."""
    p1, p2, p3, p4 = p
    sign = lambda v: -1.0 if v < 0 else 1.0
    if cmd == mav.MAV_CMD_NAV_WAYPOINT:
        if kind is VehicleKind.PLANE:  # acceptance radius and pass-by distance, bytes of p1
            return 0.0, min(255.0, _uint(p2)), min(255.0, _uint(abs(p3))), 0.0
        return _uint(p1), 0.0, 0.0, 0.0  # the hold time, whole seconds
    if cmd == mav.MAV_CMD_NAV_LOITER_UNLIM:
        return 0.0, 0.0, sign(p3) * _uint(abs(p3)), 0.0
    if cmd == mav.MAV_CMD_NAV_LOITER_TURNS:
        r = abs(p3)
        radius = _uint(r, 8) if r <= 255 else 10.0 * min(255.0, _uint(r * 0.1, 8))
        return min(255.0, _uint(p1)), 0.0, sign(p3) * radius, 1.0 if p4 > 0 else 0.0
    if cmd == mav.MAV_CMD_NAV_LOITER_TIME:
        return _uint(p1), 0.0, sign(p3), 1.0 if p4 > 0 else 0.0
    if cmd in (mav.MAV_CMD_NAV_RETURN_TO_LAUNCH, mav.MAV_CMD_DO_LAND_START, mav.MAV_CMD_DO_GO_AROUND):
        return 0.0, 0.0, 0.0, 0.0
    if cmd == mav.MAV_CMD_NAV_LAND:
        return _uint(p1), 0.0, 0.0, -1.0 if (not math.isnan(p4) and p4 < 0) else 1.0
    if cmd in (mav.MAV_CMD_NAV_TAKEOFF, mav.MAV_CMD_NAV_SPLINE_WAYPOINT, mav.MAV_CMD_DO_SET_HOME,
               mav.MAV_CMD_NAV_CONTINUE_AND_CHANGE_ALT):  # fmt: skip
        return _uint(p1), 0.0, 0.0, 0.0
    if cmd == mav.MAV_CMD_NAV_LOITER_TO_ALT:
        return 0.0, sign(p2) * _uint(abs(p2)), 0.0, 1.0 if p4 > 0 else 0.0
    if cmd == mav.MAV_CMD_DO_CHANGE_SPEED:
        return _uint(p1, 8), f32(p2), f32(p3), 0.0
    if cmd == mav.MAV_CMD_DO_JUMP:
        return _uint(p1), float(max(-32768, min(32767, int(p2)))) if math.isfinite(p2) else 0.0, 0.0, 0.0
    return None


def _ardupilot_stored(it: MissionItem, kind: VehicleKind) -> MissionItem:
    if it.mission_type == FENCE:
        return replace(it, frame=mav.MAV_FRAME_GLOBAL, z=0.0, autocontinue=0, current=0,
                       param1=f32(it.param1), param2=0.0, param3=0.0, param4=0.0)  # fmt: skip
    if it.mission_type == RALLY:
        z = float(math.trunc(f32(it.z))) if math.isfinite(it.z) else 0.0
        return replace(it, frame=_AP_FRAME.get(it.frame, it.frame), z=z, autocontinue=0, current=0,
                       param1=0.0, param2=0.0, param3=0.0, param4=0.0)  # fmt: skip
    params = _ap_params(it.command, (it.param1, it.param2, it.param3, it.param4), kind)
    out = replace(it, autocontinue=1, current=0)
    if params is not None:
        out = replace(out, param1=params[0], param2=params[1], param3=params[2], param4=params[3])
    if it.command in _AP_LOCATION_COMMANDS:
        return replace(out, frame=_AP_FRAME.get(it.frame, it.frame), z=_cm(it.z))
    if params is not None:  # a command without a position: frame 0, no position
        return replace(out, frame=mav.MAV_FRAME_GLOBAL, x=0, y=0, z=0.0)
    return out


# -- PX4's storage ---------------------------------------------------------------------------------

_PX4_FRAME = {
    mav.MAV_FRAME_GLOBAL: mav.MAV_FRAME_GLOBAL_INT,
    mav.MAV_FRAME_GLOBAL_RELATIVE_ALT: mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
}
#: For the NAV commands PX4 stores field by field, which of param1..4 it keeps.
_PX4_KEPT = {
    mav.MAV_CMD_NAV_WAYPOINT: (True, True, True, True),
    mav.MAV_CMD_NAV_TAKEOFF: (True, False, False, True),
    mav.MAV_CMD_NAV_LOITER_UNLIM: (False, False, True, True),
    mav.MAV_CMD_NAV_LAND: (False, False, False, True),
}


def _px4_stored(it: MissionItem) -> MissionItem:
    if it.mission_type == FENCE:
        return replace(it, frame=mav.MAV_FRAME_GLOBAL_INT, autocontinue=0, current=0,
                       param2=0.0, param3=0.0, param4=0.0)  # fmt: skip
    out = replace(it, frame=_PX4_FRAME.get(it.frame, it.frame), current=0)
    kept = _PX4_KEPT.get(it.command)
    if kept is not None and it.mission_type == MISSION:
        ps = [v if k else 0.0 for v, k in zip((it.param1, it.param2, it.param3, it.param4), kept)]
        out = replace(out, param1=ps[0], param2=ps[1], param3=ps[2], param4=ps[3])
    return out


# -- the profile -----------------------------------------------------------------------------------


@dataclass(frozen=True)
class AutopilotProfile:
    """One autopilot on one kind of vehicle. ``name``: as its firmware calls itself."""

    flavour: Flavour
    kind: VehicleKind

    @property
    def name(self) -> str:
        if self.flavour is Flavour.ARDUPILOT:
            return {VehicleKind.COPTER: "ArduCopter", VehicleKind.PLANE: "ArduPlane", VehicleKind.ROVER: "Rover",
                    VehicleKind.SUB: "ArduSub"}.get(self.kind, "ArduPilot")  # fmt: skip
        return "PX4" if self.flavour is Flavour.PX4 else "a generic autopilot"

    @property
    def atomic_mission_upload(self) -> bool:
        """Whether a MISSION upload replaces the stored mission only when it completes: PX4 (two
        storage slots); not ArduPilot, which truncates at MISSION_COUNT and writes each item as
        it arrives (MissionItemProtocol.cpp handle_mission_count, handle_mission_item)."""
        return self.flavour is not Flavour.ARDUPILOT

    @property
    def partial_write(self) -> bool:
        """Whether MISSION_WRITE_PARTIAL_LIST replaces items in place (ArduPilot,
        MissionItemProtocol::handle_mission_write_partial_list)."""
        return self.flavour is Flavour.ARDUPILOT

    @property
    def home_at_seq0(self) -> bool:
        """Whether item 0 of the MISSION is the vehicle's home (ArduPilot reads it from the AHRS)."""
        return self.flavour is Flavour.ARDUPILOT

    def stored(self, item: MissionItem) -> MissionItem:
        """``item`` as the autopilot keeps it and gives it back on a download (``current`` is
        vehicle state and comes back 0 here; see the module doc)."""
        if self.flavour is Flavour.ARDUPILOT:
            return _ardupilot_stored(item, self.kind)
        if self.flavour is Flavour.PX4:
            return _px4_stored(item)
        return replace(item, current=0)

    def stored_mission(self, mission: Mission) -> Mission:
        """Every item of ``mission`` as :meth:`stored` keeps it."""
        return Mission(tuple(self.stored(it) for it in mission.items), mission.mission_type)

    def z_tolerance_m(self, item: MissionItem) -> float:
        """How far a read-back altitude may be from the stored form: ArduPilot keeps whole cm
        (the rounding of ``z * 100`` in float32 is not exact), others the float32 itself."""
        return 0.011 if self.flavour is Flavour.ARDUPILOT else 0.0


@cache
def profile_of(flavour: Flavour | str, mav_type: int) -> AutopilotProfile:
    """The profile of an autopilot of ``flavour`` that sends HEARTBEAT.type ``mav_type``."""
    return AutopilotProfile(Flavour.parse(flavour), vehicle_kind(mav_type))
