"""The replan loop: the one place where planning meets the link.

:class:`Replanner` flies one scenario: it plans, uploads the mission (verified by read-back),
arms and starts it, then, until the goal is reached or time runs out, follows the vehicle
(:class:`~.vehicle_link.Inbox`), feeds every THREAT message (vehicle link and ``--threats``
link) and FENCE upload into a :class:`mavplan.threats.feed.ThreatFeed`, and on each batch the
feed makes:

1. takes the vehicle's present position (ENU km, clamped into the area) and current item;
2. evaluates the remaining route against the new threat set (``survivability_before``);
3. plans from the position to the goal with the new threats (:func:`mavplan.planning.pipeline.plan_route`);
4. skips the upload when the new route lies within ``tolerance_km`` of the remaining one, or
   when it is not better against the new threats than the remaining one (``skipped``);
5. else splices the new route into the mission (:mod:`.splice`), writes it as the autopilot
   allows (:mod:`.writer`: whole on PX4, in place on ArduPilot; verified), makes its first new
   waypoint current, and logs the replan with its latency (first message received -> written).

A failed upload (any transfer error) is logged and retried -- replanned from the position of
then, with the threats of then -- after ``retry_s``, doubling up to ``retry_max_s``, while the
vehicle flies the mission it holds (a failed upload never changes it). Every event goes to the
:class:`~.events.EventLog`. Single-threaded: the ``--threats`` link runs in its own thread and
hands over through a bounded queue.
"""

from __future__ import annotations

import logging
import math
import time
from collections import deque
from dataclasses import replace

import numpy as np

from ..errors import MavplanError
from ..geo import geodetic_to_enu_km
from ..mavlink import commands
from ..mavlink.transfer import MissionClient
from ..planning.pipeline import plan_route, warm_up
from ..planning.polyline import length_km, route_distance_km
from ..planning.survivability import path_cost
from ..threats.feed import ThreatFeed
from .events import EventLog
from .health import LinkHealth
from .intake import ThreatIntake
from .options import FlightResult, FlyOptions
from .preflight import check_home
from .splice import FlyingPlan, initial_plan, splice
from .summary import summary_fields
from .track import field_of
from .vehicle_link import Inbox
from .writer import MissionWriter

log = logging.getLogger(__name__)


class Replanner:
    """Flies ``scenario`` over ``link`` (see the module doc). ``threat_link``: an optional
    started :class:`~.threat_link.ThreatLink`; ``vehicle``: the embedded simulated vehicle, if
    it flies (its thread is watched, :mod:`.health`); ``events``: an EventLog. :meth:`run`
    flies it all; :meth:`start`, :meth:`step` and :meth:`finish` are its parts, for a caller
    that acts between turns."""

    def __init__(
        self,
        scenario,
        link,
        *,
        events: EventLog,
        threat_link=None,
        vehicle=None,
        options: FlyOptions | None = None,
        clock=time.monotonic,
        mission_plan=None,
    ):
        self.scenario = scenario
        #: an existing mission to fly (:class:`~.mission_plan.ExistingPlan`), or None: plan the scenario
        self.mission_plan = mission_plan
        self.link = link
        self.events = events
        self.threat_link = threat_link
        self.opt = options or FlyOptions()
        self.clock = clock
        self.flavour = link.flavour.layout
        self.worst = scenario.aggregation == "worst"
        side = max(np.ptp(scenario.area.x_km), np.ptp(scenario.area.y_km))
        self.tol_km = self.opt.tolerance_km if self.opt.tolerance_km is not None else max(0.1, 0.002 * side)
        #: Douglas-Peucker tolerance of the flown track's legs (km): geodesic legs are not
        #: quite straight in the ENU plane, and positions are rounded to degE7.
        self.track_tol_km = max(0.05, 0.0025 * side)
        self.feed = ThreatFeed(scenario, clock=clock, **self.opt.feed)
        self.client = MissionClient(link, **self.opt.transfer)
        self.writer = MissionWriter(self.client, clock)
        self.inbox = Inbox(link, clock=clock)
        self.intake = ThreatIntake(self.feed, events, self.inbox, link, threat_link, clock=clock)
        workers = {"threats": threat_link, "vehicle": vehicle}
        self.health = LinkHealth(events, self.inbox, link_lost_s=self.opt.link_lost_s, clock=clock, workers=workers)
        self.plan: FlyingPlan | None = None
        self.routes: list = []
        #: the last missions uploaded and accepted (the vehicle holds one of them)
        self.missions: deque = deque(maxlen=16)
        self.latencies: list[float] = []
        self.replans = 0
        self.uploads = 0
        self.upload_failures = 0
        #: receive time of the first message of a replan still to be done (None: none due)
        self._pending: float | None = None
        self._retry_at = 0.0
        self._backoff = self.opt.retry_s
        self._retried_at_once = False
        self._initial_route = None
        self.goal_reached = False

    # -- positions ----------------------------------------------------------------------------
    def _position_km(self) -> np.ndarray | None:
        p = self.inbox.position_deg
        if p is None:
            return None
        e, n = geodetic_to_enu_km(p[0], p[1], self.scenario.origin)
        a = self.scenario.area
        return np.clip(np.array([float(e), float(n)]), a.lower_km, a.upper_km)

    def _plan_options(self, pos_km=None):
        """The plan options and the range they plan within (km, None: no limit): the options'
        ``max_length_km`` or the scenario's limit; from ``pos_km`` in flight, less the track
        flown since the mission started, and never below the straight line to the goal (a
        vehicle short of range is sent the shortest route there is)."""
        opt = self.opt.plan
        limit = opt.max_length_km if opt.max_length_km is not None else self.scenario.route.length_limit_km
        if self.mission_plan is not None:  # a mission file's sections: no range limit (fly refuses one)
            return replace(opt, max_length_km=None), None
        if limit is not None and pos_km is not None:
            flown_km = length_km(self.inbox.track.km(self.scenario.origin))
            limit = max(limit - flown_km, math.dist(pos_km, self.scenario.route.goal_km))
        return replace(opt, max_length_km=limit), limit

    def _waypoint_deg(self, seq: int):
        m = self.plan.mission if self.plan else None
        if m is None or not 0 <= seq < len(m):
            return None
        it = m.items[seq]
        return (it.lat_deg, it.lon_deg) if it.is_global and (it.x or it.y) else None

    # -- upload ---------------------------------------------------------------------------------
    def _accepted(self, plan: FlyingPlan) -> None:
        self.plan = plan
        self.uploads += 1
        self.missions.append(plan.mission)

    def start(self) -> None:
        """Plan, ask for telemetry, upload (verified), check the vehicle's home against the
        route's start, arm and start the mission (:func:`mavplan.mavlink.commands.start_flight`)."""
        warm_up()  # (no helper process here: with one, a SIGINT mid-flight could hang the exit; see docs/benchmarks.md)
        s = self.scenario
        options, limit_km = self._plan_options()
        if self.mission_plan is None:
            res = plan_route(
                field_of(self.feed.threats),
                s.area.lower_km,
                s.area.upper_km,
                s.route.start_km,
                s.route.goal_km,
                worst=self.worst,
                options=options,
                name=s.name,
            )
            route = res.optimized.waypoints_km
            plan = initial_plan(route, s, self.flavour)
            s_first, plan_s = res.optimized.survivability, res.timing_s["total"]
        else:  # the mission as it is
            plan = self.mission_plan.initial(self.flavour)
            route = plan.route_km
            s_first, plan_s = math.exp(-path_cost(route, field_of(self.feed.threats), self.worst)), 0.0
        streams = commands.request_telemetry(self.link)  # ArduCopter sends no position until asked
        done = self.writer.upload(plan.mission, ready_wait_s=self.opt.ready_wait_s, flying=False)
        self._accepted(plan)
        self._initial_route = route
        self.routes.append(("initial", route))
        self.inbox.waypoint_deg = self._waypoint_deg
        self.events.emit(
            "mission_uploaded",
            reason="initial",
            items=len(plan.mission),
            waypoints=len(route),
            route_km=np.round(route, 4),
            survivability=s_first,
            length_km=float(np.hypot(*np.diff(route, axis=0).T).sum()),
            length_limit_km=limit_km,
            plan_s=plan_s,
            elapsed_s=done["upload_s"],
            flavour=self.flavour,
            vehicle=self.link.profile.name,
            telemetry={str(k): v for k, v in streams.items()},
        )
        self.inbox.current_seq = None  # only what the vehicle reports from now on counts
        self.inbox.reached.clear()
        steps = commands.start_flight(
            self.link,
            arm_wait_s=self.opt.arm_wait_s,
            before_start=lambda: check_home(self.link, s, self.opt.home_tolerance_m, self.events),
        )
        self.inbox.recording = True
        if self.inbox.position_deg is not None:
            self.inbox.track.add(*self.inbox.position_deg)
        self.events.emit("mission_started", first_wp_seq=plan.first_wp_seq, steps=steps)

    # -- replanning -----------------------------------------------------------------------------
    def _replan(self, trigger: str, first_s: float, changes: dict | None = None) -> None:
        s = self.scenario
        pos = self._position_km()
        cur = self.inbox.current_seq
        if self.plan is None or (cur is not None and cur > self.plan.goal_seq):
            self._pending = None  # nothing left to replan
            return
        if pos is None or cur is None:  # no position or current item reported yet: try again soon
            self._pending = first_s
            self._retry_at = self.clock() + self.opt.retry_s
            return
        threats = self.feed.threats
        fld = field_of(threats)
        t0 = self.clock()
        remaining = self.plan.remaining_km(pos, cur)
        j_before = path_cost(remaining, fld, self.worst)
        goal, tail = s.route.goal_km, np.zeros((0, 2))
        if self.mission_plan is not None:  # to the next item that stays, the rest of the route after it
            _end, goal, tail = self.mission_plan.target(self.plan, cur)
        options, limit_km = self._plan_options(pos)
        res = plan_route(
            fld, s.area.lower_km, s.area.upper_km, pos, goal, worst=self.worst, options=options, name=s.name
        )
        new = res.optimized.waypoints_km
        whole = np.vstack([new, tail])
        j_after = path_cost(whole, fld, self.worst)
        plan_s = self.clock() - t0
        self.replans += 1
        ev = dict(
            n=self.replans,
            trigger=trigger,
            changes=changes or {},
            threats=len(threats),
            position_km=np.round(pos, 4),
            current_seq=cur,
            survivability_before=math.exp(-j_before),
            survivability_after=math.exp(-j_after),
            plan_s=plan_s,
            length_limit_km=limit_km,
        )
        dist = route_distance_km(remaining, whole, step_km=max(self.tol_km / 2, 1e-3))
        skipped = None
        if dist <= self.tol_km:
            skipped = "same route"
        elif j_after > j_before + 1e-9 * max(1.0, j_before):
            skipped = "not better"
        if skipped:
            self._pending = None
            self.events.emit("replan", uploaded=False, skipped=skipped, route_change_km=dist, **ev)
            return
        if self.mission_plan is None:
            new_plan, first = splice(self.plan, new, cur, s, self.flavour)
        else:
            new_plan, first = self.mission_plan.splice(self.plan, new, cur)
        try:
            done = self.writer.replace(new_plan.mission, first)
        except MavplanError as e:
            self.upload_failures += 1
            self._pending = first_s
            mixed = self.writer.inconsistent_since is not None
            # a vehicle flying a mix is written again at once, the first time; then with backoff
            retry = 0.0 if mixed and not self._retried_at_once else self._backoff
            self._retried_at_once = mixed
            self._retry_at = self.clock() + retry
            self.events.emit(
                "upload_failed",
                error=str(e),
                items=len(new_plan.mission),
                retry_in_s=retry,
                n=self.replans,
                trigger=trigger,
                inconsistent=mixed,
            )
            log.warning("replan %d: upload failed (%s); retry in %.2f s", self.replans, e, retry)
            if retry > 0:
                self._backoff = min(self._backoff * 2, self.opt.retry_max_s)
            return
        self._retried_at_once = False
        new_plan = replace(new_plan, mission=done["mission"])
        self._accepted(new_plan)
        up_s = done["upload_s"]
        accepted = self.clock()
        self.inbox.reached[:] = [q for q in self.inbox.reached if q < first]  # seqs of the old mission
        self._pending = None
        self._backoff = self.opt.retry_s
        latency = accepted - first_s
        self.latencies.append(latency)
        self.routes.append((f"replan {self.replans}", whole))
        target = first if cur >= new_plan.first_wp_seq else cur  # before the route: keep the takeoff
        set_current_ok = self._go_on(target)
        log.info("replan %d: uploaded %d items, latency %.0f ms", self.replans, len(new_plan.mission), latency * 1e3)
        self.events.emit(
            "replan",
            uploaded=True,
            latency_s=latency,
            upload_s=up_s,
            items=len(new_plan.mission),
            first_seq=first,
            current_set=target,
            set_current=set_current_ok,
            method=done["method"],
            inconsistent_s=done["inconsistent_s"],
            vehicle_mode=self.link.watch.mode,
            in_mission=self.link.watch.in_mission,
            route_km=np.round(whole, 4),
            route_change_km=dist,
            **ev,
        )

    def _go_on(self, seq: int) -> bool:
        """Make ``seq`` current (confirmed by MISSION_CURRENT); True when confirmed. The flight
        mode is left as it is: a vehicle the operator or a failsafe put in Hold or RTL is not
        pulled back into the mission (no MISSION_START in flight: ArduPilot denies it with a
        first item, PX4 switches to AUTO.MISSION and jumps to it); it flies the new route when
        AUTO is chosen again."""
        try:
            self.client.set_current(seq)
            return True
        except MavplanError:
            return False  # the vehicle is at that index anyway (see splice)

    # -- the loop -------------------------------------------------------------------------------
    def _done(self) -> bool:
        ib, plan = self.inbox, self.plan
        if plan is None:
            return False
        if plan.goal_seq in ib.reached or (ib.current_seq is not None and ib.current_seq > plan.goal_seq):
            self.goal_reached = True
        return self.goal_reached

    def step(self) -> None:
        """One turn of the loop: read, take threats, replan when due, retry when due."""
        wait = self.opt.poll_s
        due = self.feed.time_until_due()
        if due is not None:
            wait = min(wait, due)
        self.inbox.pump(wait, wake=self.threat_link.wake if self.threat_link is not None else None)
        self.health.check()
        if self.intake.take():
            self.feed.seen()  # a burst read late (the loop was busy) is still one batch
        batch = self.feed.poll()
        if batch is not None:
            changed = self.events.write(batch.as_event())
            if self.opt.replan:
                first = batch.first_s if self._pending is None else min(batch.first_s, self._pending)
                self._replan("threats", first, changed["changes"])
        elif self._pending is not None and self.clock() >= self._retry_at and self.opt.replan:
            self._replan("retry", self._pending)

    def run(self) -> FlightResult:
        """Fly until the goal is reached, ``timeout_s`` or the embedded vehicle fails; returns the
        FlightResult. A run-time error is raised after the links' health is logged, so a failed
        link is named before the error it caused."""
        t_end = self.clock() + self.opt.timeout_s
        reason = "goal reached"
        try:
            self.start()
            while not self._done():
                if self.health.fatal:
                    reason = "link failed"
                    break
                if self.clock() > t_end:
                    reason = "timeout"
                    break
                self.step()
        except KeyboardInterrupt:  # Ctrl-C, or SIGTERM in the CLI
            self.interrupted_result = self.finish("interrupted")  # the operator still gets the summary
            raise
        except MavplanError:
            self.health.check()
            raise
        if self.goal_reached:
            self.inbox.pump(0.0)
        return self.finish(reason)

    def finish(self, reason: str) -> FlightResult:
        self.intake.flush()
        self.health.check()
        threats = self.feed.threats
        self.events.emit(
            "mission_complete", goal_reached=self.goal_reached, reason=reason, current_seq=self.inbox.current_seq
        )
        fields, track = summary_fields(self, reason, threats)
        summary = self.events.emit("summary", **fields)
        return FlightResult(summary, track, list(self.routes), threats, self.goal_reached)
