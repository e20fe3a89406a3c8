"""Flight modes as they travel in HEARTBEAT.custom_mode, DO_SET_MODE and SET_MODE, for the
autopilot and the kind of vehicle a HEARTBEAT names.

ArduPilot numbers its modes in ``custom_mode``, and each firmware numbers them its own way:
ArduCopter AUTO 3, GUIDED 4, LOITER 5, RTL 6, LAND 9; ArduPlane MANUAL 0, AUTO 10, RTL 11,
LOITER 12, TAKEOFF 13, GUIDED 15 (``ArduCopter/mode.h``, ``ArduPlane/mode.h``). The table
follows HEARTBEAT.type through pymavlink's ``mavutil.mode_mapping_bynumber`` (copter types,
fixed wing and VTOL, rover, sub, ...). DO_SET_MODE carries MAV_MODE_FLAG_CUSTOM_MODE_ENABLED in
param1 and the number in param2.

PX4 puts a main mode in bits 16-23 of ``custom_mode`` and a sub mode in bits 24-31 (AUTO is
main mode 4; its sub modes MISSION 4, LOITER 3 (Hold), RTL 5, TAKEOFF 2); DO_SET_MODE carries
them in param2 and param3 (pymavlink's ``mavutil.px4_map``), whatever the vehicle.

Names here are ArduPilot's (``AUTO``, ``RTL``, ``LOITER``, ``GUIDED``, ...); on PX4 ``AUTO`` is
AUTO.MISSION and ``LOITER`` is AUTO.LOITER (Hold).

>>> from pymavlink.dialects.v20 import common as mav
>>> copter = mode_table("ardupilot", mav.MAV_TYPE_QUADROTOR)
>>> copter.number(AUTO), copter.number(RTL), copter.name(11)
(3, 6, 'DRIFT')
>>> mode_table("ardupilot", mav.MAV_TYPE_FIXED_WING).number(AUTO)
10
>>> px4 = mode_table("px4", mav.MAV_TYPE_QUADROTOR)
>>> hex(px4.number(AUTO)), px4.name(0x03040000), px4.do_set_mode_params(LOITER)
('0x4040000', 'LOITER', (29.0, 4.0, 3.0))
"""

from __future__ import annotations

from functools import cache

from ..errors import InputError
from ..mission.flavour import Flavour
from .connection import mavlink, mavutil

AUTO = "AUTO"
RTL = "RTL"
LOITER = "LOITER"
MANUAL = "MANUAL"
GUIDED = "GUIDED"
TAKEOFF = "TAKEOFF"
LAND = "LAND"

#: Our names of PX4's modes where they differ from pymavlink's ``px4_map`` keys.
_PX4_OURS = {"MISSION": AUTO}
_PX4_THEIRS = {ours: px4 for px4, ours in _PX4_OURS.items()}


class ModeTable:
    """The modes of one autopilot on one kind of vehicle (see the module doc)."""

    def __init__(self, flavour: Flavour | str, mav_type: int):
        self.flavour = Flavour.parse(flavour)
        self.mav_type = int(mav_type)
        if self.flavour is Flavour.PX4:
            self._by_number = {(main << 16) | (sub << 24): _PX4_OURS.get(n, n) for n, (_, main, sub) in
                               mavutil.px4_map.items()}  # fmt: skip
        else:
            self._by_number = dict(mavutil.mode_mapping_bynumber(self.mav_type) or mavutil.mode_mapping_apm)
        self._by_name = {name: num for num, name in self._by_number.items()}

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(self._by_name)

    def number(self, name: str) -> int:
        """HEARTBEAT.custom_mode of mode ``name``; InputError if this vehicle has no such mode."""
        try:
            return self._by_name[name]
        except KeyError:
            raise InputError("mode", name, f"this vehicle has no such mode; it has {', '.join(self.names)}") from None

    def name(self, custom_mode: int, sub_mode: int | None = None) -> str | None:
        """The name of ``custom_mode`` (PX4: the packed value, or the main mode with ``sub_mode``
        as DO_SET_MODE carries them); None when unknown. A PX4 main mode other than AUTO matches
        whatever its sub mode."""
        if self.flavour is not Flavour.PX4:
            return self._by_number.get(int(custom_mode))
        if sub_mode is not None:
            main, sub = int(custom_mode), int(sub_mode)
        else:
            main, sub = (int(custom_mode) >> 16) & 0xFF, (int(custom_mode) >> 24) & 0xFF
        if main != 4:
            sub = 0
        return self._by_number.get((main << 16) | (sub << 24))

    def is_mission(self, custom_mode: int) -> bool:
        """Whether ``custom_mode`` flies the mission (AUTO; PX4's AUTO.MISSION)."""
        return self.name(custom_mode) == AUTO

    def do_set_mode_params(self, name: str) -> tuple[float, float, float]:
        """(param1, param2, param3) of a MAV_CMD_DO_SET_MODE that selects mode ``name``."""
        if self.flavour is Flavour.PX4:
            try:
                base, main, sub = mavutil.px4_map[_PX4_THEIRS.get(name, name)]
            except KeyError:
                self.number(name)  # raises, naming the modes there are
                raise
            return float(base | mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED), float(main), float(sub)
        return float(mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED), float(self.number(name)), 0.0


@cache
def mode_table(flavour: Flavour | str, mav_type: int) -> ModeTable:
    """The :class:`ModeTable` of an autopilot of ``flavour`` that sends HEARTBEAT.type ``mav_type``."""
    return ModeTable(flavour, mav_type)
