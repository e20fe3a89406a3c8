"""What the simulated vehicle's autopilot does, as a :class:`Behaviour` per autopilot and kind of
vehicle (:mod:`.ardupilot`: ArduCopter, ArduPlane; :mod:`.px4`: PX4 multicopter and fixed
wing): how it answers its commands, its mission state, when it is ready, and which telemetry it
streams unasked. The vehicle (:class:`~.vehicle.SimVehicle`) does the I/O and asks its
behaviour; each rule cites the autopilot's source and the measurement on its SITL
(``docs/link.md`` has the table).

Times here are the autopilot's own, in simulated seconds since boot (``v.sim_now()``).
"""

from __future__ import annotations

import math

from ..mavlink import modes
from ..mavlink.connection import mavlink
from .flight import FlightRules, Home

ACCEPTED = mavlink.MAV_RESULT_ACCEPTED
DENIED = mavlink.MAV_RESULT_DENIED
FAILED = mavlink.MAV_RESULT_FAILED
UNSUPPORTED = mavlink.MAV_RESULT_UNSUPPORTED
TEMPORARILY_REJECTED = mavlink.MAV_RESULT_TEMPORARILY_REJECTED
#: COMPONENT_ARM_DISARM param2 that forces arming or disarming (ArduPilot and PX4).
FORCE_MAGIC = 21196

GLOBAL_POSITION_INT = mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT
MISSION_CURRENT = mavlink.MAVLINK_MSG_ID_MISSION_CURRENT
HOME_POSITION = mavlink.MAVLINK_MSG_ID_HOME_POSITION
MISSION_ITEM_REACHED = mavlink.MAVLINK_MSG_ID_MISSION_ITEM_REACHED
HEARTBEAT = mavlink.MAVLINK_MSG_ID_HEARTBEAT


#: MISSION_CURRENT.mission_state by name (as :attr:`VehicleState.mission_state` gives it).
MISSION_STATE_NAMES = {
    mavlink.MISSION_STATE_UNKNOWN: "UNKNOWN",
    mavlink.MISSION_STATE_NO_MISSION: "NO_MISSION",
    mavlink.MISSION_STATE_NOT_STARTED: "NOT_STARTED",
    mavlink.MISSION_STATE_ACTIVE: "ACTIVE",
    mavlink.MISSION_STATE_PAUSED: "PAUSED",
    mavlink.MISSION_STATE_COMPLETE: "COMPLETE",
}


class Behaviour:
    """The autopilot of a simulated vehicle ``v`` (see the module doc). Subclasses set:

    ``name``; ``flight_rules`` (:class:`~.flight.FlightRules`); readiness in simulated s since
    boot: ``ready_s`` (uploads taken), ``home_s`` (home set from the GPS), ``arm_s`` (arming
    allowed), ``heartbeat_s`` (first HEARTBEAT); ``disarm_s``: auto-disarm after that long
    armed on the ground without taking off (None: never); ``streams``: message id -> period
    (simulated s) of what it sends unasked; ``settable``: message ids SET_MESSAGE_INTERVAL
    takes (others are answered ``unsettable_result``); ``boot_mode``.
    """

    name = "autopilot"
    flight_rules = FlightRules()
    ready_s = home_s = arm_s = heartbeat_s = 0.0
    disarm_s: float | None = None
    streams: dict[int, float] = {}
    settable: frozenset = frozenset({GLOBAL_POSITION_INT, MISSION_CURRENT, HOME_POSITION, HEARTBEAT})
    unsettable_result = DENIED
    boot_mode = modes.LOITER
    mission_current_on_change = False
    text_needs_gcs = False

    def __init__(self, v):
        self.v = v
        self._home_due: Home | None = None
        self._said_ready = False

    @property
    def f(self):
        return self.v.flight

    # -- readiness ---------------------------------------------------------------------------
    def at(self, t_s: float) -> bool:
        """Whether ``t_s`` simulated seconds since boot (scaled by the vehicle's readiness) are past."""
        return self.v.sim_now() >= t_s * self.v.readiness

    def ready(self) -> bool:
        return self.at(self.ready_s)

    def hold_home(self, home: Home | None) -> None:
        """The vehicle's GPS home, set at ``home_s``."""
        self._home_due = home

    def tick(self) -> None:
        """Called every loop: readiness, home, auto-disarm."""
        if self._home_due is not None and self.at(self.home_s):
            home, self._home_due = self._home_due, None
            self.f.set_home(home)
            self.v.send_home()
        f = self.f
        if self.disarm_s is not None and f.armed and not f.airborne and f.ground_s >= self.v.wall_floor(self.disarm_s):
            self.auto_disarm()

    def auto_disarm(self) -> None:
        self.f.armed = self.f.auto_armed = False

    # -- commands ----------------------------------------------------------------------------
    def arm(self, force: bool) -> int:
        raise NotImplementedError

    def disarm(self, force: bool) -> int:
        self.f.armed = self.f.auto_armed = False
        return ACCEPTED

    def set_mode(self, base_mode: int, custom: float, sub: float) -> int:
        raise NotImplementedError

    def mission_start(self, p1: float, p2: float) -> int:
        raise NotImplementedError

    def do_set_mission_current(self, p1: float, p2: float) -> int:
        raise NotImplementedError

    def mission_set_current(self, seq: int) -> None:
        raise NotImplementedError

    def return_to_launch(self) -> int:
        if not self.f.has_position:
            return DENIED
        self.enter(modes.RTL)
        return ACCEPTED

    def enter(self, mode: str) -> int:
        """Switch to ``mode`` (a name of :mod:`mavplan.mavlink.modes`); a MAV_RESULT."""
        self.f.set_mode(mode)
        return ACCEPTED

    # -- mission -----------------------------------------------------------------------------
    def mission_current(self) -> tuple[int, int, int, int]:
        """MISSION_CURRENT's (seq, total, mission_state, mission_mode)."""
        raise NotImplementedError

    def on_mission(self, mission, current: int | None) -> None:
        """The stored MISSION changed (``current``: the seq flagged in the upload, if any)."""
        self.f.load(mission, current)

    def on_fence(self, fence) -> None:
        """The stored FENCE changed."""

    def on_event(self, ev: tuple) -> None:
        """An event of the flight (:meth:`~.flight.Flight.step`)."""
        if ev[0] == "reached":
            self.v.send_reached(ev[1])
        elif ev[0] == "mode" and ev[2]:
            self.v.text(mavlink.MAV_SEVERITY_INFO, ev[2])

    def slow_tick(self) -> None:
        """With each periodic MISSION_CURRENT."""

    def reached_value(self) -> int:
        """The seq a requested MISSION_ITEM_REACHED carries (the last reached, else 65535)."""
        return self.f.reached[-1] if self.f.reached else 65535


def finite(v: float) -> bool:
    return v is not None and math.isfinite(v)
