"""Kinematic flight of the simulated vehicle along its mission (no I/O, no clock).

A point mass flies great-circle legs on the WGS84 ellipsoid (pyproj's Geod) at the mission's
speed (the last DO_CHANGE_SPEED's param2, m/s, else the cruise speed of its :class:`FlightRules`),
climbs and descends at their rates, and reports what happened as events. :meth:`Flight.step`
advances it by a span of simulated time, so any time acceleration is just a longer step; a leg
reached mid-step hands the rest of the step to the next leg.

A copter takes off and lands vertically; a plane climbs at its rate where it is (no runway).
Items: seq 0 of an ArduPilot mission is home, not flown; a NAV item with a position is flown
to (NAV_WAYPOINT: within its acceptance radius param2, then its hold time param1); NAV_TAKEOFF
climbs (reached at once when higher); NAV_LOITER_UNLIM stays; NAV_LOITER_TIME stays param1 s,
NAV_LOITER_TURNS param1 turns of radius param3 (60 m when 0); NAV_LOITER_TO_ALT reaches its
altitude; NAV_LAND descends and disarms; NAV_RETURN_TO_LAUNCH as the :class:`FlightRules` say;
DO_CHANGE_SPEED sets the speed (param2 > 0); other DO_ and CONDITION_ items are passed over.
Altitudes: z of GLOBAL_RELATIVE_ALT(_INT) and GLOBAL_TERRAIN_ALT(_INT) (terrain taken as flat)
is above home; z of GLOBAL(_INT) is above mean sea level. Modes: AUTO flies the mission while
it runs; RTL flies home at ``rtl_alt_m`` or higher (a copter then lands and disarms, a plane
circles home, held here as a point); LAND descends where it is; any other holds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from pymavlink.dialects.v20 import common as mavlink
from pyproj import Geod

from ..mavlink import modes
from ..mission.items import Mission, MissionItem

_GEOD = Geod(ellps="WGS84")
_ABSOLUTE = frozenset({mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_FRAME_GLOBAL_INT})
_NAV_MAX = 100  # MAV_CMD numbers below this are NAV commands
_RTL, _LAND, _TAKEOFF = (
    mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH,
    mavlink.MAV_CMD_NAV_LAND,
    mavlink.MAV_CMD_NAV_TAKEOFF,
)
AIRBORNE_M = 0.05


@dataclass(frozen=True)
class Home:
    """Home position: WGS84 degrees, altitude above mean sea level in m."""

    lat_deg: float
    lon_deg: float
    alt_m: float = 0.0


@dataclass(frozen=True)
class FlightRules:
    """How one autopilot on one kind of vehicle flies its mission (``docs/link.md``).

    ``home_at_seq0``: item 0 is home (ArduPilot); ``copter``: vertical take-off and landing;
    ``takeoff_lifts_off``: on the ground only a NAV_TAKEOFF leaves it (ArduPilot: Copter's
    ``ModeAuto::wp_run`` stays landed, Plane's ``suppress_throttle``), else any item does after
    a climb over home (PX4: "Climb to ... above home"); ``needs_auto_armed``: take-off waits for
    ``auto_armed`` (ArduCopter, ``ModeAuto::takeoff_run``); ``rtl_item``: ``"land"`` (fly home
    and land within the mission, reached at touch-down: ArduCopter) or ``"mode"`` (switch to
    RTL mode: ArduPlane ``Plane::start_command``, PX4); ``rtl_item_reached``: the RTL item is
    reported reached as it starts (PX4); ``reached_lost_before_rtl``: the last item before an
    RTL item is never reported (PX4's navigator sets ``seq_reached`` twice in one cycle);
    ``at_end``: after the last item ``"hold"`` (ArduCopter, mode kept), ``"rtl"`` (ArduPlane,
    "Mission complete, changing mode to RTL") or ``"loiter"`` (PX4, AUTO.LOITER);
    ``cruise_m_s``, ``climb_m_s``, ``descent_m_s`` (``land_m_s`` below 10 m), ``rtl_alt_m``.
    """

    home_at_seq0: bool = True
    copter: bool = False
    takeoff_lifts_off: bool = True
    needs_auto_armed: bool = False
    rtl_item: str = "mode"
    rtl_item_reached: bool = False
    reached_lost_before_rtl: bool = False
    at_end: str = "rtl"
    cruise_m_s: float = 22.0
    climb_m_s: float = 5.0
    descent_m_s: float = 1.5
    land_m_s: float = 0.5
    rtl_alt_m: float = 100.0


class Flight:
    """The vehicle's kinematic state and where it is in its mission.

    ``current``: the item being flown; ``running``: the mission runs (ArduPilot's
    ``AP_Mission`` RUNNING, PX4's mission active); ``complete``: it has ended; ``started``: it
    ran since it was loaded; ``auto_armed``: ArduCopter's flag; ``ground_s``: simulated seconds
    armed on the ground since arming or landing. :meth:`step` returns events: ``("reached",
    seq)``, ``("mode", name, text)``, ``("landed",)``, ``("complete",)``.
    """

    def __init__(self, *, rules: FlightRules | None = None, home: Home | None = None, default_speed_m_s=None):
        self.rules = rules or FlightRules()
        self.cruise_m_s = float(default_speed_m_s or self.rules.cruise_m_s)
        if self.cruise_m_s <= 0:
            raise ValueError("speeds must be > 0")
        self.home: Home | None = None
        self.speed_m_s = self.cruise_m_s
        self.mission = Mission(())
        self.current = 0
        self.running = self.complete = self.started = False
        self.armed = self.auto_armed = False
        self.mode = modes.LOITER
        self.lat_deg = self.lon_deg = math.nan
        self.alt_rel_m = self.heading_deg = self.groundspeed_m_s = self.climb_m_s = 0.0
        self.sim_time_s = 0.0
        self.ground_s = 0.0
        self.reached: list[int] = []
        self._hold_s = None  # time left at a loiter item
        self._cached: MissionItem | None = None  # the item flown when a new mission has no such index
        if home is not None:
            self.set_home(home)

    # -- setup -----------------------------------------------------------------------------
    @property
    def has_position(self) -> bool:
        return self.home is not None

    @property
    def airborne(self) -> bool:
        return self.alt_rel_m > AIRBORNE_M

    @property
    def flying(self) -> bool:
        return self.armed and self.airborne

    def first_nav(self) -> int:
        """The index a mission starts at: the first NAV item (after home on ArduPilot)."""
        first = 1 if self.rules.home_at_seq0 else 0
        for it in self.mission.items[first:]:
            if it.command < _NAV_MAX:
                return it.seq
        return min(first, max(len(self.mission) - 1, 0))

    def set_home(self, home: Home) -> None:
        """Set home; a vehicle on the ground is put there."""
        self.home = home
        if not self.airborne:
            self.lat_deg, self.lon_deg, self.alt_rel_m = home.lat_deg, home.lon_deg, 0.0

    def home_from(self, mission: Mission) -> Home | None:
        """A position for a vehicle with no home (the simulator has no GPS): ArduPilot's item 0,
        else the first item with a position."""
        for it in mission.items:
            if it.is_global and (it.x or it.y):
                if self.rules.home_at_seq0 and it.seq == 0:
                    return Home(it.lat_deg, it.lon_deg, it.z if it.frame in _ABSOLUTE else 0.0)
                return Home(it.lat_deg, it.lon_deg, 0.0)
        return None

    def load(self, mission: Mission, current: int | None = None, *, keep_item: bool = False) -> None:
        """Take a changed MISSION: go to ``current``, or keep the index. A running mission
        restarts the item at that index toward its new position, or with ``keep_item`` (or
        when the new mission has no such index) goes on flying the item it had (``_cached``)."""
        old = self._item()
        self.mission = mission
        if current is not None and 0 <= current < len(mission):
            self.current, self._cached, self._hold_s = current, None, None
        elif self.running and old is not None and (keep_item or self.current >= len(mission)):
            self._cached = old
        else:
            self._cached, self._hold_s = None, None
            self.current = max(0, min(self.current, len(mission) - 1))
        if not len(mission):
            self.running = self.complete = self.started = False
            self.current = 0

    def set_mode(self, mode: str) -> None:
        """Change the flight mode (what it was doing in the old one is dropped)."""
        if mode != self.mode:
            self.mode, self._hold_s = mode, None

    def set_current(self, seq: int) -> bool:
        if not 0 <= seq < len(self.mission):
            return False
        self.current, self._cached, self._hold_s = seq, None, None
        self.complete = False
        return True

    def start(self, first: int | None = None) -> None:
        """Run the mission from ``first`` (its first NAV item when None)."""
        self.set_current(self.first_nav() if first is None else first)
        self.running = self.started = True
        self.complete = False
        self.reached = []

    # -- geometry --------------------------------------------------------------------------
    def _target_alt(self, it: MissionItem) -> float:
        if it.frame in _ABSOLUTE and self.home is not None:
            return float(it.z) - self.home.alt_m
        return float(it.z)

    def _fly_to(self, lat: float, lon: float, alt: float, t: float, accept_m: float):
        """Fly toward (lat, lon, alt) for up to t s; returns (time left, reached)."""
        az, _, dist = _GEOD.inv(self.lon_deg, self.lat_deg, lon, lat)
        to_go = max(0.0, dist - max(0.0, accept_m))
        v = self.speed_m_s
        if to_go <= 1e-6:
            used = self._climb_toward(alt, t)
            self.groundspeed_m_s = 0.0
            return t - used, abs(alt - self.alt_rel_m) < 1e-6
        self.heading_deg = az % 360.0
        used = min(t, to_go / v)
        self._move(az, min(to_go, v * t))
        self._climb_toward(alt, used)
        self.groundspeed_m_s = v
        return t - used, used < t or v * t >= to_go

    def _move(self, az: float, dist_m: float) -> None:
        lon, lat, _ = _GEOD.fwd(self.lon_deg, self.lat_deg, az, dist_m)
        self.lat_deg, self.lon_deg = lat, lon

    def _climb_toward(self, alt: float, t: float) -> float:
        """Change altitude toward ``alt`` for t s; returns the time it needed (<= t)."""
        dz = alt - self.alt_rel_m
        rate = self.rules.climb_m_s if dz > 0 else self._descent_rate()
        need = abs(dz) / rate
        if need <= t:
            self.alt_rel_m, self.climb_m_s = alt, 0.0
            return need
        self.alt_rel_m += math.copysign(rate * t, dz)
        self.climb_m_s = math.copysign(rate, dz)
        return t

    def _descent_rate(self) -> float:
        r = self.rules
        return r.descent_m_s if self.alt_rel_m > 10.0 else min(r.land_m_s, r.descent_m_s)

    def _descend(self, t: float, ev: list) -> tuple[float, bool]:
        """Land where it is: descend (two rates below and above 10 m), then disarm."""
        self.groundspeed_m_s = 0.0
        while t > 0 and self.alt_rel_m > 0:
            stop = 10.0 if self.alt_rel_m > 10.0 else 0.0
            t -= self._climb_toward(stop, t)
        if self.alt_rel_m > 0:
            return 0.0, False
        self.armed = self.auto_armed = False
        self.climb_m_s = 0.0
        ev.append(("landed",))
        return t, True

    # -- stepping --------------------------------------------------------------------------
    def step(self, dt_s: float) -> list[tuple]:
        """Advance ``dt_s`` seconds of simulated time; returns the events (see the class doc)."""
        self.sim_time_s += dt_s
        ev: list[tuple] = []
        if not self.armed or not self.has_position or dt_s <= 0:
            self.groundspeed_m_s = self.climb_m_s = 0.0
            return ev
        self.ground_s = 0.0 if self.airborne else self.ground_s + dt_s
        if self.mode == modes.AUTO and self.running:
            self._run_mission(dt_s, ev)
        elif self.mode == modes.RTL and self.airborne:
            self._rtl(dt_s, ev)
        elif self.mode == modes.LAND and self.airborne:
            self._descend(dt_s, ev)
        else:
            self.groundspeed_m_s = self.climb_m_s = 0.0
        return ev

    def _rtl(self, t: float, ev: list) -> tuple[float, bool]:
        """Fly home at ``rtl_alt_m`` or higher; a copter then lands (True once landed)."""
        if self._hold_s is None:
            alt = max(self.alt_rel_m, self.rules.rtl_alt_m)
            t, there = self._fly_to(self.home.lat_deg, self.home.lon_deg, alt, t, 0.0)
            if not there or not self.rules.copter:
                return 0.0, False
            self._hold_s = 0.0
        return self._descend(t, ev)

    def _item(self) -> MissionItem | None:
        if self._cached is not None:
            return self._cached
        return self.mission[self.current] if self.current < len(self.mission) else None

    def _advance(self) -> None:
        self.current += 1
        self._hold_s = self._cached = None

    def _reached(self, seq: int, ev: list) -> None:
        self.reached.append(seq)
        nxt = self.mission[seq + 1] if seq + 1 < len(self.mission) else None
        if not (self.rules.reached_lost_before_rtl and nxt is not None and nxt.command == _RTL):
            ev.append(("reached", seq))

    def _end(self, ev: list) -> None:
        """The mission has no item left."""
        self.running, self.complete = False, True
        self.current = max(0, min(self.current, len(self.mission) - 1))
        self.groundspeed_m_s = 0.0
        ev.append(("complete",))
        at_end = self.rules.at_end
        if at_end == "rtl":
            self.current = 0
            self.set_mode(modes.RTL)
            ev.append(("mode", modes.RTL, "Mission complete, changing mode to RTL"))
        elif at_end == "loiter" and self.armed:
            self.set_mode(modes.LOITER)
            ev.append(("mode", modes.LOITER, "Mission finished, loitering"))
        elif at_end == "hold":
            self.current = 0

    def _run_mission(self, t: float, ev: list) -> None:
        guard = 2 * len(self.mission) + 8
        while t > 0 and self.running and guard > 0:
            guard -= 1
            it = self._item()
            if it is None:
                self._end(ev)
                break
            if self.rules.home_at_seq0 and it.seq == 0 and self._cached is None:
                self.current = 1
                continue
            cmd = it.command
            if cmd >= _NAV_MAX:
                if cmd == mavlink.MAV_CMD_DO_CHANGE_SPEED and it.param2 > 0:
                    self.speed_m_s = float(it.param2)
                self._advance()
                continue
            if not self.airborne and not self._may_lift_off(cmd):
                self.groundspeed_m_s = 0.0
                break
            if cmd == _RTL and self.rules.rtl_item == "mode":
                if self.rules.rtl_item_reached:
                    self._reached(it.seq, ev)
                    self.complete = True
                self.running = False
                self.set_mode(modes.RTL)
                ev.append(("mode", modes.RTL, None))
                break
            t, finished = self._rtl(t, ev) if cmd == _RTL else self._nav(it, t, ev)
            if not finished:
                break
            self._reached(it.seq, ev)
            self._advance()
            if cmd in (_RTL, _LAND) and not self.armed:
                self._end(ev)
                break

    def _may_lift_off(self, cmd: int) -> bool:
        r = self.rules
        if r.needs_auto_armed and not self.auto_armed:
            return False
        return cmd == _TAKEOFF or not r.takeoff_lifts_off

    def _nav(self, it: MissionItem, t: float, ev: list) -> tuple[float, bool]:
        """Work on NAV item ``it`` for up to t s; returns (time left, finished)."""
        cmd = it.command
        has_pos = it.is_global and (it.x or it.y)
        lat, lon = (it.lat_deg, it.lon_deg) if has_pos else (self.lat_deg, self.lon_deg)
        alt = self._target_alt(it) if it.is_global else self.alt_rel_m
        if cmd == _TAKEOFF:
            if self.alt_rel_m >= alt:
                return t, True
            used = self._climb_toward(alt, t)
            self.groundspeed_m_s = 0.0
            return t - used, self.alt_rel_m >= alt
        if cmd == _LAND:
            if self._hold_s is None:
                t, there = self._fly_to(lat, lon, self.alt_rel_m, t, 0.0)
                if not there:
                    return 0.0, False
                self._hold_s = 0.0
            return self._descend(t, ev)
        if self.rules.copter and not self.airborne and alt > 0:
            used = self._climb_toward(alt, t)  # PX4: "Climb to ... meters above home" first
            return 0.0 if used >= t else t - used, False
        accept = float(it.param2) if cmd == mavlink.MAV_CMD_NAV_WAYPOINT and it.param2 > 0 else 0.0
        if self._hold_s is None:
            t, there = self._fly_to(lat, lon, alt, t, accept)
            if not there:
                return 0.0, False
            self._hold_s = self._hold_time(it)
        if cmd == mavlink.MAV_CMD_NAV_LOITER_UNLIM:
            self.groundspeed_m_s = 0.0
            return 0.0, False
        if cmd == mavlink.MAV_CMD_NAV_LOITER_TO_ALT:
            used = self._climb_toward(alt, t)
            return t - used, self.alt_rel_m == alt
        if self._hold_s > t:
            self._hold_s -= t
            return 0.0, False
        t -= self._hold_s
        self._hold_s = 0.0
        return t, True

    def _hold_time(self, it: MissionItem) -> float:
        cmd = it.command
        if cmd == mavlink.MAV_CMD_NAV_LOITER_TIME:
            return max(0.0, float(it.param1))
        if cmd == mavlink.MAV_CMD_NAV_LOITER_TURNS:
            radius = abs(float(it.param3)) or 60.0
            return max(0.0, float(it.param1)) * 2 * math.pi * radius / self.speed_m_s
        if cmd == mavlink.MAV_CMD_NAV_WAYPOINT:
            return max(0.0, float(it.param1))  # hold time, s
        return 0.0
