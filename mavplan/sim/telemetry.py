"""The simulated vehicle's telemetry: HEARTBEAT, MISSION_CURRENT, HOME_POSITION,
GLOBAL_POSITION_INT and AUTOPILOT_VERSION, as a mixin of :class:`~.vehicle.SimVehicle`.
Positions in degE7, altitudes in mm, speeds in cm/s, as the messages define them.
"""

from __future__ import annotations

import math
import time

from ..errors import InputError
from ..mavlink import modes
from ..mavlink.connection import mavlink
from .flight import MISSION_STATE_VALUES

_CAPABILITIES = (
    mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    | mavlink.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
    | mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE
    | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_RALLY
    | mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
)


class VehicleTelemetry:
    """See the module doc."""

    def _send_periodic(self) -> None:
        self._send_heartbeat()
        self._send_mission_current()
        self._send_home()

    def _send_heartbeat(self) -> None:
        f = self.flight
        base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        if f.armed:
            base |= mavlink.MAV_MODE_FLAG_SAFETY_ARMED
        if f.mode == modes.AUTO:
            base |= (
                mavlink.MAV_MODE_FLAG_AUTO_ENABLED
                | mavlink.MAV_MODE_FLAG_GUIDED_ENABLED
                | mavlink.MAV_MODE_FLAG_STABILIZE_ENABLED
            )
        try:
            custom = self.modes.number(f.mode)
        except InputError:  # pragma: no cover
            custom = 0
        status = mavlink.MAV_STATE_ACTIVE if f.armed else mavlink.MAV_STATE_STANDBY
        self._conn.mav.heartbeat_send(mavlink.MAV_TYPE_FIXED_WING, self.flavour.autopilot, base, custom, status)

    def _send_mission_current(self) -> None:
        f = self.flight
        total = len(f.mission)
        self._last_current = f.current
        self._conn.mav.mission_current_send(
            f.current, total, MISSION_STATE_VALUES[f.mission_state], _mission_mode(f.mode)
        )

    def _send_home(self) -> None:
        h = self.flight.home
        if h is None:
            return
        self._conn.mav.home_position_send(
            round(h.lat_deg * 1e7),
            round(h.lon_deg * 1e7),
            round(h.alt_m * 1000),
            0.0,
            0.0,
            0.0,
            [1.0, 0.0, 0.0, 0.0],
            0.0,
            0.0,
            0.0,
            int(time.time() * 1e6),
        )

    def _send_position(self) -> None:
        f = self.flight
        if not f.has_position:
            return
        hdg = math.radians(f.heading_deg)
        vn, ve = f.groundspeed_m_s * math.cos(hdg), f.groundspeed_m_s * math.sin(hdg)
        home_alt = f.home.alt_m if f.home else 0.0
        boot_ms = int((time.monotonic() - self._boot) * 1000) & 0xFFFFFFFF
        self._conn.mav.global_position_int_send(
            boot_ms,
            round(f.lat_deg * 1e7),
            round(f.lon_deg * 1e7),
            round((home_alt + f.alt_rel_m) * 1000),
            round(f.alt_rel_m * 1000),
            _clamp16(vn * 100),
            _clamp16(ve * 100),
            _clamp16(-f.climb_m_s * 100),
            round(f.heading_deg * 100) % 36000,
        )

    def _send_version(self) -> None:
        self._conn.mav.autopilot_version_send(_CAPABILITIES, 0, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0, 0)


def _mission_mode(mode: str) -> int:
    """MISSION_CURRENT.mission_mode: 1 when in a mission mode, 0 otherwise (MAVLink's meaning)."""
    return 1 if mode == modes.AUTO else 0


def _clamp16(v: float) -> int:
    return max(-32768, min(32767, int(round(v))))
