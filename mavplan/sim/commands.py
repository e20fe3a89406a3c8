"""The simulated vehicle's commands: COMMAND_LONG / COMMAND_INT (each answered with a
COMMAND_ACK), SET_MODE, MISSION_SET_CURRENT and the parameter requests, as a mixin of
:class:`~.vehicle.SimVehicle` (it uses the vehicle's ``flight``, ``flavour``, ids and
connection). Mode names and numbers: :mod:`mavplan.mavlink.modes`.
"""

from __future__ import annotations

from ..mavlink import modes
from ..mavlink.connection import mavlink
from ..mission.flavour import Flavour
from .flight import Home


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
        if not self._targets_us(m):
            return
        self._command(m, m.command, (m.param1, m.param2, m.param3, m.param4, m.param5, m.param6, m.param7))

    def _on_command_int(self, m) -> None:
        if not self._targets_us(m):
            return
        self._command(m, m.command, (m.param1, m.param2, m.param3, m.param4, m.x / 1e7, m.y / 1e7, m.z))

    def _command(self, m, cmd: int, p) -> None:
        ok, denied, unsupported = (
            mavlink.MAV_RESULT_ACCEPTED,
            mavlink.MAV_RESULT_DENIED,
            mavlink.MAV_RESULT_UNSUPPORTED,
        )
        f = self.flight
        result = ok
        after = None
        if cmd == mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
            if p[0] >= 0.5:
                result = ok if f.has_position else denied
                if result == ok:
                    f.armed = True
            else:
                f.armed = False
        elif cmd == mavlink.MAV_CMD_DO_SET_MODE:
            mode = self._decode_mode(int(p[0]), p[1], p[2])
            result = ok if mode is not None and self._set_mode(mode) else denied
        elif cmd == mavlink.MAV_CMD_MISSION_START:
            result = ok if f.start(int(p[0]) if p[0] >= 1 else None) else denied
            after = self._send_mission_current
        elif cmd == mavlink.MAV_CMD_DO_SET_MISSION_CURRENT:
            result = ok if f.set_current(int(p[0])) else denied
            after = self._send_mission_current
        elif cmd == mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            result = ok if f.has_position else denied
            if result == ok:
                f.mode = modes.RTL
        elif cmd == mavlink.MAV_CMD_DO_SET_HOME:
            if p[0] >= 0.5 and f.has_position:
                f.set_home(Home(f.lat_deg, f.lon_deg, (f.home.alt_m if f.home else 0.0)))
            elif p[0] < 0.5 and abs(p[4]) <= 90 and abs(p[5]) <= 180 and (p[4] or p[5]):
                f.set_home(Home(float(p[4]), float(p[5]), float(p[6])))
            else:
                result = denied
            after = self._send_home
        elif cmd == mavlink.MAV_CMD_GET_HOME_POSITION:
            result = ok if f.home else denied
            after = self._send_home
        elif cmd == mavlink.MAV_CMD_REQUEST_MESSAGE:
            after = {
                mavlink.MAVLINK_MSG_ID_HOME_POSITION: self._send_home,
                mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION: self._send_version,
                mavlink.MAVLINK_MSG_ID_MISSION_CURRENT: self._send_mission_current,
                mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: self._send_position,
                mavlink.MAVLINK_MSG_ID_HEARTBEAT: self._send_heartbeat,
            }.get(int(p[0]))
            result = ok if after is not None else unsupported
        elif cmd == mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            after = self._send_version
        elif cmd == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL:
            result = ok
        else:
            result = unsupported
        self._ack_command(m, cmd, result)
        if after is not None:
            after()

    def _decode_mode(self, base_mode: int, custom: float, sub: float) -> str | None:
        if not base_mode & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return modes.AUTO if base_mode & mavlink.MAV_MODE_FLAG_AUTO_ENABLED else None
        if self.flavour is Flavour.PX4:
            return self.modes.name(int(custom), int(sub))
        return self.modes.name(int(custom))

    def _set_mode(self, mode: str) -> bool:
        f = self.flight
        if mode == modes.AUTO:
            if not len(f.mission):
                return False
            if not f.started:
                f.start(None)
        f.mode = mode
        return True

    def _on_set_mode(self, m) -> None:
        if m.target_system not in (0, self.system_id):
            return
        mode = (
            self._decode_mode(m.base_mode, m.custom_mode, None)
            if self.flavour is not Flavour.PX4
            else self.modes.name(m.custom_mode)
        )
        if mode is not None:
            self._set_mode(mode)

    def _on_mission_set_current(self, m) -> None:
        if not self._targets_us(m):
            return
        self.flight.set_current(int(m.seq))
        self._send_mission_current()

    def _on_param_request_list(self, m) -> None:
        if self._targets_us(m):
            self._conn.mav.param_value_send(b"SYSID_THISMAV", float(self.system_id), mavlink.MAV_PARAM_TYPE_INT32, 1, 0)

    def _on_param_request_read(self, m) -> None:
        pid = m.param_id if isinstance(m.param_id, str) else m.param_id.decode(errors="replace")
        if self._targets_us(m) and (m.param_index == 0 or pid.rstrip("\x00") == "SYSID_THISMAV"):
            self._on_param_request_list(m)
