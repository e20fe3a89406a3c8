"""The simulated vehicle (the SITL link): an ArduCopter, ArduPlane, PX4 multicopter or PX4
fixed wing on a MAVLink 2 connection, run in a thread of its own so tests, benchmarks and the
replanner can embed it (``mavplan sitl`` runs it as a process). What the real autopilot does
is the rule: each behaviour imitates what ArduPilot 4.7-dev and PX4 main do, as measured on
their SITL and read in their source; ``docs/link.md`` has the table, row by row.

It speaks as system 1, component 1, with HEARTBEAT.type of its kind (MAV_TYPE_QUADROTOR or
MAV_TYPE_FIXED_WING, :data:`~mavplan.mavlink.autopilots.MAV_TYPE_OF`) and the autopilot field
of its flavour; its mode numbers are that autopilot's (:mod:`mavplan.mavlink.modes`), and it
stores of each item what that autopilot stores (:mod:`mavplan.mavlink.autopilots`).

- the mission protocol (MISSION, FENCE, RALLY): :mod:`mavplan.mavlink.mission_server` with the
  autopilot's :class:`~mavplan.mavlink.server_rules.ProtocolRules` (ArduPilot writes items as
  they arrive, PX4 commits atomically, ...), and the failure modes of :mod:`.faults` on top;
- commands (:mod:`.commands`) and mission state per autopilot (:mod:`.ardupilot`, :mod:`.px4`);
- telemetry (:mod:`.telemetry`): what the autopilot streams unasked, SET_MESSAGE_INTERVAL;
- flight (:mod:`.flight`): kinematics at ``speedup`` times real time.

Time: the autopilot's timers, stream rates and readiness delays are in simulated seconds (wall
seconds times ``speedup``), as on a SITL run faster than real time. Two floors keep a loaded
machine from failing a healthy ground station at high speedup: the protocol's re-request period
is at least :data:`RETRY_FLOOR_S` and its give-up time :data:`TIMEOUT_FLOOR_S` (wall s), and the
auto-disarm delay at least :data:`BEHAVIOUR_FLOOR_S` (wall s); every stream is sent at most
every :data:`~.telemetry.MIN_STREAM_PERIOD_S` (wall s). ``readiness``: the boot delays (ready,
home, arming) as measured (True, or a scale factor) or none (False).

Listening: ``udpin:HOST:PORT`` (answers whoever sends; port 0 picks a free port, see
:attr:`SimVehicle.address`), ``udpout:HOST:PORT`` (sends to a ground station listening there, as
PX4 SITL does on 14540) or ``tcpin:HOST:PORT`` (a TCP server, as ArduPilot SITL on 5760). All
ground stations on one socket share one channel (one set of stream intervals).
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass

from ..errors import InputError
from ..mavlink import modes
from ..mavlink.autopilots import MAV_TYPE_OF, VehicleKind, profile_of
from ..mavlink.compare import missions_equal
from ..mavlink.connection import bound_address, mavlink, open_mavfile, parse_connection
from ..mavlink.mission_server import DEFAULT_MAX_ITEMS, MissionServer
from ..mavlink.mission_store import MissionStore
from ..mavlink.server_rules import rules_of
from ..mavlink.signing import setup_signing
from ..mavlink.worker import EndpointWorker, peer_connect_string
from ..mission.flavour import LAYOUTS, Flavour
from ..mission.items import FENCE, MISSION, Mission, MissionItem, home_item
from ..mission.wire import MISSION_TYPES
from .ardupilot import ArduPilot
from .behaviour import MISSION_STATE_NAMES
from .commands import VehicleCommands
from .faults import FaultDeviations, FaultMode, parse_fault
from .flight import Flight, Home
from .px4 import PX4
from .telemetry import VehicleTelemetry

#: Wall-clock floors of the protocol timers (s): at x500 ArduPilot's 1 s re-request would be
#: 2 ms and its 8 s give-up 16 ms, shorter than a Python ground station's pause under load.
RETRY_FLOOR_S = 0.05
TIMEOUT_FLOOR_S = 1.0
#: Wall-clock floor of the behaviour's delays (auto-disarm), s.
BEHAVIOUR_FLOOR_S = 0.5
VEHICLES = (VehicleKind.COPTER, VehicleKind.PLANE)


@dataclass(frozen=True)
class VehicleState:
    """A snapshot of the simulated vehicle. Positions in WGS84 degrees; ``alt_m`` above home,
    ``alt_amsl_m`` above mean sea level; speeds in m/s; ``sim_time_s`` simulated seconds;
    ``reached``: seqs of the NAV items completed since the mission was started;
    ``mission_state``: MISSION_CURRENT's, by name (``"ACTIVE"``)."""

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


def default_vehicle(flavour: Flavour | str) -> VehicleKind:
    """Plane for ArduPilot (mavplan's fixed-wing), copter for PX4 (PX4 SIH's default quad)."""
    return VehicleKind.COPTER if Flavour.parse(flavour) is Flavour.PX4 else VehicleKind.PLANE


class SimVehicle(VehicleCommands, VehicleTelemetry, EndpointWorker):
    """A simulated autopilot on ``listen``; see the module doc.

    ``flavour``: ``"ardupilot"`` or ``"px4"``; ``vehicle``: ``"copter"`` or ``"plane"`` (default
    :func:`default_vehicle`); ``fault``: a :class:`FaultMode` or its name; ``speedup``: time
    acceleration; ``home``: (lat_deg, lon_deg, alt_amsl_m) or a Home, its GPS position (with
    none, the simulator, which has no GPS, takes the home of the first mission uploaded);
    ``readiness``: True (the measured boot delays), False (none) or a scale factor;
    ``upload_timeout_s``, ``request_retry_s``, ``heartbeat_period_s``, ``position_period_s``:
    wall-second overrides of the autopilot's timers and streams; ``default_speed_m_s``: cruise
    speed; ``auto_options``: ArduCopter's AUTO_OPTIONS; ``px4_set_mission_current``: answer
    DO_SET_MISSION_CURRENT as a newer PX4; ``signing_key``: 32 bytes (MAVLink 2 signing).

    Use :meth:`start` / :meth:`stop` (or ``with``); :meth:`mission` and :meth:`state` read the
    stored missions and the position from any thread.
    """

    def __init__(
        self,
        listen: str = "udpin:127.0.0.1:14550",
        *,
        flavour: Flavour | str = Flavour.ARDUPILOT,
        vehicle: VehicleKind | str | None = None,
        fault: FaultMode | str | None = None,
        speedup: float = 1.0,
        home: Home | tuple | None = None,
        system_id: int = 1,
        component_id: int = 1,
        readiness: bool | float = True,
        upload_timeout_s: float | None = None,
        request_retry_s: float | None = None,
        heartbeat_period_s: float | None = None,
        position_period_s: float | None = None,
        step_period_s: float = 0.02,
        default_speed_m_s: float | None = None,
        max_items: int = DEFAULT_MAX_ITEMS,
        fail_result: int = mavlink.MAV_MISSION_ERROR,
        legacy_requests: bool | None = None,
        auto_options: int = 0,
        px4_set_mission_current: bool = False,
        signing_key: bytes | None = None,
    ):
        flavour = Flavour.parse(flavour, allowed=LAYOUTS)
        kind = VehicleKind(str(vehicle).lower()) if vehicle is not None else default_vehicle(flavour)
        if kind not in VEHICLES:
            raise InputError("vehicle", vehicle, "must be copter or plane")
        if not (speedup > 0 and math.isfinite(speedup)):
            raise InputError("speedup", speedup, "must be a finite number > 0")
        for name, v in (
            ("upload_timeout_s", upload_timeout_s),
            ("request_retry_s", request_retry_s),
            ("heartbeat_period_s", heartbeat_period_s),
            ("position_period_s", position_period_s),
            ("step_period_s", step_period_s),
        ):
            if v is not None and not v > 0:
                raise InputError(name, v, "must be > 0")
        scale = float(readiness) if not isinstance(readiness, bool) else (1.0 if readiness else 0.0)
        if not (scale >= 0 and math.isfinite(scale)):
            raise InputError("readiness", readiness, "must be True, False or a scale >= 0")
        self.endpoint = parse_connection(listen, "listen")
        if self.endpoint.kind not in ("udpin", "udpout", "tcpin"):
            raise InputError("listen", listen, "the simulated vehicle takes udpin:, udpout: or tcpin:")
        self.listen = listen
        self.signing_key = signing_key
        self.signing_guard = None  # the SigningGuard (counters) once started with a key
        self.flavour, self.kind = flavour, kind
        self.mav_type = MAV_TYPE_OF[kind]
        self.modes = modes.mode_table(flavour, self.mav_type)
        self.profile = profile_of(flavour, self.mav_type)
        self.speedup = float(speedup)
        self.readiness = scale
        self.system_id, self.component_id = system_id, component_id
        self.heartbeat_period_s, self.position_period_s = heartbeat_period_s, position_period_s
        self.step_period_s = step_period_s
        self.store = MissionStore()
        self._lock = threading.RLock()
        copter = kind is VehicleKind.COPTER
        if flavour is Flavour.PX4:
            self.ap = PX4(self, copter=copter, set_mission_current=px4_set_mission_current)
        else:
            self.ap = ArduPilot(self, copter=copter, auto_options=auto_options)
        self.flight = Flight(rules=self.ap.flight_rules, default_speed_m_s=default_speed_m_s)
        self.flight.mode = self.ap.boot_mode
        if home is not None and not isinstance(home, Home):
            home = Home(*home)
        if home is not None:
            self.flight.set_home(home) if scale == 0 else self.ap.hold_home(home)
        self._fault = parse_fault(fault)
        self.fail_result = int(fail_result)
        rules = rules_of(flavour)
        self._server_args = dict(
            flavour=flavour,
            rules=rules,
            upload_timeout_s=upload_timeout_s or max(rules.timeout_s / self.speedup, TIMEOUT_FLOOR_S),
            request_retry_s=request_retry_s or max(rules.retry_s / self.speedup, RETRY_FLOOR_S),
            max_items=max_items,
            legacy_requests=legacy_requests,
        )
        self.server: MissionServer | None = None
        self._stop = threading.Event()
        self._started = threading.Event()
        self.address: tuple[str, int] | None = None
        self._gcs_seen = False
        self._text_id = 0
        self._boot = time.monotonic()
        self._init_streams()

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
            ready=self.ap.ready,
            text=self.text,
            on_commit=self._on_commit,
            deviations=FaultDeviations(self._fault, self.fail_result),
            profile=self.profile,
            **self._server_args,
        )
        self._boot = time.monotonic()
        self._spawn(f"SimVehicle[{self.listen}]")
        self._started.wait(5.0)
        return self

    @property
    def connect_string(self) -> str:
        """The connection string a ground station on this machine uses to reach the vehicle."""
        return peer_connect_string(self.endpoint, self.address)

    def sim_now(self) -> float:
        """Simulated seconds since the vehicle started (booted)."""
        return (time.monotonic() - self._boot) * self.speedup

    def wall_floor(self, sim_s: float) -> float:
        """``sim_s`` simulated seconds, but no less than :data:`BEHAVIOUR_FLOOR_S` of wall time."""
        return max(sim_s, BEHAVIOUR_FLOOR_S * self.speedup)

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
        """The stored mission of ``mission_type`` (MISSION, FENCE or RALLY)."""
        return self.store.get(mission_type)

    def holds(self, mission: Mission) -> bool:
        """Whether the stored mission of ``mission``'s type is what this vehicle stores of
        ``mission`` (its autopilot's stored form, :meth:`AutopilotProfile.stored`)."""
        return missions_equal(mission, self.mission(mission.mission_type), self.profile)

    def missions(self) -> dict[int, Mission]:
        return {t: self.store.get(t) for t in MISSION_TYPES}

    def set_mission(self, mission: Mission) -> None:
        """Store ``mission`` directly (what the vehicle stores of it), e.g. the old mission of a test."""
        mission = self.profile.stored_mission(mission)
        with self._lock:
            self.store.set(mission)
            self._on_commit(mission, (0, 0))

    def state(self) -> VehicleState:
        with self._lock:
            f = self.flight
            home_alt = f.home.alt_m if f.home else 0.0
            seq, _, state, _ = self.ap.mission_current()
            return VehicleState(
                f.lat_deg,
                f.lon_deg,
                f.alt_rel_m,
                home_alt + f.alt_rel_m,
                f.heading_deg,
                f.groundspeed_m_s,
                f.armed,
                f.mode,
                seq,
                MISSION_STATE_NAMES.get(state, "UNKNOWN"),
                f.home,
                tuple(f.reached),
                self.sim_now(),
                tuple(self.store.version(t) for t in MISSION_TYPES),
            )

    def arm(self, force: bool = False) -> bool:
        """Arm as COMPONENT_ARM_DISARM would (True when it armed)."""
        with self._lock:
            return self.ap.arm(force) == mavlink.MAV_RESULT_ACCEPTED

    def start_mission(self) -> bool:
        """MISSION_START(0) as a ground station sends it (True when ACCEPTED)."""
        with self._lock:
            return self.ap.mission_start(0.0, 0.0) == mavlink.MAV_RESULT_ACCEPTED

    # -- what the behaviours use -------------------------------------------------------------
    def text(self, severity: int, text: str) -> None:
        """STATUSTEXT, in chunks of 50 characters (PX4: only once a GCS HEARTBEAT was heard)."""
        if self._conn is None or (self.ap.text_needs_gcs and not self._gcs_seen):
            return
        data = text.encode()[:200]
        chunks = [data[i : i + 50] for i in range(0, len(data), 50)] or [b""]
        self._text_id = (self._text_id % 65535) + 1
        for i, chunk in enumerate(chunks):
            self._conn.mav.statustext_send(severity, chunk, self._text_id if len(chunks) > 1 else 0, i)

    def erase_fence(self) -> None:
        self.store.set(Mission((), FENCE))

    # -- internals -------------------------------------------------------------------------
    def _home_item(self) -> MissionItem | None:
        h = self.flight.home
        return None if h is None else home_item(h.lat_deg, h.lon_deg, h.alt_m)

    def _on_commit(self, mission: Mission, sender: tuple[int, int]) -> None:
        with self._lock:
            if mission.mission_type == MISSION:
                f = self.flight
                if f.home is None and not f.armed and self.ap._home_due is None:
                    home = f.home_from(mission)
                    if home is not None:
                        f.set_home(home)
                        self.send_home()
                self.ap.on_mission(mission, self.server.last_current if self.server else None)
            elif mission.mission_type == FENCE:
                self.ap.on_fence(mission)

    def _run(self) -> None:
        conn = self._conn
        now = time.monotonic()
        last_step = now
        self._started.set()
        while not self._stop.is_set():
            self._read_all(conn)
            now = time.monotonic()
            with self._lock:
                self.ap.tick()
                if now - last_step >= self.step_period_s:
                    events = self.flight.step((now - last_step) * self.speedup)
                    last_step = now
                    for ev in events:
                        self.ap.on_event(ev)
                self._send_streams(now)
                self.server.tick(now)
                wake = min(self._next_stream_due(), last_step + self.step_period_s)
                due = self.server.next_deadline()
            if due is not None:
                wake = min(wake, due)
            self._wait(conn, max(0.0, min(wake - time.monotonic(), 0.05)))

    # -- messages --------------------------------------------------------------------------
    def _handle(self, m) -> None:
        t = m.get_type()
        if t == "BAD_DATA" or m.get_srcSystem() == self.system_id:
            return
        with self._lock:
            if t == "HEARTBEAT" and m.type == mavlink.MAV_TYPE_GCS:
                self._gcs_seen = True
            if self.server.handle(m):
                return
            handler = getattr(self, "_on_" + t.lower(), None)
            if handler is not None:
                handler(m)
