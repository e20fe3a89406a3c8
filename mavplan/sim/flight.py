"""Kinematic flight of the simulated fixed-wing along its mission (no I/O, no clock).

A point mass flies great-circle legs on the WGS84 ellipsoid (pyproj's Geod) at the mission's
speed (the last DO_CHANGE_SPEED's param2, m/s, else ``default_speed_m_s``), changes altitude
at ``climb_rate_m_s``, and reports the NAV items it completes. :meth:`Flight.step` advances it
by a span of simulated time, so any time acceleration is just a longer step; a leg reached
mid-step hands the rest of the step to the next leg.

Mission items, by command:

- seq 0 of an ArduPilot mission is home: not flown (ArduPilot starts at item 1);
- NAV_WAYPOINT, NAV_SPLINE_WAYPOINT and other NAV items with a position: fly there; reached
  within the acceptance radius (NAV_WAYPOINT's param2, m; 0 means the point itself);
- NAV_TAKEOFF: climb at the present position to its altitude;
- NAV_LOITER_UNLIM: fly there and stay (the mission stays active);
  NAV_LOITER_TIME: stay param1 s; NAV_LOITER_TURNS: stay param1 turns of radius param3 (60 m
  when 0); NAV_LOITER_TO_ALT: reach its altitude there;
- NAV_RETURN_TO_LAUNCH: fly home and hold; NAV_LAND: fly to its position (the present one if
  it has none), descend to the ground and disarm;
- DO_CHANGE_SPEED: set the speed (param2 > 0); other DO_ and CONDITION_ items are passed over.

Altitudes: z of GLOBAL_RELATIVE_ALT(_INT) and GLOBAL_TERRAIN_ALT(_INT) (terrain taken as flat)
is above home; z of GLOBAL(_INT) is above mean sea level and is turned into height above home.
After the last item the vehicle holds where it is (mission COMPLETE). Modes: AUTO flies the
mission, RTL flies home, any other holds the present position.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from pymavlink.dialects.v20 import common as mavlink
from pyproj import Geod

from ..mavlink import modes
from ..mission.flavour import Flavour
from ..mission.items import Mission, MissionItem

_GEOD = Geod(ellps="WGS84")
_ABSOLUTE = frozenset({mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_FRAME_GLOBAL_INT})
_NAV_MAX = 100  # MAV_CMD numbers below this are NAV commands

NO_MISSION = "NO_MISSION"
NOT_STARTED = "NOT_STARTED"
ACTIVE = "ACTIVE"
PAUSED = "PAUSED"
COMPLETE = "COMPLETE"
MISSION_STATE_VALUES = {
    NO_MISSION: mavlink.MISSION_STATE_NO_MISSION,
    NOT_STARTED: mavlink.MISSION_STATE_NOT_STARTED,
    ACTIVE: mavlink.MISSION_STATE_ACTIVE,
    PAUSED: mavlink.MISSION_STATE_PAUSED,
    COMPLETE: mavlink.MISSION_STATE_COMPLETE,
}


@dataclass(frozen=True)
class Home:
    """Home position: WGS84 degrees, altitude above mean sea level in m."""

    lat_deg: float
    lon_deg: float
    alt_m: float = 0.0


class Flight:
    """The vehicle's kinematic state. ``flavour`` decides whether seq 0 is a home item."""

    def __init__(
        self,
        *,
        flavour: Flavour | str = Flavour.ARDUPILOT,
        home: Home | None = None,
        default_speed_m_s: float = 22.0,
        climb_rate_m_s: float = 5.0,
    ):
        if default_speed_m_s <= 0 or climb_rate_m_s <= 0:
            raise ValueError("speeds must be > 0")
        self.flavour = Flavour.parse(flavour)
        self.home: Home | None = None
        self.default_speed_m_s = float(default_speed_m_s)
        self.climb_rate_m_s = float(climb_rate_m_s)
        self.speed_m_s = self.default_speed_m_s
        self.mission = Mission(())
        self.current = 0
        self.started = False
        self.complete = False
        self.armed = False
        self.mode = modes.LOITER
        self.lat_deg = math.nan
        self.lon_deg = math.nan
        self.alt_rel_m = 0.0
        self.heading_deg = 0.0
        self.groundspeed_m_s = 0.0
        self.climb_m_s = 0.0
        self.sim_time_s = 0.0
        self.reached: list[int] = []
        self._hold_s = None  # time left at a loiter item
        if home is not None:
            self.set_home(home)

    # -- setup -----------------------------------------------------------------------------
    @property
    def has_position(self) -> bool:
        return self.home is not None

    @property
    def flying(self) -> bool:
        return self.armed and self.alt_rel_m > 0.0

    @property
    def first_index(self) -> int:
        return 1 if self.flavour is Flavour.ARDUPILOT and len(self.mission) > 1 else 0

    def set_home(self, home: Home) -> None:
        """Set home; a vehicle on the ground is put there."""
        self.home = home
        if not self.flying:
            self.lat_deg, self.lon_deg, self.alt_rel_m = home.lat_deg, home.lon_deg, 0.0

    def load(self, mission: Mission) -> None:
        """Take a newly committed MISSION. On the ground it starts again from the first item;
        in flight it keeps the current index (clamped), as ArduPilot does."""
        self.mission = mission
        self._hold_s = None
        if self.home is None and not self.armed:
            pos = self._first_position(mission)
            if pos is not None:
                self.set_home(pos)
        if not self.flying:
            self.current = self.first_index
            self.started = False
            self.reached = []
        else:
            self.current = min(self.current, max(len(mission) - 1, 0))
            if self.flavour is Flavour.ARDUPILOT and self.current == 0 and len(mission) > 1:
                self.current = 1
        self.complete = False

    def _first_position(self, mission: Mission) -> Home | None:
        """Home from a mission: ArduPilot's item 0, else the first item with a position."""
        for it in mission.items:
            if it.is_global and (it.x or it.y):
                alt = it.z if it.frame in _ABSOLUTE else 0.0
                if self.flavour is Flavour.ARDUPILOT and it.seq == 0:
                    return Home(it.lat_deg, it.lon_deg, alt)
                return Home(it.lat_deg, it.lon_deg, 0.0)
        return None

    def set_current(self, seq: int) -> bool:
        if not 0 <= seq < len(self.mission):
            return False
        if self.flavour is Flavour.ARDUPILOT and seq == 0 and len(self.mission) > 1:
            seq = 1
        self.current = seq
        self.complete = False
        self._hold_s = None
        return True

    def start(self, first: int | None = None) -> bool:
        """MISSION_START: AUTO from ``first`` (the first item when None or 0)."""
        if not len(self.mission):
            return False
        if first:
            if not self.set_current(int(first)):
                return False
        else:
            self.set_current(self.first_index)
        self.mode = modes.AUTO
        self.started = True
        return True

    @property
    def mission_state(self) -> str:
        n_real = len(self.mission) - (1 if self.flavour is Flavour.ARDUPILOT and len(self.mission) else 0)
        if n_real <= 0:
            return NO_MISSION
        if self.complete:
            return COMPLETE
        if not self.started:
            return NOT_STARTED
        return ACTIVE if self.mode == modes.AUTO and self.armed else PAUSED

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
            self._climb_toward(alt, 0.0)
            return t, True
        self.heading_deg = az % 360.0
        if v * t >= to_go:
            used = to_go / v
            self._move(az, to_go)
            self._climb_toward(alt, used)
            self.groundspeed_m_s = v
            return t - used, True
        self._move(az, v * t)
        self._climb_toward(alt, t)
        self.groundspeed_m_s = v
        return 0.0, False

    def _move(self, az: float, dist_m: float) -> None:
        lon, lat, _ = _GEOD.fwd(self.lon_deg, self.lat_deg, az, dist_m)
        self.lat_deg, self.lon_deg = lat, lon

    def _climb_toward(self, alt: float, t: float) -> float:
        """Change altitude toward ``alt`` for t s; returns the time it needed (<= t)."""
        dz = alt - self.alt_rel_m
        need = abs(dz) / self.climb_rate_m_s
        if need <= t:
            self.alt_rel_m = alt
            self.climb_m_s = 0.0
            return need
        self.alt_rel_m += math.copysign(self.climb_rate_m_s * t, dz)
        self.climb_m_s = math.copysign(self.climb_rate_m_s, dz)
        return t

    # -- stepping --------------------------------------------------------------------------
    def step(self, dt_s: float) -> list[int]:
        """Advance ``dt_s`` seconds of simulated time; returns the seqs of the NAV items
        completed in that time, in order."""
        self.sim_time_s += dt_s
        if not self.armed or not self.has_position or dt_s <= 0:
            self.groundspeed_m_s = self.climb_m_s = 0.0
            return []
        if self.mode == modes.AUTO and self.started:
            return self._run_mission(dt_s)
        self.climb_m_s = 0.0
        if self.mode == modes.RTL:
            self._fly_to(self.home.lat_deg, self.home.lon_deg, self.alt_rel_m, dt_s, 0.0)
        else:
            self.groundspeed_m_s = 0.0
        return []

    def _advance(self) -> None:
        self.current += 1
        self._hold_s = None
        if self.current >= len(self.mission):
            self.current = max(len(self.mission) - 1, 0)
            self.complete = True

    def _run_mission(self, t: float) -> list[int]:
        done: list[int] = []
        guard = 2 * len(self.mission) + 8
        while t > 0 and not self.complete and guard > 0:
            guard -= 1
            if self.current >= len(self.mission):
                self.complete = True
                break
            it = self.mission[self.current]
            cmd = it.command
            if self.flavour is Flavour.ARDUPILOT and it.seq == 0 and len(self.mission) > 1:
                self.current = 1
                continue
            if cmd >= _NAV_MAX:
                if cmd == mavlink.MAV_CMD_DO_CHANGE_SPEED and it.param2 > 0:
                    self.speed_m_s = float(it.param2)
                self._advance()
                continue
            t, finished = self._nav(it, t)
            if not finished:
                break
            done.append(it.seq)
            self.reached.append(it.seq)
            if cmd == mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH:
                self.complete = True
                break
            if cmd == mavlink.MAV_CMD_NAV_LAND:
                self.armed = False
                self.complete = True
                break
            self._advance()
        if self.complete:
            self.groundspeed_m_s = 0.0
        return done

    def _nav(self, it: MissionItem, t: float) -> tuple[float, bool]:
        """Work on NAV item ``it`` for up to t s; returns (time left, finished)."""
        cmd = it.command
        has_pos = it.is_global and (it.x or it.y)
        lat, lon = (it.lat_deg, it.lon_deg) if has_pos else (self.lat_deg, self.lon_deg)
        if cmd == mavlink.MAV_CMD_NAV_TAKEOFF:
            used = self._climb_toward(self._target_alt(it), t)
            self.groundspeed_m_s = 0.0
            return t - used, self.alt_rel_m == self._target_alt(it)
        if cmd == mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            return self._fly_to(self.home.lat_deg, self.home.lon_deg, self.alt_rel_m, t, 0.0)
        if cmd == mavlink.MAV_CMD_NAV_LAND:
            if self._hold_s is None:
                t, there = self._fly_to(lat, lon, self.alt_rel_m, t, 0.0)
                if not there:
                    return 0.0, False
                self._hold_s = 0.0
            used = self._climb_toward(0.0, t)
            self.groundspeed_m_s = 0.0
            return t - used, self.alt_rel_m <= 0.0
        accept = float(it.param2) if cmd == mavlink.MAV_CMD_NAV_WAYPOINT and it.param2 > 0 else 0.0
        alt = self._target_alt(it) if it.is_global else self.alt_rel_m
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
