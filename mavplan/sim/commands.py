"""The simulated vehicle's commands: COMMAND_LONG / COMMAND_INT (each answered with a
COMMAND_ACK), SET_MODE, MISSION_SET_CURRENT and the parameter requests, as a mixin of
:class:`~.vehicle.SimVehicle`. What each command does is the autopilot's
(:class:`~.behaviour.Behaviour`: :mod:`.ardupilot`, :mod:`.px4`); this module decodes and
answers. Commands it does not know are answered MAV_RESULT_UNSUPPORTED; a parameter that must
be a number and is not (NaN, infinite, or beyond what its field can hold: a message id, a base
mode, an altitude) makes the command MAV_RESULT_DENIED, "supported but with invalid
parameters", before anything changes.
"""

from __future__ import annotations

import math

from ..mavlink.connection import mavlink
from ..mavlink.server_rules import ALT_MAX_M
from ..mission.flavour import Flavour
from .behaviour import ACCEPTED, DENIED, FAILED, FORCE_MAGIC, MISSION_ITEM_REACHED, UNSUPPORTED
from .flight import Home

_C = mavlink
#: The largest MAVLink 2 message id (24 bits).
MAX_MSG_ID = 2**24 - 1


def whole(v: float, lo: int, hi: int) -> int | None:
    """``v`` as an int when it is a finite number in [lo, hi], else None."""
    return int(v) if math.isfinite(v) and lo <= v <= hi else None


class VehicleCommands:
    """See the module doc."""

    def _targets_us(self, m) -> bool:
        return getattr(m, "target_system", 0) in (0, self.system_id) and getattr(m, "target_component", 0) in (
            0,
            self.component_id,
        )

    def _ack_command(self, m, command: int, result: int) -> None:
        self._conn.mav.command_ack_send(command, result, 0, 0, m.get_srcSystem(), m.get_srcComponent())

    def _on_command_long(self, m) -> None:
        if self._targets_us(m):
            self._command(m, m.command, (m.param1, m.param2, m.param3, m.param4, m.param5, m.param6, m.param7))

    def _on_command_int(self, m) -> None:
        if self._targets_us(m):
            self._command(m, m.command, (m.param1, m.param2, m.param3, m.param4, m.x / 1e7, m.y / 1e7, m.z))

    def _command(self, m, cmd: int, p) -> None:
        ap, f = self.ap, self.flight
        after = None
        if cmd == _C.MAV_CMD_COMPONENT_ARM_DISARM:
            force = p[1] == FORCE_MAGIC
            result = DENIED if not math.isfinite(p[0]) else ap.arm(force) if p[0] >= 0.5 else ap.disarm(force)
        elif cmd == _C.MAV_CMD_DO_SET_MODE:
            base = whole(p[0], 0, 255)
            ok = base is not None and math.isfinite(p[1]) and math.isfinite(p[2])
            result = ap.set_mode(base, p[1], p[2]) if ok else DENIED
        elif cmd == _C.MAV_CMD_MISSION_START:
            result = ap.mission_start(p[0], p[1])
        elif cmd == _C.MAV_CMD_DO_SET_MISSION_CURRENT:
            result = ap.do_set_mission_current(p[0], p[1]) if math.isfinite(p[0]) else DENIED
            if result == ACCEPTED:
                after = self.send_mission_current
        elif cmd == _C.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            result = ap.return_to_launch()
        elif cmd == _C.MAV_CMD_DO_SET_HOME:
            result, after = self._set_home(p), self.send_home
        elif cmd == _C.MAV_CMD_GET_HOME_POSITION:
            result, after = (ACCEPTED if f.home else FAILED), self.send_home
        elif cmd == _C.MAV_CMD_REQUEST_MESSAGE:
            msg_id = whole(p[0], 0, MAX_MSG_ID)
            after = self._requestable().get(msg_id)
            result = ACCEPTED if after is not None else (FAILED if self.flavour is Flavour.ARDUPILOT else UNSUPPORTED)
            result = DENIED if msg_id is None else result
        elif cmd == _C.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            result, after = ACCEPTED, self.send_version
        elif cmd == _C.MAV_CMD_SET_MESSAGE_INTERVAL:
            msg_id = whole(p[0], 0, MAX_MSG_ID)
            result = DENIED if msg_id is None else self.set_interval(msg_id, p[1])
        elif cmd == _C.MAV_CMD_GET_MESSAGE_INTERVAL:
            msg_id = whole(p[0], 0, 65535)  # MESSAGE_INTERVAL.message_id is a uint16
            result = ACCEPTED if msg_id is not None else DENIED
            if msg_id is not None:
                after = lambda: self._conn.mav.message_interval_send(msg_id, self.interval_us(msg_id))
        else:
            result = UNSUPPORTED
        self._ack_command(m, cmd, result)
        if after is not None:
            after()

    def _requestable(self) -> dict:
        """REQUEST_MESSAGE: what it sends on request (HOME_POSITION only once home is set)."""
        out = {
            _C.MAVLINK_MSG_ID_HOME_POSITION: self.send_home,
            _C.MAVLINK_MSG_ID_AUTOPILOT_VERSION: self.send_version,
            _C.MAVLINK_MSG_ID_MISSION_CURRENT: self.send_mission_current,
            _C.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: self.send_position,
            _C.MAVLINK_MSG_ID_HEARTBEAT: self._send_heartbeat,
        }
        if self.flavour is Flavour.ARDUPILOT:  # answers the last reached, 65535 before any
            out[MISSION_ITEM_REACHED] = lambda: self.send_reached(self.ap.reached_value())
        return out

    def _set_home(self, p) -> int:
        f = self.flight
        if p[0] >= 0.5 and f.has_position:
            f.set_home(Home(f.lat_deg, f.lon_deg, (f.home.alt_m if f.home else 0.0)))
        elif p[0] < 0.5 and abs(p[4]) <= 90 and abs(p[5]) <= 180 and (p[4] or p[5]) and abs(p[6]) < ALT_MAX_M:
            f.set_home(Home(float(p[4]), float(p[5]), float(p[6])))
        else:
            return DENIED
        return ACCEPTED

    def _on_set_mode(self, m) -> None:
        """SET_MODE (no COMMAND_ACK, as measured on ArduPilot)."""
        if m.target_system not in (0, self.system_id):
            return
        if self.flavour is Flavour.PX4 or m.base_mode & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            name = self.modes.name(m.custom_mode)
        else:
            name = None
        if name is not None:
            self.ap.enter(name)

    def _on_mission_set_current(self, m) -> None:
        if self._targets_us(m):
            self.ap.mission_set_current(int(m.seq))

    def _on_param_request_list(self, m) -> None:
        if self._targets_us(m):
            self._conn.mav.param_value_send(b"SYSID_THISMAV", float(self.system_id), mavlink.MAV_PARAM_TYPE_INT32, 1, 0)

    def _on_param_request_read(self, m) -> None:
        pid = m.param_id if isinstance(m.param_id, str) else m.param_id.decode(errors="replace")
        if self._targets_us(m) and (m.param_index == 0 or pid.rstrip("\x00") == "SYSID_THISMAV"):
            self._on_param_request_list(m)
