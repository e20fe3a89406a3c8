"""The simulated vehicle (the SITL link): a fixed-wing autopilot on a MAVLink 2 connection,
run in a thread of its own so tests, benchmarks and the replanner can embed it
(``mavplan sitl`` runs it as a process).

It speaks as system 1, component 1 (MAV_COMP_ID_AUTOPILOT1), MAV_TYPE_FIXED_WING, with the
autopilot field of its flavour (MAV_AUTOPILOT_ARDUPILOTMEGA or MAV_AUTOPILOT_PX4), and sends:

- HEARTBEAT every ``heartbeat_period_s`` (1 s), and at once to each new ground station;
- GLOBAL_POSITION_INT every ``position_period_s`` (0.2 s) once it has a position;
- MISSION_CURRENT every second and whenever the current item changes;
- MISSION_ITEM_REACHED for each NAV item completed; HOME_POSITION every second once home is set.

It takes: the mission protocol for MISSION, FENCE and RALLY (:mod:`.mission_server`: atomic
commit, download, clear, fault modes); MISSION_SET_CURRENT; SET_MODE; COMMAND_LONG and
COMMAND_INT with COMPONENT_ARM_DISARM, DO_SET_MODE (mode numbers in :mod:`.modes`),
MISSION_START (AUTO from param1), DO_SET_MISSION_CURRENT, NAV_RETURN_TO_LAUNCH, DO_SET_HOME,
GET_HOME_POSITION, REQUEST_MESSAGE (HOME_POSITION, AUTOPILOT_VERSION, MISSION_CURRENT,
GLOBAL_POSITION_INT, HEARTBEAT), REQUEST_AUTOPILOT_CAPABILITIES, SET_MESSAGE_INTERVAL (accepted,
rates unchanged); every other command is answered MAV_RESULT_UNSUPPORTED. PARAM_REQUEST_LIST
is answered with one parameter, SYSID_THISMAV, so ground stations that fetch parameters finish.

Flight: :mod:`.flight`, at ``speedup`` times real time. The vehicle sits at ``home`` (or, with
no home given, at the home item of the first MISSION committed: ArduPilot's item 0, PX4's first
positioned item); it flies when armed and in AUTO after MISSION_START (or a DO_SET_MODE AUTO
with a mission loaded). Arming is denied until it has a position.

Listening: ``udpin:HOST:PORT`` (answers whoever sends; port 0 picks a free port, see
:attr:`SimVehicle.address`), ``udpout:HOST:PORT`` (sends to a ground station listening there, as
PX4 SITL does on 14540) or ``tcpin:HOST:PORT`` (a TCP server, as ArduPilot SITL on 5760).
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass

from ..errors import InputError
from ..mission.items import MISSION, Mission, MissionItem, home_item
from ..mavlink.signing import setup_signing
from ..mavlink import modes
from ..mavlink.connection import (ARDUPILOT, PX4, autopilot_of, bound_address, mavlink, open_mavfile,
                         parse_connection)
from .faults import FaultMode, parse_fault
from .flight import MISSION_STATE_VALUES, Flight, Home
from ..mavlink.mission_server import DEFAULT_MAX_ITEMS, MISSION_TYPES, MissionServer, MissionStore
from ..mavlink.worker import EndpointWorker, peer_connect_string

_CAPABILITIES = (mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_INT | mavlink.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
                 | mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2 | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE
                 | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_RALLY | mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT)


@dataclass(frozen=True)
class VehicleState:
    """A snapshot of the simulated vehicle. Positions in WGS84 degrees; ``alt_m`` above home,
    ``alt_amsl_m`` above mean sea level; speeds in m/s; ``sim_time_s`` simulated seconds;
    ``reached``: seqs of the NAV items completed since the mission was loaded on the ground."""

    lat_deg: float
    lon_deg: float
    alt_m: float
    alt_amsl_m: float
    heading_deg: float
    groundspeed_m_s: float
    armed: bool
    mode: str
    current_seq: int
    mission_state: str
    home: Home | None
    reached: tuple[int, ...]
    sim_time_s: float
    mission_versions: tuple[int, int, int]


class SimVehicle(EndpointWorker):
    """A simulated fixed-wing autopilot on ``listen``; see the module doc.

    ``flavour``: ``"ardupilot"`` or ``"px4"``; ``fault``: a :class:`FaultMode` or its name;
    ``speedup``: time acceleration factor; ``home``: (lat_deg, lon_deg, alt_amsl_m) or a Home;
    ``upload_timeout_s``: give-up time of an upload without a message from the sender (5 s);
    ``request_retry_s``: how soon a missing item is asked for again (0.25 s, PX4's);
    ``default_speed_m_s``: cruise speed when the mission has no DO_CHANGE_SPEED;
    ``signing_key``: 32 bytes to sign with and to require of what it receives (MAVLink 2
    signing, :mod:`mavplan.mavlink.signing`; counters in ``signing_guard`` once started).

    Use :meth:`start` / :meth:`stop` (or ``with``); :meth:`mission` and :meth:`state` read the
    committed missions and the position from any thread.
    """

    def __init__(self, listen: str = "udpin:127.0.0.1:14550", *, flavour: str = ARDUPILOT,
                 fault: "FaultMode | str | None" = None, speedup: float = 1.0,
                 home: "Home | tuple | None" = None, system_id: int = 1, component_id: int = 1,
                 upload_timeout_s: float = 5.0, request_retry_s: float = 0.25,
                 heartbeat_period_s: float = 1.0, position_period_s: float = 0.2,
                 step_period_s: float = 0.02, default_speed_m_s: float = 22.0,
                 max_items: int = DEFAULT_MAX_ITEMS, fail_result: int = mavlink.MAV_MISSION_ERROR,
                 legacy_requests: bool | None = None, signing_key: bytes | None = None):
        if flavour not in (ARDUPILOT, PX4):
            raise InputError("flavour", flavour, "the simulated vehicle is ardupilot or px4")
        if not (speedup > 0 and math.isfinite(speedup)):
            raise InputError("speedup", speedup, "must be a finite number > 0")
        for name, v in (("upload_timeout_s", upload_timeout_s), ("request_retry_s", request_retry_s),
                        ("heartbeat_period_s", heartbeat_period_s),
                        ("position_period_s", position_period_s), ("step_period_s", step_period_s)):
            if not v > 0:
                raise InputError(name, v, "must be > 0")
        self.endpoint = parse_connection(listen, "listen")
        if self.endpoint.kind not in ("udpin", "udpout", "tcpin"):
            raise InputError("listen", listen, "the simulated vehicle takes udpin:, udpout: or tcpin:")
        self.listen = listen
        self.signing_key = signing_key
        self.signing_guard = None  # the SigningGuard (counters) once started with a key
        self.flavour = flavour
        self.speedup = float(speedup)
        self.system_id = system_id
        self.component_id = component_id
        self.heartbeat_period_s = heartbeat_period_s
        self.position_period_s = position_period_s
        self.step_period_s = step_period_s
        self.store = MissionStore()
        if home is not None and not isinstance(home, Home):
            home = Home(*home)
        self._lock = threading.RLock()
        self.flight = Flight(flavour=flavour, home=home, default_speed_m_s=default_speed_m_s)
        self._server_args = dict(flavour=flavour, fault=parse_fault(fault),
                                 upload_timeout_s=upload_timeout_s, request_retry_s=request_retry_s,
                                 max_items=max_items, legacy_requests=legacy_requests,
                                 fail_result=fail_result)
        self.server: MissionServer | None = None
        self._stop = threading.Event()
        self._started = threading.Event()
        self.address: tuple[str, int] | None = None
        self.error: BaseException | None = None
        self._last_current = None
        self._boot = time.monotonic()

    # -- lifecycle -------------------------------------------------------------------------
    def start(self) -> "SimVehicle":
        """Open the connection and run the vehicle thread; returns self."""
        if self._thread is not None:
            raise RuntimeError("vehicle already started")
        conn = open_mavfile(self.endpoint, source_system=self.system_id,
                            source_component=self.component_id)
        if self.signing_key is not None:
            self.signing_guard = setup_signing(conn, self.signing_key)
        self._conn = conn
        self.address = bound_address(conn) if self.endpoint.kind != "udpout" else (
            self.endpoint.host, self.endpoint.port)
        self.server = MissionServer(conn.mav, self.store, system_id=self.system_id,
                                    component_id=self.component_id, home_item=self._home_item,
                                    on_commit=self._on_commit, **self._server_args)
        self._spawn(f"SimVehicle[{self.listen}]")
        self._started.wait(5.0)
        return self

    @property
    def connect_string(self) -> str:
        """The connection string a ground station on this machine uses to reach the vehicle."""
        return peer_connect_string(self.endpoint, self.address)

    # -- the API for tests and the replanner ------------------------------------------------
    @property
    def fault(self) -> FaultMode:
        return self.server.fault if self.server else self._server_args["fault"]

    @fault.setter
    def fault(self, value) -> None:
        f = parse_fault(value)
        self._server_args["fault"] = f
        if self.server is not None:
            with self._lock:
                self.server.fault = f

    @property
    def stats(self):
        return self.server.stats if self.server else None

    def mission(self, mission_type: int = MISSION) -> Mission:
        """The committed mission of ``mission_type`` (MISSION, FENCE or RALLY)."""
        return self.store.get(mission_type)

    def missions(self) -> dict[int, Mission]:
        return {t: self.store.get(t) for t in MISSION_TYPES}

    def set_mission(self, mission: Mission) -> None:
        """Commit ``mission`` directly (as if uploaded), e.g. the old mission of a test."""
        with self._lock:
            self.store.set(mission)
            if mission.mission_type == MISSION:
                self.flight.load(mission)

    def state(self) -> VehicleState:
        with self._lock:
            f = self.flight
            home_alt = f.home.alt_m if f.home else 0.0
            return VehicleState(f.lat_deg, f.lon_deg, f.alt_rel_m, home_alt + f.alt_rel_m,
                                f.heading_deg, f.groundspeed_m_s, f.armed, f.mode, f.current,
                                f.mission_state, f.home, tuple(f.reached), f.sim_time_s,
                                tuple(self.store.version(t) for t in MISSION_TYPES))

    def arm(self) -> bool:
        with self._lock:
            if not self.flight.has_position:
                return False
            self.flight.armed = True
            return True

    def start_mission(self, first: int | None = None) -> bool:
        with self._lock:
            return self.flight.start(first)

    # -- internals -------------------------------------------------------------------------
    def _home_item(self) -> MissionItem | None:
        h = self.flight.home
        return None if h is None else home_item(h.lat_deg, h.lon_deg, h.alt_m)

    def _on_commit(self, mission: Mission, sender: tuple[int, int]) -> None:
        if mission.mission_type == MISSION:
            with self._lock:
                self.flight.load(mission)

    def _run(self) -> None:
        conn = self._conn
        now = time.monotonic()
        next_hb = now
        next_pos = now
        last_step = now
        self._started.set()
        try:
            while not self._stop.is_set():
                self._read_all(conn)
                now = time.monotonic()
                if now >= next_hb:
                    self._send_periodic()
                    next_hb = now + self.heartbeat_period_s
                if now - last_step >= self.step_period_s:
                    with self._lock:
                        reached = self.flight.step((now - last_step) * self.speedup)
                    last_step = now
                    for seq in reached:
                        conn.mav.mission_item_reached_send(seq)
                    if self.flight.current != self._last_current:
                        self._send_mission_current()
                if now >= next_pos:
                    self._send_position()
                    next_pos = now + self.position_period_s
                with self._lock:
                    self.server.tick(now)
                    due = self.server.next_deadline()
                wake = min(next_hb, next_pos, last_step + self.step_period_s)
                if due is not None:
                    wake = min(wake, due)
                self._wait(conn, max(0.0, min(wake - time.monotonic(), 0.05)))
        except BaseException as e:  # pragma: no cover - reported through .error
            self.error = e

    # -- messages --------------------------------------------------------------------------
    def _handle(self, m) -> None:
        t = m.get_type()
        if t == "BAD_DATA" or m.get_srcSystem() == self.system_id:
            return
        with self._lock:
            if self.server.handle(m):
                return
            handler = getattr(self, "_on_" + t.lower(), None)
            if handler is not None:
                handler(m)

    def _targets_us(self, m) -> bool:
        return (getattr(m, "target_system", 0) in (0, self.system_id)
                and getattr(m, "target_component", 0) in (0, self.component_id))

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
        ok, denied, unsupported = (mavlink.MAV_RESULT_ACCEPTED, mavlink.MAV_RESULT_DENIED,
                                   mavlink.MAV_RESULT_UNSUPPORTED)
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
            after = {mavlink.MAVLINK_MSG_ID_HOME_POSITION: self._send_home,
                     mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION: self._send_version,
                     mavlink.MAVLINK_MSG_ID_MISSION_CURRENT: self._send_mission_current,
                     mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: self._send_position,
                     mavlink.MAVLINK_MSG_ID_HEARTBEAT: self._send_heartbeat}.get(int(p[0]))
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
        if self.flavour == PX4:
            return modes.mode_from_custom(PX4, int(custom), int(sub))
        return modes.mode_from_custom(ARDUPILOT, int(custom))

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
        mode = self._decode_mode(m.base_mode, m.custom_mode, None) if self.flavour != PX4 else (
            modes.mode_from_custom(PX4, m.custom_mode))
        if mode is not None:
            self._set_mode(mode)

    def _on_mission_set_current(self, m) -> None:
        if not self._targets_us(m):
            return
        self.flight.set_current(int(m.seq))
        self._send_mission_current()

    def _on_param_request_list(self, m) -> None:
        if self._targets_us(m):
            self._conn.mav.param_value_send(b"SYSID_THISMAV", float(self.system_id),
                                            mavlink.MAV_PARAM_TYPE_INT32, 1, 0)

    def _on_param_request_read(self, m) -> None:
        pid = m.param_id if isinstance(m.param_id, str) else m.param_id.decode(errors="replace")
        if self._targets_us(m) and (m.param_index == 0 or pid.rstrip("\x00") == "SYSID_THISMAV"):
            self._on_param_request_list(m)

    # -- sending ---------------------------------------------------------------------------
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
            base |= (mavlink.MAV_MODE_FLAG_AUTO_ENABLED | mavlink.MAV_MODE_FLAG_GUIDED_ENABLED
                     | mavlink.MAV_MODE_FLAG_STABILIZE_ENABLED)
        try:
            custom = modes.custom_mode_of(self.flavour, f.mode)
        except KeyError:  # pragma: no cover
            custom = 0
        status = mavlink.MAV_STATE_ACTIVE if f.armed else mavlink.MAV_STATE_STANDBY
        self._conn.mav.heartbeat_send(mavlink.MAV_TYPE_FIXED_WING, autopilot_of(self.flavour),
                                      base, custom, status)

    def _send_mission_current(self) -> None:
        f = self.flight
        total = len(f.mission)
        self._last_current = f.current
        self._conn.mav.mission_current_send(f.current, total, MISSION_STATE_VALUES[f.mission_state],
                                            _mission_mode(f.mode))

    def _send_home(self) -> None:
        h = self.flight.home
        if h is None:
            return
        self._conn.mav.home_position_send(round(h.lat_deg * 1e7), round(h.lon_deg * 1e7),
                                          round(h.alt_m * 1000), 0.0, 0.0, 0.0, [1.0, 0.0, 0.0, 0.0],
                                          0.0, 0.0, 0.0, int(time.time() * 1e6))

    def _send_position(self) -> None:
        f = self.flight
        if not f.has_position:
            return
        hdg = math.radians(f.heading_deg)
        vn, ve = f.groundspeed_m_s * math.cos(hdg), f.groundspeed_m_s * math.sin(hdg)
        home_alt = f.home.alt_m if f.home else 0.0
        boot_ms = int((time.monotonic() - self._boot) * 1000) & 0xFFFFFFFF
        self._conn.mav.global_position_int_send(
            boot_ms, round(f.lat_deg * 1e7), round(f.lon_deg * 1e7),
            round((home_alt + f.alt_rel_m) * 1000), round(f.alt_rel_m * 1000),
            _clamp16(vn * 100), _clamp16(ve * 100), _clamp16(-f.climb_m_s * 100),
            round(f.heading_deg * 100) % 36000)

    def _send_version(self) -> None:
        self._conn.mav.autopilot_version_send(_CAPABILITIES, 0, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8,
                                              0, 0, 0)


def _mission_mode(mode: str) -> int:
    """MISSION_CURRENT.mission_mode: 1 when in a mission mode, 0 otherwise (MAVLink's meaning)."""
    return 1 if mode == modes.AUTO else 0


def _clamp16(v: float) -> int:
    return max(-32768, min(32767, int(round(v))))
