"""PX4 (main, v1.18-dev; measured on SIH quad and airplane: ``docs/link.md``), multicopter and
fixed wing, as a :class:`~.behaviour.Behaviour` of the simulated vehicle.

Source: ``src/modules/commander/Commander.cpp`` (``handle_command``: MISSION_START arms and
switches to AUTO.MISSION; DO_SET_MISSION_CURRENT falls to ``default``, UNSUPPORTED, in this
build), ``src/modules/navigator/navigator_main.cpp`` (MISSION_START's param1),
``src/modules/navigator/mission_base.cpp`` (``updateMavlinkMission``: the current item after
an upload), ``src/modules/mavlink/mavlink_mission.cpp`` (``handle_mission_set_current``,
``send``: MISSION_CURRENT and the repeated MISSION_ITEM_REACHED), ``streams/STATUSTEXT.hpp``
(texts only once a GCS was heard), ``ROMFS/px4fmu_common/init.d/rc.fw_defaults``
(``MIS_TKO_LAND_REQ 2``: a fixed-wing mission needs a landing).
"""

from __future__ import annotations

import math

from ..mavlink import modes
from ..mavlink.connection import mavlink
from ..mission.items import Mission
from .behaviour import (
    ACCEPTED,
    DENIED,
    FAILED,
    GLOBAL_POSITION_INT,
    HEARTBEAT,
    HOME_POSITION,
    MISSION_CURRENT,
    TEMPORARILY_REJECTED,
    UNSUPPORTED,
    Behaviour,
)
from .flight import FlightRules

_CRIT, _INFO = mavlink.MAV_SEVERITY_CRITICAL, mavlink.MAV_SEVERITY_INFO
_LANDINGS = (mavlink.MAV_CMD_NAV_LAND, mavlink.MAV_CMD_NAV_VTOL_LAND)
#: Modes a pilot flies by hand: not available without manual control once in the air.
_MANUAL = ("MANUAL", "STABILIZED", "ACRO", "RATTITUDE", "ALTCTL", "POSCTL")
#: mission_mode of MISSION_CURRENT: 1 in a mission mode, 2 suspended.
_IN_MISSION, _SUSPENDED = 1, 2


class PX4(Behaviour):
    """PX4 multicopter (``copter``) or fixed wing. ``set_mission_current``: answer
    DO_SET_MISSION_CURRENT as PX4 after PR #28105 does (default off: UNSUPPORTED, as measured)."""

    name = "PX4"
    settable = frozenset({GLOBAL_POSITION_INT, HOME_POSITION, HEARTBEAT})
    unsettable_result = FAILED  # MISSION_CURRENT, MISSION_ITEM_REACHED: not streams
    boot_mode = modes.LOITER
    mission_current_on_change = True
    text_needs_gcs = True
    # s12 (simulated s since boot): HEARTBEAT, home, arming; uploads work from the first HEARTBEAT
    heartbeat_s, home_s, arm_s, ready_s = 1.4, 2.2, 4.0, 0.0
    disarm_s = 11.0  # COM_DISARM_PRFLT
    #: s10: GLOBAL_POSITION_INT 50 Hz, MISSION_CURRENT ~1 Hz (the mission manager's), HOME_POSITION 0.5 Hz
    streams = {GLOBAL_POSITION_INT: 0.02, MISSION_CURRENT: 1.0, HOME_POSITION: 2.0}

    def __init__(self, v, *, copter: bool, set_mission_current: bool = False):
        super().__init__(v)
        self.copter = copter
        self.set_mission_current_supported = set_mission_current
        self.flight_rules = FlightRules(
            home_at_seq0=False,
            copter=copter,
            takeoff_lifts_off=False,
            rtl_item="mode",
            rtl_item_reached=True,
            reached_lost_before_rtl=True,
            at_end="loiter",
            cruise_m_s=5.0 if copter else 22.0,  # MPC_XY_CRUISE 5 (measured 4.9-5.0 m/s)
            climb_m_s=3.0 if copter else 5.0,
            descent_m_s=1.5 if copter else 2.0,
            land_m_s=0.7 if copter else 2.0,
            rtl_alt_m=30.0 if copter else 60.0,
        )
        self._preflight = False  # armed and not yet airborne since
        self._repeats = 0  # MISSION_ITEM_REACHED sent again this many more times
        self._last_reached: int | None = None

    # -- readiness -----------------------------------------------------------------------------
    def tick(self) -> None:
        if self.f.airborne:
            self._preflight = False
        super().tick()

    def auto_disarm(self) -> None:
        if self._preflight:  # only before take-off; a landing disarms at touch-down
            super().auto_disarm()
            self.v.text(_INFO, "Disarmed by auto preflight disarming")

    def valid(self) -> bool:
        """Whether the mission is valid (a fixed wing needs a landing: MIS_TKO_LAND_REQ 2)."""
        m = self.f.mission
        return len(m) > 0 and (self.copter or any(it.command in _LANDINGS for it in m.items))

    # -- arming and modes ----------------------------------------------------------------------
    def arm(self, force: bool) -> int:
        f = self.f
        if f.armed:
            return ACCEPTED
        if not force and not (f.has_position and self.at(self.arm_s)):
            self.v.text(_CRIT, "Arming denied: Resolve system health failures first")
            return TEMPORARILY_REJECTED
        f.armed, f.ground_s, self._preflight = True, 0.0, True
        self.v.text(_INFO, "Armed by external command")
        return ACCEPTED

    def set_mode(self, base_mode: int, custom: float, sub: float) -> int:
        """ACCEPTED whatever happens (measured: check the HEARTBEAT)."""
        if base_mode & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED and math.isfinite(custom) and math.isfinite(sub):
            name = self.v.modes.name(int(custom), int(sub))
            if name is not None:
                self.enter(name)
        return ACCEPTED

    def enter(self, mode: str) -> int:
        f = self.f
        if mode == modes.AUTO and not self.valid():
            self.v.text(_CRIT, "Switching to Mission is currently not available")
            return ACCEPTED
        if mode in _MANUAL and f.flying:
            self.v.text(_CRIT, f"Switching to {mode.title()} is currently not available")
            return ACCEPTED
        if mode == modes.AUTO:
            f.running = f.started = True
            self.v.text(_INFO, "Executing Mission")
        f.set_mode(mode)
        return ACCEPTED

    def mission_start(self, p1: float, p2: float) -> int:
        f = self.f
        if not self.valid():
            self.v.text(_CRIT, "Mission start denied! No valid mission")
            return DENIED
        if not (math.isfinite(p1) and -1 <= p1 < len(f.mission)):
            return DENIED
        if not f.armed:
            if self.arm(False) != ACCEPTED:
                return TEMPORARILY_REJECTED
            self.v.text(_INFO, "Armed by mission start")
        if p1 >= 0:
            f.set_current(int(p1))
        self.enter(modes.AUTO)
        return ACCEPTED

    def do_set_mission_current(self, p1: float, p2: float) -> int:
        if not self.set_mission_current_supported:
            return UNSUPPORTED  # Commander::handle_command's default branch
        if not (math.isfinite(p1) and self.f.set_current(int(p1))):
            return DENIED
        return ACCEPTED

    def mission_set_current(self, seq: int) -> None:
        if self.v.server.busy:
            return self.v.text(_CRIT, "WPM: IGN WP CURR CMD: Busy")
        if not self.f.set_current(seq):
            self.v.text(_CRIT, "WPM: WP CURR CMD: Not in list")

    # -- mission -------------------------------------------------------------------------------
    def mission_current(self) -> tuple[int, int, int, int]:
        f = self.f
        n = len(f.mission)
        in_mission = f.mode == modes.AUTO
        if not self.valid():
            state = mavlink.MISSION_STATE_NO_MISSION
        elif f.complete:
            state = mavlink.MISSION_STATE_COMPLETE
        elif in_mission:
            state = mavlink.MISSION_STATE_ACTIVE
        elif f.started and f.current > 0:
            state = mavlink.MISSION_STATE_PAUSED
        else:
            state = mavlink.MISSION_STATE_NOT_STARTED
        return f.current if n else 0, n if n else 65535, state, _IN_MISSION if in_mission else _SUSPENDED

    def on_mission(self, mission: Mission, current) -> None:
        """MissionBase::updateMavlinkMission: the last flagged item becomes current, else the
        old index clamped; an active mission flies to the (new) current item at once."""
        f = self.f
        if current is None:
            current = max(0, min(f.current, len(mission) - 1))
        f.load(mission, current)

    def on_event(self, ev: tuple) -> None:
        super().on_event(ev)
        if ev[0] == "reached":
            self._repeats, self._last_reached = 10, ev[1]  # "send the reached message another 10 times"
        elif ev[0] == "landed":
            self.v.text(_INFO, "Disarmed by landing")
            if self.f.mode == modes.RTL:
                self.f.set_mode(modes.LOITER)

    def slow_tick(self) -> None:
        """With each periodic MISSION_CURRENT (the mission manager's slow rate)."""
        if self._repeats > 0 and self._last_reached is not None:
            self._repeats -= 1
            self.v.send_reached(self._last_reached)
