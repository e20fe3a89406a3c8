"""The simulated vehicle's telemetry, as a mixin of :class:`~.vehicle.SimVehicle`: HEARTBEAT,
GLOBAL_POSITION_INT, MISSION_CURRENT, HOME_POSITION, MISSION_ITEM_REACHED, AUTOPILOT_VERSION,
MESSAGE_INTERVAL. Positions in degE7, altitudes in mm, speeds in cm/s, as the messages define.

Streams: HEARTBEAT every simulated second, and what the autopilot sends unasked
(:attr:`~.behaviour.Behaviour.streams`: nothing on ArduCopter, GLOBAL_POSITION_INT and
MISSION_CURRENT at 1 Hz on ArduPlane, GLOBAL_POSITION_INT at 50 Hz and MISSION_CURRENT at
1 Hz on PX4). MAV_CMD_SET_MESSAGE_INTERVAL (and ArduPilot's REQUEST_DATA_STREAM) change a
stream's period, in simulated time, for the vehicle's one channel. Every stream is sent at most
every :data:`MIN_STREAM_PERIOD_S` of wall time: at x500 PX4's 50 Hz would be 25 000 messages a
second. The ``heartbeat_period_s`` and ``position_period_s`` of the vehicle, when given, are
wall periods of those streams where the autopilot sends them unasked.
"""

from __future__ import annotations

import math
import time

from ..errors import InputError
from ..mavlink import modes
from ..mavlink.connection import mavlink
from ..mission.flavour import Flavour
from .behaviour import GLOBAL_POSITION_INT, HEARTBEAT, HOME_POSITION, MISSION_CURRENT, MISSION_ITEM_REACHED

#: The shortest wall period of any stream (s): 50 messages a second per stream at most.
MIN_STREAM_PERIOD_S = 0.02
_CAPABILITIES = (
    mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    | mavlink.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
    | mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE
    | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_RALLY
    | mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
)
#: AUTOPILOT_VERSION.flight_sw_version: 4.7.0 (ArduPilot, measured), 1.18.0 (PX4)
_SW_VERSION = {Flavour.ARDUPILOT: 0x04070000, Flavour.PX4: 0x01120000}
#: REQUEST_DATA_STREAM stream ids -> the messages of ours they carry (GCS_MAVLink_Parameters.cpp)
_DATA_STREAMS = {
    mavlink.MAV_DATA_STREAM_ALL: (GLOBAL_POSITION_INT, MISSION_CURRENT),
    mavlink.MAV_DATA_STREAM_POSITION: (GLOBAL_POSITION_INT,),
    mavlink.MAV_DATA_STREAM_EXTENDED_STATUS: (MISSION_CURRENT,),
}


class VehicleTelemetry:
    """See the module doc."""

    # -- streams -----------------------------------------------------------------------------
    def _init_streams(self) -> None:
        self._intervals = {HEARTBEAT: 1.0, **self.ap.streams}  # simulated s
        self._wall = {}  # explicit wall periods
        if self.heartbeat_period_s is not None:
            self._wall[HEARTBEAT] = self.heartbeat_period_s
        if self.position_period_s is not None and GLOBAL_POSITION_INT in self.ap.streams:
            self._wall[GLOBAL_POSITION_INT] = self.position_period_s
        self._due: dict[int, float] = {}
        self._last_current = None

    def _period(self, msg_id: int) -> float | None:
        if msg_id in self._wall:
            return self._wall[msg_id]
        sim = self._intervals.get(msg_id)
        return None if sim is None else max(sim / self.speedup, MIN_STREAM_PERIOD_S)

    def set_interval(self, msg_id: int, interval_us: float) -> int:
        """MAV_CMD_SET_MESSAGE_INTERVAL: -1 stops, 0 restores the default, else the period in us."""
        if msg_id not in self.ap.settable:
            return self.ap.unsettable_result
        if not math.isfinite(interval_us):
            return mavlink.MAV_RESULT_DENIED
        self._wall.pop(msg_id, None)
        if interval_us < 0:
            self._intervals.pop(msg_id, None)
        elif interval_us == 0:
            self._intervals.pop(msg_id, None)
            default = {HEARTBEAT: 1.0, **self.ap.streams}.get(msg_id)
            if default is not None:
                self._intervals[msg_id] = default
        else:
            self._intervals[msg_id] = interval_us / 1e6
        self._due.pop(msg_id, None)
        return mavlink.MAV_RESULT_ACCEPTED

    def interval_us(self, msg_id: int) -> int:
        """MESSAGE_INTERVAL's interval: -1 when not sent (at most what its int32 holds)."""
        sim = self._intervals.get(msg_id)
        return -1 if sim is None else min(int(round(sim * 1e6)), 2**31 - 1)

    def _on_request_data_stream(self, m) -> None:
        """ArduPilot's REQUEST_DATA_STREAM: a rate in Hz for a group of messages, or stop."""
        if self.flavour is not Flavour.ARDUPILOT or not self._targets_us(m):
            return
        for msg_id in _DATA_STREAMS.get(m.req_stream_id, ()):
            self.set_interval(msg_id, 1e6 / m.req_message_rate if m.start_stop and m.req_message_rate > 0 else -1)

    def _senders(self):
        return {
            HEARTBEAT: self._send_heartbeat,
            GLOBAL_POSITION_INT: self.send_position,
            MISSION_CURRENT: self._periodic_mission_current,
            HOME_POSITION: self.send_home,
            MISSION_ITEM_REACHED: lambda: self.send_reached(self.ap.reached_value()),
        }

    def _send_streams(self, now: float) -> None:
        senders = self._senders()
        for msg_id in list(self._intervals):
            period = self._period(msg_id)
            due = self._due.get(msg_id, now)
            if period is not None and now >= due:
                senders[msg_id]()
                self._due[msg_id] = max(due + period, now)
        if self.ap.mission_current_on_change and self._mission_current_changed():
            self.send_mission_current()

    def _next_stream_due(self) -> float:
        return min(self._due.values(), default=time.monotonic() + 0.05)

    # -- messages ----------------------------------------------------------------------------
    def _send_heartbeat(self) -> None:
        if not self.ap.at(self.ap.heartbeat_s):
            return
        f = self.flight
        base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        if f.armed:
            base |= mavlink.MAV_MODE_FLAG_SAFETY_ARMED
        if f.mode in (modes.AUTO, modes.GUIDED, modes.LOITER, modes.RTL):
            base |= mavlink.MAV_MODE_FLAG_GUIDED_ENABLED | mavlink.MAV_MODE_FLAG_STABILIZE_ENABLED
        if f.mode == modes.AUTO:
            base |= mavlink.MAV_MODE_FLAG_AUTO_ENABLED
        try:
            custom = self.modes.number(f.mode)
        except InputError:  # pragma: no cover
            custom = 0
        status = mavlink.MAV_STATE_ACTIVE if f.armed else mavlink.MAV_STATE_STANDBY
        self._conn.mav.heartbeat_send(self.mav_type, self.flavour.autopilot, base, custom, status)

    def _mission_current_changed(self) -> bool:
        return self.ap.mission_current()[0] != self._last_current

    def _periodic_mission_current(self) -> None:
        self.send_mission_current()
        self.ap.slow_tick()

    def send_mission_current(self, seq: int | None = None) -> None:
        """MISSION_CURRENT (``seq`` instead of the current one: ArduPilot echoes a MISSION_SET_CURRENT)."""
        cur, total, state, mode = self.ap.mission_current()
        self._last_current = cur
        self._conn.mav.mission_current_send(cur if seq is None else seq, total, state, mode)

    def send_reached(self, seq: int) -> None:
        self._conn.mav.mission_item_reached_send(seq)

    def send_home(self) -> None:
        h = self.flight.home
        if h is None or self._conn is None:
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

    def send_position(self) -> None:
        f = self.flight
        if not f.has_position:
            return
        hdg = math.radians(f.heading_deg)
        vn, ve = f.groundspeed_m_s * math.cos(hdg), f.groundspeed_m_s * math.sin(hdg)
        home_alt = f.home.alt_m if f.home else 0.0
        self._conn.mav.global_position_int_send(
            int(self.sim_now() * 1000) & 0xFFFFFFFF,
            round(f.lat_deg * 1e7),
            round(f.lon_deg * 1e7),
            round((home_alt + f.alt_rel_m) * 1000),
            round(f.alt_rel_m * 1000),
            _clamp16(vn * 100),
            _clamp16(ve * 100),
            _clamp16(-f.climb_m_s * 100),
            round(f.heading_deg * 100) % 36000,
        )

    def send_version(self) -> None:
        sw = _SW_VERSION.get(self.flavour, 0)
        self._conn.mav.autopilot_version_send(_CAPABILITIES, sw, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0, 0)


def _clamp16(v: float) -> int:
    return max(-32768, min(32767, int(round(v))))
