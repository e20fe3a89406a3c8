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
from ..mavlink import modes
from ..mavlink.autopilots import profile_of
from ..mavlink.compare import missions_equal
from ..mavlink.connection import bound_address, mavlink, open_mavfile, parse_connection
from ..mavlink.mission_server import DEFAULT_MAX_ITEMS, MissionServer
from ..mavlink.mission_store import MissionStore
from ..mavlink.signing import setup_signing
from ..mavlink.worker import EndpointWorker, peer_connect_string
from ..mission.flavour import LAYOUTS, Flavour
from ..mission.items import MISSION, Mission, MissionItem, home_item
from ..mission.wire import MISSION_TYPES
from .commands import VehicleCommands
from .faults import FaultDeviations, FaultMode, parse_fault
from .flight import Flight, Home
from .telemetry import VehicleTelemetry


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


class SimVehicle(VehicleCommands, VehicleTelemetry, EndpointWorker):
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

    def __init__(
        self,
        listen: str = "udpin:127.0.0.1:14550",
        *,
        flavour: Flavour | str = Flavour.ARDUPILOT,
        fault: FaultMode | str | None = None,
        speedup: float = 1.0,
        home: Home | tuple | None = None,
        system_id: int = 1,
        component_id: int = 1,
        upload_timeout_s: float = 5.0,
        request_retry_s: float = 0.25,
        heartbeat_period_s: float = 1.0,
        position_period_s: float = 0.2,
        step_period_s: float = 0.02,
        default_speed_m_s: float = 22.0,
        max_items: int = DEFAULT_MAX_ITEMS,
        fail_result: int = mavlink.MAV_MISSION_ERROR,
        legacy_requests: bool | None = None,
        signing_key: bytes | None = None,
    ):
        flavour = Flavour.parse(flavour, allowed=LAYOUTS)
        if not (speedup > 0 and math.isfinite(speedup)):
            raise InputError("speedup", speedup, "must be a finite number > 0")
        for name, v in (
            ("upload_timeout_s", upload_timeout_s),
            ("request_retry_s", request_retry_s),
            ("heartbeat_period_s", heartbeat_period_s),
            ("position_period_s", position_period_s),
            ("step_period_s", step_period_s),
        ):
            if not v > 0:
                raise InputError(name, v, "must be > 0")
        self.endpoint = parse_connection(listen, "listen")
        if self.endpoint.kind not in ("udpin", "udpout", "tcpin"):
            raise InputError("listen", listen, "the simulated vehicle takes udpin:, udpout: or tcpin:")
        self.listen = listen
        self.signing_key = signing_key
        self.signing_guard = None  # the SigningGuard (counters) once started with a key
        self.flavour = flavour
        self.modes = modes.mode_table(flavour, mavlink.MAV_TYPE_FIXED_WING)
        self.profile = profile_of(flavour, mavlink.MAV_TYPE_FIXED_WING)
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
        self._fault = parse_fault(fault)
        self.fail_result = int(fail_result)
        self._server_args = dict(
            flavour=flavour,
            upload_timeout_s=upload_timeout_s,
            request_retry_s=request_retry_s,
            max_items=max_items,
            legacy_requests=legacy_requests,
        )
        self.server: MissionServer | None = None
        self._stop = threading.Event()
        self._started = threading.Event()
        self.address: tuple[str, int] | None = None
        self.error: BaseException | None = None
        self._last_current = None
        self._boot = time.monotonic()

    # -- lifecycle -------------------------------------------------------------------------
    def start(self) -> SimVehicle:
        """Open the connection and run the vehicle thread; returns self."""
        if self._thread is not None:
            raise RuntimeError("vehicle already started")
        conn = open_mavfile(self.endpoint, source_system=self.system_id, source_component=self.component_id)
        if self.signing_key is not None:
            self.signing_guard = setup_signing(conn, self.signing_key)
        self._conn = conn
        self.address = (
            bound_address(conn) if self.endpoint.kind != "udpout" else (self.endpoint.host, self.endpoint.port)
        )
        self.server = MissionServer(
            conn.mav,
            self.store,
            system_id=self.system_id,
            component_id=self.component_id,
            home_item=self._home_item,
            on_commit=self._on_commit,
            deviations=FaultDeviations(self._fault, self.fail_result),
            profile=self.profile,
            **self._server_args,
        )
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
        return self._fault

    @fault.setter
    def fault(self, value) -> None:
        self._fault = parse_fault(value)
        if self.server is not None:
            with self._lock:
                self.server.deviations = FaultDeviations(self._fault, self.fail_result)

    @property
    def stats(self):
        return self.server.stats if self.server else None

    def mission(self, mission_type: int = MISSION) -> Mission:
        """The committed mission of ``mission_type`` (MISSION, FENCE or RALLY)."""
        return self.store.get(mission_type)

    def holds(self, mission: Mission) -> bool:
        """Whether the committed mission of ``mission``'s type is what this vehicle stores of
        ``mission`` (its autopilot's stored form, :meth:`AutopilotProfile.stored`)."""
        return missions_equal(mission, self.mission(mission.mission_type), self.profile)

    def missions(self) -> dict[int, Mission]:
        return {t: self.store.get(t) for t in MISSION_TYPES}

    def set_mission(self, mission: Mission) -> None:
        """Commit ``mission`` directly (as if uploaded; what the vehicle stores of it), e.g. the
        old mission of a test."""
        mission = self.profile.stored_mission(mission)
        with self._lock:
            self.store.set(mission)
            if mission.mission_type == MISSION:
                self.flight.load(mission)

    def state(self) -> VehicleState:
        with self._lock:
            f = self.flight
            home_alt = f.home.alt_m if f.home else 0.0
            return VehicleState(
                f.lat_deg,
                f.lon_deg,
                f.alt_rel_m,
                home_alt + f.alt_rel_m,
                f.heading_deg,
                f.groundspeed_m_s,
                f.armed,
                f.mode,
                f.current,
                f.mission_state,
                f.home,
                tuple(f.reached),
                f.sim_time_s,
                tuple(self.store.version(t) for t in MISSION_TYPES),
            )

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
