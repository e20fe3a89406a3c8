"""Flight modes as they travel in HEARTBEAT.custom_mode, DO_SET_MODE and SET_MODE.

ArduPilot (ArduPlane) numbers its modes in ``custom_mode``: MANUAL 0, CIRCLE 1, STABILIZE 2,
TRAINING 3, ACRO 4, FBWA 5, FBWB 6, CRUISE 7, AUTOTUNE 8, AUTO 10, RTL 11, LOITER 12,
TAKEOFF 13, AVOID_ADSB 14, GUIDED 15, ... (pymavlink's ``mavutil.mode_mapping_apm``, used here).
DO_SET_MODE carries MAV_MODE_FLAG_CUSTOM_MODE_ENABLED in param1 and the number in param2.

PX4 puts a main mode in bits 16-23 of ``custom_mode`` and a sub mode in bits 24-31 (AUTO is
main mode 4, its MISSION sub mode 4, RTL 5, LOITER 3); DO_SET_MODE carries them in param2 and
param3 (pymavlink's ``mavutil.px4_map``).

The simulated vehicle knows these mode names: AUTO (fly the mission; PX4's MISSION), RTL
(fly home), and any other is held as LOITER at the present position (MANUAL included, as the
simulation has no pilot).
"""

from __future__ import annotations

from ..mission.flavour import Flavour
from .connection import mavlink, mavutil

AUTO = "AUTO"
RTL = "RTL"
LOITER = "LOITER"
MANUAL = "MANUAL"
GUIDED = "GUIDED"
TAKEOFF = "TAKEOFF"

_APM_BY_NAME = {name: num for num, name in mavutil.mode_mapping_apm.items()}
_PX4_NAME = {"MISSION": AUTO}
_PX4_BY_OURS = {ours: px4 for px4, ours in _PX4_NAME.items()}


def _px4_entry(mode: str) -> tuple[int, int, int]:
    """(base_mode, main mode, sub mode) of ``mode`` in pymavlink's ``px4_map``."""
    return mavutil.px4_map[_PX4_BY_OURS.get(mode, mode)]


def custom_mode_of(flavour: str, mode: str) -> int:
    """HEARTBEAT.custom_mode for ``mode`` on ``flavour``."""
    if flavour == Flavour.PX4:
        _, main, sub = _px4_entry(mode)
        return (main << 16) | (sub << 24)
    return _APM_BY_NAME[mode]


def mode_from_custom(flavour: str, custom_mode: int, sub_mode: int | None = None) -> str | None:
    """The mode name for ``custom_mode`` (ArduPilot's number; PX4's packed value, or its main
    mode with ``sub_mode`` as DO_SET_MODE carries them); None when unknown."""
    if flavour == Flavour.PX4:
        if sub_mode is not None:
            main, sub = int(custom_mode), int(sub_mode)
        else:
            main, sub = (int(custom_mode) >> 16) & 0xFF, (int(custom_mode) >> 24) & 0xFF
        for name, (_, m, s) in mavutil.px4_map.items():
            if m == main and (s == sub or (s == 0 and main != 4)):
                return _PX4_NAME.get(name, name)
        return None
    return mavutil.mode_mapping_apm.get(int(custom_mode))


def do_set_mode_params(flavour: str, mode: str) -> tuple[float, float, float]:
    """(param1, param2, param3) of a MAV_CMD_DO_SET_MODE that selects ``mode``."""
    if flavour == Flavour.PX4:
        base, main, sub = _px4_entry(mode)
        return float(base | mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED), float(main), float(sub)
    return float(mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED), float(_APM_BY_NAME[mode]), 0.0
