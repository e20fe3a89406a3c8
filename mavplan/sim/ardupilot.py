"""ArduCopter and ArduPlane (4.7-dev, measured on their SITL: ``docs/link.md``), as a
:class:`~.behaviour.Behaviour` of the simulated vehicle.

Source: ``ArduCopter/GCS_MAVLink_Copter.cpp`` (``handle_MAV_CMD_MISSION_START``),
``ArduCopter/mode_auto.cpp`` (``ModeAuto::init``, ``allows_arming``, ``run``),
``ArduPlane/commands_logic.cpp`` (``Plane::start_command``, ``exit_mission_callback``),
``libraries/GCS_MAVLink/GCS_Common.cpp`` (``handle_command_do_set_mission_current``,
``handle_mission_set_current``, ``send_mission_current``, ``set_message_interval``),
``libraries/AP_Mission/AP_Mission.cpp`` (``start_or_resume``, ``stop``, ``complete``),
``libraries/GCS_MAVLink/GCS_MAVLink_Parameters.cpp`` (default stream rates: Copter 0, Plane 1 Hz).
"""

from __future__ import annotations

from ..mavlink import modes
from ..mavlink.connection import mavlink
from ..mission.items import MISSION, Mission, home_item
from .behaviour import (
    ACCEPTED,
    DENIED,
    FAILED,
    GLOBAL_POSITION_INT,
    HEARTBEAT,
    HOME_POSITION,
    MISSION_CURRENT,
    MISSION_ITEM_REACHED,
    Behaviour,
)
from .flight import FlightRules

_CRIT, _INFO, _WARN = mavlink.MAV_SEVERITY_CRITICAL, mavlink.MAV_SEVERITY_INFO, mavlink.MAV_SEVERITY_WARNING
_POLYGONS = (mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION)
#: AUTO_OPTIONS bits (ArduCopter/Parameters.cpp): 0 allow arming in AUTO, 1 take off without raising the throttle.
AUTO_ALLOW_ARMING, AUTO_ALLOW_TAKEOFF = 1, 2
#: A circles-only fence that replaces one with a polygon is erased this long after (s, simulated).
FENCE_ERASE_S = 3.0
#: ArduPlane moves home to its GPS position every ~6 s (sim) while disarmed (Plane::update_home,
#: "every 5s at most"); measured on its SITL: HOME_POSITION every 6.0 s, and a cleared mission
#: lists item 0 (home) again, count 1, at the next update (docs/link.md).
PLANE_HOME_UPDATE_S = 6.0


class ArduPilot(Behaviour):
    """ArduCopter (``copter``) or ArduPlane; ``auto_options``: ArduCopter's AUTO_OPTIONS."""

    settable = frozenset({GLOBAL_POSITION_INT, MISSION_CURRENT, HOME_POSITION, HEARTBEAT, MISSION_ITEM_REACHED})

    def __init__(self, v, *, copter: bool, auto_options: int = 0):
        super().__init__(v)
        self.copter = copter
        self.auto_options = int(auto_options)
        self.name = "ArduCopter" if copter else "ArduPlane"
        self.flight_rules = FlightRules(
            home_at_seq0=True,
            copter=copter,
            takeoff_lifts_off=True,
            needs_auto_armed=copter,
            rtl_item="land" if copter else "mode",
            at_end="hold" if copter else "rtl",
            cruise_m_s=10.0 if copter else 22.0,  # WPNAV_SPEED 1000 cm/s; AIRSPEED_CRUISE 22
            climb_m_s=2.5 if copter else 5.0,  # WPNAV_SPEED_UP 250 cm/s
            rtl_alt_m=15.0 if copter else 100.0,  # RTL_ALT 1500 cm; ALT_HOLD_RTL 100 m
        )
        # r10_readiness (simulated s since boot): "ArduPilot Ready", home, first successful arm
        self.ready_s, self.home_s, self.arm_s = (2.5, 19.8, 42.5) if copter else (2.1, 10.06, 23.5)
        self.disarm_s = 10.0 if copter else None  # DISARM_DELAY (ArduPlane: none seen in 30 s)
        # r08_telemetry: Copter streams nothing unasked (MAVn_* 0), Plane 1 Hz, HOME_POSITION ~1/6 s
        self.streams = {} if copter else {GLOBAL_POSITION_INT: 1.0, MISSION_CURRENT: 1.0, HOME_POSITION: 6.0}
        self.boot_mode = "STABILIZE" if copter else modes.MANUAL
        self._fence_polygon = False
        self._erase_fence_at: float | None = None
        self._restart_text_at = -1e9
        self._home_update_at = 0.0

    # -- readiness -----------------------------------------------------------------------------
    def tick(self) -> None:
        if not self._said_ready and self.ready():
            self._said_ready = True
            self.v.text(_INFO, "ArduPilot Ready")
        super().tick()
        f = self.f
        if self.copter and self.auto_options & AUTO_ALLOW_TAKEOFF and f.armed and f.mode == modes.AUTO:
            f.auto_armed = True  # ModeAuto::takeoff_run
        if not self.copter and not f.armed and f.home is not None and self.v.sim_now() >= self._home_update_at:
            self._home_update_at = self.v.sim_now() + PLANE_HOME_UPDATE_S
            if not len(self.v.store.get(MISSION)):
                h = f.home
                self.v.store.write(home_item(h.lat_deg, h.lon_deg, h.alt_m))
        if self._erase_fence_at is not None and self.v.sim_now() >= self._erase_fence_at:
            self._erase_fence_at = None
            self.v.erase_fence()

    def auto_disarm(self) -> None:
        super().auto_disarm()
        self.v.text(_INFO, "Disarming motors")

    # -- arming and modes ----------------------------------------------------------------------
    def arm(self, force: bool) -> int:
        f = self.f
        if f.armed:
            return ACCEPTED
        if not force:
            why = None
            if not (f.has_position and self.at(self.arm_s)):
                why = "Need Position Estimate" if f.has_position else "AHRS: waiting for home"
                why = why if self.copter or not f.has_position else "Gyros inconsistent"
            elif (
                self.copter
                and f.mode in (modes.RTL, modes.LAND)
                or (self.copter and f.mode == modes.AUTO and not self.auto_options & AUTO_ALLOW_ARMING)
            ):
                why = f"{f.mode} mode not armable"  # ModeAuto::allows_arming: AUTO_OPTIONS bit 0
            if why:
                self.v.text(_CRIT, "Arm: " + why)
                return FAILED
        f.armed, f.ground_s = True, 0.0
        self.v.text(_INFO, "Arming motors" if self.copter else "Throttle armed")
        return ACCEPTED

    def set_mode(self, base_mode: int, custom: float, sub: float) -> int:
        if not base_mode & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return DENIED  # GCS_MAVLINK::handle_command_do_set_mode: only custom modes
        name = self.v.modes.name(int(custom))
        if name is None:
            self.v.text(_WARN, f"No such mode {int(custom)}")
            return FAILED
        if name == "INITIALISING":
            self.v.text(_WARN, "Flight mode change failed")
            return FAILED
        return self.enter(name)

    def enter(self, mode: str) -> int:
        """Copter::set_mode / Plane::set_mode: AUTO starts or resumes the mission; leaving AUTO
        stops it (AP_Mission::stop, the index is kept)."""
        f = self.f
        if mode == modes.AUTO:
            n_real = len(f.mission) - 1
            if self.copter and f.armed and not f.airborne:  # mission.starts_with_takeoff_cmd()
                seq = f.current if f.started and not f.complete else f.first_nav()
                first = f.mission[seq] if 0 < seq < len(f.mission) else None
                if first is None or first.command != mavlink.MAV_CMD_NAV_TAKEOFF:
                    self.v.text(_CRIT, "Auto: Missing Takeoff Cmd")
                    self.v.text(_CRIT, "Mode change to AUTO failed: init failed")
                    return FAILED
            f.set_mode(modes.AUTO)
            if n_real <= 0:
                if not self.copter:  # Plane::exit_mission_callback
                    f.set_mode(modes.RTL)
                    self.v.text(_INFO, "Mission complete, changing mode to RTL")
                return ACCEPTED
            if not f.running:
                if f.complete or not f.started:
                    f.start()
                else:
                    f.running = True  # resume at the kept index (MIS_RESTART 0)
            return ACCEPTED
        if f.mode == modes.AUTO and f.running:
            f.running = False
        f.set_mode(mode)
        return ACCEPTED

    def mission_start(self, p1: float, p2: float) -> int:
        if p1 or p2:
            return DENIED  # handle_MAV_CMD_MISSION_START: first/last item not supported
        if self.enter(modes.AUTO) != ACCEPTED:
            return FAILED
        self.f.auto_armed = True
        return ACCEPTED

    # -- set-current ---------------------------------------------------------------------------
    def do_set_mission_current(self, p1: float, p2: float) -> int:
        f = self.f
        if not (p1 >= 0) or not len(f.mission):
            return DENIED
        seq = max(1, int(p1))
        if not 0 <= seq < len(f.mission):
            return DENIED
        # AP_Mission::set_current_cmd loads the next NAV command at or after the index: a DO item
        # made current reads back as the waypoint after it (measured: seq 2, a DO_CHANGE_SPEED, -> 3)
        f.set_current(self._nav_at_or_after(seq))
        if p2 == 1:  # reset the mission and resume it, whatever the mode
            f.running = f.started = True
        self.v.send_mission_current()
        return ACCEPTED

    def _nav_at_or_after(self, seq: int) -> int:
        for it in self.f.mission.items[seq:]:
            if it.command < 100:  # MAV_CMD numbers below 100 are NAV commands
                return it.seq
        return seq

    def mission_set_current(self, seq: int) -> None:
        f = self.f
        if not 0 <= seq < len(f.mission):
            return  # silently ignored
        f.set_current(self._nav_at_or_after(max(1, seq)) if len(f.mission) > 1 else seq)
        self.v.send_mission_current(seq=seq)  # the requested seq is echoed

    # -- mission -------------------------------------------------------------------------------
    def mission_current(self) -> tuple[int, int, int, int]:
        f = self.f
        n = len(f.mission)
        if n < 2:
            state = mavlink.MISSION_STATE_NO_MISSION
        elif f.complete:
            state = mavlink.MISSION_STATE_COMPLETE
        elif f.running:
            state = mavlink.MISSION_STATE_ACTIVE
        else:
            state = mavlink.MISSION_STATE_NOT_STARTED
        seq = 0 if f.complete else f.current
        return seq, max(n - 1, 0), state, 1 if f.mode == modes.AUTO else 0

    def on_mission(self, mission: Mission, current) -> None:
        f = self.f
        restart = self.copter and f.flying and f.mode == modes.AUTO and f.running
        # ArduCopter restarts the current command toward the new item (ModeAuto::run,
        # mis_change_detector); ArduPlane goes on flying the command it has (AP_Mission's _nav_cmd)
        f.load(mission, keep_item=not self.copter)
        if restart:
            now = self.v.sim_now()
            if now - self._restart_text_at >= 1.0:
                self._restart_text_at = now
                ok = f.current < len(mission)
                self.v.text(_CRIT, "Auto mission changed, restarted command" if ok else
                            "Auto mission changed but failed to restart command")  # fmt: skip

    def on_fence(self, fence: Mission) -> None:
        """AC_PolyFence_loader: ``write_fence`` sets FENCE_TOTAL to 0 for fewer than 3 polygon
        vertices, and ``update`` formats (erases) the fence when the total went to 0; so a
        circles-only fence that replaces one with a polygon vanishes about 3 s later."""
        polygon = sum(1 for it in fence.items if it.command in _POLYGONS) >= 3
        if self._fence_polygon and not polygon and len(fence):
            self._erase_fence_at = self.v.sim_now() + FENCE_ERASE_S
        self._fence_polygon = polygon

    def on_event(self, ev: tuple) -> None:
        super().on_event(ev)
        if ev[0] == "landed":
            self.v.text(_INFO, "Disarming motors")
