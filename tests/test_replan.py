"""Live replanning over real loopback UDP against the simulated vehicle (no mocks).

Each test flies a small scenario at high time acceleration, drives the replan loop turn by turn,
sends threats as a ground station would (THREAT messages on either link, a FENCE upload with
the mission protocol) and checks, after every turn, that the vehicle holds a complete mission
that mavplan uploaded.
"""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest
from support import wait_until

from mavplan.geo import enu_km_to_geodetic
from mavplan.mavlink import dialect
from mavplan.mavlink.connection import open_link
from mavplan.mavlink.signing import guard_of, setup_signing
from mavplan.mavlink.transfer import MissionClient
from mavplan.mission.items import FENCE, MISSION, Mission, MissionItem
from mavplan.planning.pipeline import PlanOptions
from mavplan.planning.polyline import distance_to_km
from mavplan.planning.scenario import scenario_from_dict
from mavplan.replan import EventLog, FlyOptions, FlySession
from mavplan.replan.events import status_line

mod = dialect.load()
ADD, REMOVE = mod.MAVPLAN_THREAT_ACTION_ADD, mod.MAVPLAN_THREAT_ACTION_REMOVE
KEY = bytes.fromhex("5a" * 16 + "c3" * 16)
SITE_KM = (15.0, 15.0)

SCENARIO = scenario_from_dict(
    {
        "name": "replan-test",
        "origin": {"lat_deg": 36.0, "lon_deg": 127.0},
        "area": {"x_km": [0, 30], "y_km": [0, 30]},
        "route": {"start_km": [3, 15], "goal_km": [27, 15], "altitude_m": 500, "speed_m_s": 30.0},
        "threats": [
            {"x_km": 10, "y_km": 3, "sigma_km": 1.5, "pk_max": 0.5},
            {"x_km": 20, "y_km": 27, "sigma_km": 1.5, "pk_max": 0.5},
        ],
    }
)


def e7(x_km, y_km):
    lat, lon = enu_km_to_geodetic(x_km, y_km, SCENARIO.origin)
    return round(float(lat) * 1e7), round(float(lon) * 1e7)


def closest_km(route, site=SITE_KM):
    return float(distance_to_km(np.asarray([site], dtype=float), np.asarray(route))[0])


@pytest.fixture
def session():
    """Opens FlySessions (embedded vehicle, threats link on a free port); closes them and
    checks that no thread is left behind."""
    before = set(threading.enumerate())
    opened = []

    def make(**kw):
        kw.setdefault("speedup", 500.0)
        # these tests are about the replanner, not the autopilot's boot: the embedded vehicle is
        # ready, homed and armable at once (its boot delays are tested in tests/test_sim_*.py)
        kw.setdefault("sim_kw", {"readiness": False})
        kw.setdefault("threats", "udpin:127.0.0.1:0")
        kw.setdefault("options", FlyOptions(timeout_s=30.0, plan=PlanOptions(length_weight=0.01)))
        fs = FlySession(SCENARIO, events=EventLog(), **kw).open()
        opened.append(fs)
        return fs

    yield make
    for fs in opened:
        fs.close()
    wait_until(
        lambda: not [t for t in threading.enumerate() if t not in before and t.is_alive()],
        2.0,
        what="every thread the sessions started ending",
    )


def check_vehicle_mission(fs):
    """The vehicle's committed mission is whole and is one mavplan uploaded."""
    held = fs.sim.mission(MISSION)
    assert len(held) > 0
    key = [(it.command, it.x, it.y) for it in held.items]
    assert any(key == [(it.command, it.x, it.y) for it in m.items] for m in fs.replanner.missions)
    assert held.items[-1].command == 20  # NAV_RETURN_TO_LAUNCH, the final action
    # (an ArduPilot mission written in place is padded with copies of the final action)
    tail = [it.command for it in held.items]
    goal_at = max(i for i, c in enumerate(tail) if c == 16)
    assert set(tail[goal_at + 1 :]) == {20}
    gx, gy = e7(*SCENARIO.route.goal_km)
    goal = held.items[goal_at]
    assert goal.command == 16 and abs(goal.x - gx) <= 1 and abs(goal.y - gy) <= 1


class MissionWatch:
    """Samples the vehicle's committed mission from another thread every millisecond, all
    flight long, and keeps what it saw that was not a whole mission of mavplan's (``bad``) and
    when (``bad_s``, monotonic s)."""

    def __init__(self, fs):
        self.fs, self.bad, self.bad_s, self.samples = fs, [], [], 0
        self._stop = threading.Event()
        self._t = threading.Thread(target=self._run, daemon=True)

    def _run(self):
        gx, gy = e7(*SCENARIO.route.goal_km)
        while not self._stop.wait(0.001):
            held = self.fs.sim.mission(MISSION)
            self.samples += 1
            items = held.items
            cmds = [it.command for it in items]
            wps = [i for i, c in enumerate(cmds) if c == 16]
            goal = items[wps[-1]] if wps else None
            if not (
                len(items) >= 3
                and goal is not None
                and set(cmds[wps[-1] + 1 :]) == {20}  # the final action (ArduPilot pads with copies)
                and abs(goal.x - gx) <= 1
                and abs(goal.y - gy) <= 1
            ):
                self.bad.append(held)
                self.bad_s.append(time.monotonic())

    def outside_writes(self, events, slack_s: float = 0.2) -> list[float]:
        """The times of bad samples that lie outside every replan's write, as the event log
        reports it: the write ends before its ``replan`` event and lasted ``inconsistent_s``."""
        windows = [(events.t0 + e["t_s"] - e["inconsistent_s"] - slack_s, events.t0 + e["t_s"])
                   for e in events.of("replan") if e["uploaded"]]  # fmt: skip
        return [t for t in self.bad_s if not any(a <= t <= b for a, b in windows)]

    def __enter__(self):
        self._t.start()
        return self

    def __exit__(self, *exc):
        self._stop.set()
        self._t.join(5)


def fly_until(fs, cond, timeout_s=20.0, check=True):
    """Step the replanner until ``cond()``; with ``check``, the vehicle's mission is one of
    mavplan's, whole, after every step."""
    rp = fs.replanner
    deadline = time.monotonic() + timeout_s
    while not cond():
        assert time.monotonic() < deadline, "timed out"
        assert not rp._done(), "the vehicle reached the goal first"
        rp.step()
        if check:
            check_vehicle_mission(fs)


def x_km(fs):
    p = fs.replanner._position_km()
    return -1.0 if p is None else float(p[0])


def sender(fs, key=None, sysid=42):
    c = dialect.connect(fs.threat_link.connect_string, source_system=sysid, source_component=1)
    if key is not None:
        setup_signing(c, key)
    return c


def uploaded_replans(fs):
    return [e for e in fs.events.of("replan") if e["uploaded"]]


@pytest.mark.timeout(40)
@pytest.mark.parametrize("flavour", ["ardupilot", "px4"])
def test_a_threat_on_the_route_gives_one_replan_around_it_and_removing_it_one_back(session, flavour):
    """PX4 commits uploads atomically: its mission is whole at every sample. ArduPilot's is
    written in place (MissionItemProtocol.cpp writes each item as it comes): between the first
    and the last item of a write it is part new, part old, and only then, for the time the
    event log reports as ``inconsistent_s``."""
    fs = session(flavour=flavour)
    rp = fs.replanner
    rp.start()
    assert closest_km(rp.plan.route_km) < 0.5  # the first route runs over the site
    tx = sender(fs)
    watch = MissionWatch(fs).__enter__()
    try:
        fly_until(fs, lambda: x_km(fs) > 5.0)
        tx.mav.threat_send(0, 0, 0, 77, ADD, *e7(*SITE_KM), 1500.0, 0.9)
        fly_until(fs, lambda: len(uploaded_replans(fs)) == 1)
        for _ in range(30):  # nothing more comes of one threat
            rp.step()
            check_vehicle_mission(fs)
        reps = fs.events.of("replan")
        assert len(reps) == 1 and reps[0]["trigger"] == "threats"
        detour = np.asarray(reps[0]["route_km"])
        assert closest_km(detour) > 3.0  # two sigma and more from the site
        assert reps[0]["survivability_after"] > reps[0]["survivability_before"] + 0.3
        assert 0 < reps[0]["latency_s"] < 5.0
        # the vehicle goes on to the new first waypoint: the current item is it
        assert fs.sim.state().current_seq == reps[0]["first_seq"]

        # the remove comes on the vehicle link (from anyone who can reach mavplan's port there)
        port = rp.link.conn.port.getsockname()[1]
        via_vehicle = dialect.connect(f"udpout:127.0.0.1:{port}", source_system=43, source_component=1)
        try:
            via_vehicle.mav.threat_send(0, 0, 0, 77, REMOVE, 0, 0, 0.0, 0.0)
            fly_until(fs, lambda: len(uploaded_replans(fs)) == 2)
        finally:
            via_vehicle.close()
    finally:
        tx.close()
        watch.__exit__()
    back = uploaded_replans(fs)[1]
    accepted = [e for e in fs.events.of("threat_accepted") if e["threat_id"] == 77]
    assert [(e["outcome"], e["link"]) for e in accepted] == [("added", "threats"), ("removed", "vehicle")]
    route_back = np.asarray(back["route_km"])
    assert closest_km(route_back) < closest_km(detour) - 1.0
    assert sum(np.hypot(*np.diff(route_back, axis=0).T)) < sum(np.hypot(*np.diff(detour, axis=0).T))
    assert watch.samples > 100  # sampled each ms
    if flavour == "px4":
        assert not watch.bad  # never without a whole mission
    else:
        assert not watch.outside_writes(fs.events)  # a mix only while mavplan writes, as it reports
        assert all(e["inconsistent_s"] < 0.5 for e in uploaded_replans(fs))
    while not rp._done():
        rp.step()
        check_vehicle_mission(fs)
    res = rp.finish("test")
    assert res.goal_reached and res.summary["replans_uploaded"] == 2
    assert 77 not in {t.id for t in res.threats}


@pytest.mark.timeout(40)
def test_with_signing_unsigned_badly_signed_and_replayed_threats_are_rejected_and_change_nothing(session):
    fs = session(signing_key=KEY)
    rp = fs.replanner
    rp.start()
    good, plain = sender(fs, KEY, sysid=42), sender(fs, None, sysid=44)
    forged = sender(fs, bytes(reversed(KEY)), sysid=45)
    try:
        fly_until(fs, lambda: x_km(fs) > 4.0)
        plain.mav.threat_send(0, 0, 0, 66, ADD, *e7(*SITE_KM), 1500.0, 0.9)  # unsigned
        forged.mav.threat_send(0, 0, 0, 65, ADD, *e7(*SITE_KM), 1500.0, 0.9)  # another key
        fly_until(fs, lambda: fs.events.counts["threat_rejected"] >= 2)
        for _ in range(40):
            rp.step()
        assert not fs.events.of("replan") and not {65, 66} & {t.id for t in rp.feed.threats}
        assert [e["reason"] for e in fs.events.of("threat_rejected")] == ["unsigned", "bad_signature"]

        add = good.mav.threat_encode(0, 0, 0, 67, ADD, *e7(*SITE_KM), 1500.0, 0.9)
        good.mav.send(add)
        fly_until(fs, lambda: len(uploaded_replans(fs)) == 1)
        good.mav.threat_send(0, 0, 0, 67, REMOVE, 0, 0, 0.0, 0.0)
        fly_until(fs, lambda: len(fs.events.of("replan")) == 2)
        n_replans = len(fs.events.of("replan"))
        good.write(bytes(add.get_msgbuf()))  # replayed ADD
        fly_until(fs, lambda: fs.events.counts["threat_rejected"] >= 3)
        for _ in range(40):
            rp.step()
            check_vehicle_mission(fs)
    finally:
        good.close()
        plain.close()
        forged.close()
    rejected = fs.events.of("threat_rejected")
    assert [e["reason"] for e in rejected] == ["unsigned", "bad_signature", "replay"]
    assert len(fs.events.of("replan")) == n_replans and 67 not in {t.id for t in rp.feed.threats}
    tl = fs.threat_link.signing_counters
    assert (tl.unsigned_rejected, tl.bad_signature_rejected, tl.replay_rejected) == (1, 1, 1)
    # the vehicle link signs both ways and nothing on it was refused
    vg, sg = guard_of(rp.link.conn).counters, fs.sim.signing_guard.counters
    assert vg.signed_accepted > 10 and sg.signed_accepted > 10 and vg.rejected == 0 and sg.rejected == 0


@pytest.mark.timeout(40)
def test_a_burst_of_100_threats_gives_a_bounded_number_of_replans(session):
    fs = session()
    rp = fs.replanner
    rp.start()
    tx = sender(fs)
    try:
        fly_until(fs, lambda: x_km(fs) > 4.0)
        rng = np.random.default_rng(5)
        for i in range(100):
            x, y = rng.uniform(8, 26), rng.uniform(2, 28)
            tx.mav.threat_send(0, 0, 0, 1000 + i, ADD, *e7(x, y), float(rng.uniform(300, 900)), 0.6)
        fly_until(fs, lambda: rp.feed.stats.outcomes["added"] == 100)
        for _ in range(60):
            rp.step()
            check_vehicle_mission(fs)
    finally:
        tx.close()
    assert rp.feed.stats.offered == 100 and len(rp.feed.threats) == 102
    assert 1 <= len(fs.events.of("threats_changed")) <= 2
    assert 1 <= len(fs.events.of("replan")) <= 2
    assert fs.events.counts["threat_accepted"] == 100


@pytest.mark.timeout(40)
@pytest.mark.parametrize("flavour", ["ardupilot", "px4"])
def test_exclusion_circles_uploaded_as_a_fence_like_a_ground_station_replan_around_them(session, flavour):
    fs = session(flavour=flavour)
    rp = fs.replanner
    rp.start()
    fly_until(fs, lambda: x_km(fs) > 4.0)
    x, y = e7(*SITE_KM)
    fence = Mission((MissionItem(seq=0, frame=0, command=5004, param1=2500.0, x=x, y=y, mission_type=FENCE),), FENCE)
    gcs = open_link(fs.threat_link.connect_string, timeout_s=5.0)
    try:
        done = threading.Event()

        def upload():  # the ground station's side, while the replan loop runs
            try:
                MissionClient(gcs).upload(fence, verify=True)
            finally:
                done.set()

        t = threading.Thread(target=upload)
        t.start()
        fly_until(fs, lambda: done.is_set() and len(uploaded_replans(fs)) == 1)
        t.join(5)
        assert fs.threat_link.store.get(FENCE) == fs.threat_link.server.profile.stored_mission(fence)
        [rep] = uploaded_replans(fs)
        assert fs.events.of("fence_received")[0]["items"] == 1
        assert [e["outcome"] for e in fs.events.of("threat_accepted")] == ["added"]
        assert closest_km(rep["route_km"]) > 2.5  # outside the circle
        assert fs.sim.state().current_seq == rep["first_seq"] and rp.link.flavour == flavour
        # the ground station clears the fence: the circle's threat goes, and the route comes back
        done.clear()
        t = threading.Thread(target=lambda: (MissionClient(gcs).clear(FENCE), done.set()))
        t.start()
        fly_until(fs, lambda: done.is_set() and len(fs.events.of("replan")) == 2)
        t.join(5)
    finally:
        gcs.close()
    assert [e["outcome"] for e in fs.events.of("threat_accepted")] == ["added", "removed"]
    assert len(rp.feed.threats) == len(SCENARIO.threats)


@pytest.mark.timeout(60)
def test_a_fence_of_3000_circles_is_counted_not_listed_and_threat_messages_keep_their_room(session):
    """The fence has a budget of its own (ThreatSet max_fence, 1000): a FENCE upload of 3000
    circles takes 1000, its refusals are one count in ``fence_received`` (not 2000 events and
    stderr lines), and a THREAT message after it is still taken. At x50: the 3000-item upload
    takes seconds on a loaded machine, and the vehicle must still be flying when it ends."""
    fs = session(flavour="px4", speedup=50.0)
    rp = fs.replanner
    rp.start()
    grid = [(0.5 + 0.5 * (i % 59), 20.2 + 0.15 * (i // 59)) for i in range(3000)]  # y 20.2-27.7 km
    fence = Mission.renumbered(
        [MissionItem(seq=i, frame=0, command=5004, param1=60.0, x=x, y=y, mission_type=FENCE)
         for i, (x, y) in enumerate(e7(*p) for p in grid)], FENCE)  # fmt: skip
    gcs = open_link(fs.threat_link.connect_string, timeout_s=5.0)
    try:
        done = threading.Event()
        t = threading.Thread(target=lambda: (MissionClient(gcs).upload(fence), done.set()))
        t.start()
        fly_until(fs, lambda: done.is_set() and fs.events.of("fence_received"), timeout_s=40.0)
        t.join(5)
    finally:
        gcs.close()
    [fr] = fs.events.of("fence_received")
    assert fr["items"] == 3000 and fr["outcomes"] == {"added": 1000} and fr["refused"] == {"full": 2000}
    assert len(fs.events.of("threat_accepted")) == 1000 and not fs.events.of("threat_rejected")
    assert "1000 added, 2000 refused (full)" in status_line(fr)
    assert status_line(fs.events.of("threat_accepted")[0]) is None  # one line for the fence, not 1000
    tx = sender(fs)
    tx.mav.threat_send(0, 0, 0, 77, ADD, *e7(*SITE_KM), 1500.0, 0.9)
    fly_until(fs, lambda: any(e.get("threat_id") == 77 for e in fs.events.of("threat_accepted")), timeout_s=20.0)
    assert [e["outcome"] for e in fs.events.of("threat_accepted") if e.get("threat_id") == 77] == ["added"]
    assert len(rp.feed.threats) == len(SCENARIO.threats) + 1000 + 1


@pytest.mark.timeout(40)
@pytest.mark.parametrize("flavour", ["ardupilot", "px4"])
def test_a_failed_upload_is_retried_and_what_the_vehicle_holds_is_the_autopilots_rule(session, flavour):
    """PX4 commits atomically: a failed upload leaves its old mission, and the replanner retries
    with a growing backoff. ArduPilot writes each item as it comes (MissionItemProtocol.cpp): a
    failed write leaves a mix of old and new, so the replanner writes again at once, the whole
    mission, then backs off; once a write succeeds, the time the mission was a mix is logged."""
    fs = session(speedup=200.0, flavour=flavour)  # slow enough for two failures and their backoff
    rp = fs.replanner
    rp.start()
    first = fs.sim.mission(MISSION)
    tx = sender(fs)
    try:
        fly_until(fs, lambda: x_km(fs) > 4.0)
        fs.sim.fault = "error-final-ack"
        tx.mav.threat_send(0, 0, 0, 77, ADD, *e7(*SITE_KM), 1500.0, 0.9)
        # ArduPilot: after a failed write the vehicle holds a mix, which is not one of mavplan's
        fly_until(fs, lambda: fs.events.counts["upload_failed"] >= 2, check=flavour == "px4")
        fails = fs.events.of("upload_failed")
        if flavour == "px4":
            assert fs.sim.mission(MISSION) == first and not fails[0]["inconsistent"]
            assert fails[1]["retry_in_s"] > fails[0]["retry_in_s"] > 0  # backoff
        else:
            assert fs.sim.mission(MISSION) != first and fails[0]["inconsistent"]  # items were written
            assert fails[0]["retry_in_s"] == 0 < fails[1]["retry_in_s"]  # at once, then backoff
        fs.sim.fault = None
        fly_until(fs, lambda: len(uploaded_replans(fs)) == 1, check=flavour == "px4")
    finally:
        tx.close()
    [rep] = uploaded_replans(fs)
    assert rep["trigger"] == "retry" and closest_km(rep["route_km"]) > 3.0
    check_vehicle_mission(fs)
    if flavour == "ardupilot":
        assert rep["method"] == "upload" and rep["inconsistent_s"] > 0  # the whole mission, after a mix
        assert rp.writer.inconsistent_max_s >= rep["inconsistent_s"]
    else:
        assert rep["inconsistent_s"] == 0


@pytest.mark.timeout(40)
def test_a_change_far_from_the_route_replans_but_uploads_nothing(session):
    fs = session()
    rp = fs.replanner
    rp.start()
    first = fs.sim.mission(MISSION)
    tx = sender(fs)
    try:
        fly_until(fs, lambda: x_km(fs) > 4.0)
        tx.mav.threat_send(0, 0, 0, 90, ADD, *e7(28.0, 28.5), 300.0, 0.5)  # a small threat in a corner
        fly_until(fs, lambda: len(fs.events.of("replan")) == 1)
    finally:
        tx.close()
    [rep] = fs.events.of("replan")
    assert not rep["uploaded"] and rep["skipped"] == "same route" and rep["route_change_km"] <= 0.1
    assert fs.sim.holds(first) and rp.uploads == 1


@pytest.mark.timeout(40)
def test_bad_threats_are_rejected_with_the_field_and_a_flood_does_not_starve_the_loop(session):
    fs = session(options=FlyOptions(timeout_s=30.0, feed={"rate_hz": 20.0, "burst": 50.0}))
    rp = fs.replanner
    rp.start()
    tx = sender(fs)
    try:
        fly_until(fs, lambda: x_km(fs) > 4.0)
        tx.mav.threat_send(0, 0, 0, 91, ADD, *e7(*SITE_KM), float("nan"), 0.9)
        tx.mav.threat_send(0, 0, 0, 92, ADD, *e7(*SITE_KM), 1500.0, 1.5)
        fly_until(fs, lambda: fs.events.counts["threat_rejected"] == 2)
        rej = fs.events.of("threat_rejected")
        assert [(e["threat_id"], e["reason"], e["field"]) for e in rej] == [
            (91, "not_finite", "THREAT.sigma"),
            (92, "out_of_range", "THREAT.pk_max"),
        ]
        x_before = x_km(fs)
        la, lo = e7(29.0, 1.0)
        for i in range(5000):  # one sender floods updates of one far threat
            tx.mav.threat_send(0, 0, 0, 93, 2, la, lo, 200.0 + i % 50, 0.3)
            # a breath every 100 (some 50 ms in all), so that the link's reader thread gets the GIL
            # before the socket's buffer fills: without it how many the kernel kept was up to the
            # scheduler (one CI run read 980 of the 5000; the assertion below needs over 1000)
            if i % 100 == 99:
                time.sleep(0.001)
        quiet, last = 0, -1
        for _ in range(400):  # until the flood has been read (the kernel may drop some of it)
            rp.step()
            check_vehicle_mission(fs)
            seen = rp.feed.stats.offered + fs.threat_link.dropped
            quiet = quiet + 1 if seen == last else 0
            last = seen
            if quiet >= 15:
                break
    finally:
        tx.close()
    assert x_km(fs) > x_before  # the vehicle was followed all along
    stats = rp.feed.stats
    assert stats.rate_limited > 1000 and stats.offered - stats.rate_limited <= 50 + 20 * 10
    assert fs.events.counts["threats_rate_limited"] >= 1
    assert fs.events.counts["threat_accepted"] <= 50 + 20 * 10
    assert len(fs.threat_link.queue) <= fs.threat_link.max_queue and rp.feed.memory_items < 500


@pytest.mark.timeout(30)
def test_a_silent_vehicle_is_reported_and_the_flight_ends_without_the_goal(session):
    fs = session(options=FlyOptions(timeout_s=30.0, link_lost_s=0.3))
    rp = fs.replanner
    rp.start()
    fly_until(fs, lambda: x_km(fs) > 4.0)
    fs.sim.stop()  # the vehicle goes silent
    deadline = time.monotonic() + 10
    while not fs.events.of("link_lost"):
        assert time.monotonic() < deadline
        rp.step()
    res = rp.finish("timeout")
    assert not res.goal_reached and res.summary["reason"] == "timeout"
    assert fs.events.of("mission_complete")[0]["goal_reached"] is False
    assert 0 < res.summary["flown_survivability"] <= 1 and len(res.track_km) >= 2


@pytest.mark.timeout(30)
def test_a_threat_waiting_at_the_start_replans_and_the_vehicle_still_flies(session):
    """A threat that is waiting when the flight starts is replanned around at once: the
    replan's write comes right after MISSION_START, while the vehicle takes off, and the flight
    goes on around it (no second MISSION_START: it would restart the mission)."""
    fs = session()
    rp = fs.replanner
    tx = sender(fs)
    try:
        tx.mav.threat_send(0, 0, 0, 77, ADD, *e7(*SITE_KM), 1500.0, 0.9)
        deadline = time.monotonic() + 5
        while not fs.threat_link.queue:
            assert time.monotonic() < deadline
            time.sleep(0.005)
        rp.start()
        fly_until(fs, lambda: len(uploaded_replans(fs)) == 1)
    finally:
        tx.close()
    while not rp._done():
        rp.step()
        check_vehicle_mission(fs)
        assert fs.sim.state().mode in ("AUTO", "RTL")  # ArduPlane's RTL item switches to RTL at the goal
    res = rp.finish("test")
    assert res.goal_reached and closest_km(res.track_km) > 3.0


@pytest.mark.timeout(30)
def test_without_replanning_threats_are_taken_and_the_first_mission_is_flown(session):
    fs = session(options=FlyOptions(timeout_s=30.0, replan=False))
    rp = fs.replanner
    rp.start()
    first = fs.sim.mission(MISSION)
    tx = sender(fs)
    try:
        fly_until(fs, lambda: x_km(fs) > 4.0)
        tx.mav.threat_send(0, 0, 0, 77, ADD, *e7(*SITE_KM), 1500.0, 0.9)
        fly_until(fs, lambda: fs.events.counts["threats_changed"] == 1)
    finally:
        tx.close()
    while not rp._done():
        rp.step()
    res = rp.finish("test")
    assert res.goal_reached and not fs.events.of("replan") and fs.sim.holds(first)
    assert res.summary["flown_survivability"] < 0.2  # flown straight over the new threat


@pytest.mark.timeout(30)
def test_the_event_log_is_written_line_by_line_as_it_happens(tmp_path):
    import json

    path = tmp_path / "events.jsonl"
    with FlySession(SCENARIO, events=EventLog(path), speedup=500.0, sim_kw={"readiness": False}) as fs:
        fs.replanner.start()
        lines = [json.loads(s) for s in path.read_text().splitlines()]  # read while flying
        assert [e["event"] for e in lines] == ["connected", "mission_uploaded", "home", "mission_started"]
        assert lines[2]["from_start_m"] < 1.0  # the vehicle's home, checked against the route's start
        assert lines[1]["items"] == len(fs.sim.mission(MISSION))
    assert path.read_text().endswith("\n")


@pytest.mark.timeout(30)
def test_the_threats_link_keeps_only_a_fence(session):
    from mavplan.mavlink.results import MissionTransferError, TransferResult
    from mavplan.mission.items import RALLY

    fs = session()
    x, y = e7(*SITE_KM)
    wp = MissionItem(seq=0, frame=6, command=16, x=x, y=y, z=100.0)
    gcs = open_link(fs.threat_link.connect_string, timeout_s=5.0)
    try:
        client = MissionClient(gcs)
        for mt in (MISSION, RALLY):
            with pytest.raises(MissionTransferError) as e:
                client.upload(Mission((MissionItem(**{**wp.__dict__, "mission_type": mt}),), mt))
            assert e.value.result is TransferResult.UNSUPPORTED
            with pytest.raises(MissionTransferError) as e:
                client.clear(mt)
            assert e.value.result is TransferResult.UNSUPPORTED
            assert len(client.download(mt)) == 0  # a ground station's read on connecting still works
        # a clear of every type clears the fence, the one type the link keeps
        fence = Mission(
            (MissionItem(seq=0, frame=0, command=5004, param1=2500.0, x=x, y=y, mission_type=FENCE),), FENCE
        )
        client.upload(fence, verify=True)
        assert client.download(FENCE) == fs.threat_link.server.profile.stored_mission(fence)
        all_types = 255  # MAV_MISSION_TYPE_ALL, which MissionClient does not send
        gcs.mav.mission_clear_all_send(gcs.target_system, gcs.target_component, all_types)
        ack = gcs.recv(5.0, ["MISSION_ACK"])
        assert ack is not None and (ack.type, ack.mission_type) == (0, all_types)  # MAV_MISSION_ACCEPTED
        assert len(client.download(FENCE)) == 0
    finally:
        gcs.close()
    assert len(fs.threat_link.store.get(MISSION)) == 0


@pytest.mark.timeout(30)
def test_the_threats_link_on_tcp_greets_each_sender_and_takes_a_second_after_the_first_went_away():
    from mavplan.replan.threat_link import ThreatLink

    def threats_from(link, n, timeout_s=5.0):
        got, deadline = [], time.monotonic() + timeout_s
        while len(got) < n and time.monotonic() < deadline:
            got += [e for e in link.take() if e[0] == "threat"]
            time.sleep(0.02)
        return got

    # with a minute between periodic HEARTBEATs, the one a sender sees at once is its greeting
    with ThreatLink("tcpin:127.0.0.1:0", heartbeat_period_s=60.0) as link:
        for i in (1, 2):
            c = dialect.connect(link.connect_string, source_system=40 + i, source_component=1)
            try:
                hb = c.recv_match(type="HEARTBEAT", blocking=True, timeout=5.0)
                assert hb is not None and hb.get_srcSystem() == 1
                c.mav.threat_send(0, 0, 0, i, ADD, *e7(*SITE_KM), 1500.0, 0.9)
                [(_, _, m)] = threats_from(link, 1)
                assert (m.threat_id, m.get_srcSystem()) == (i, 40 + i)
            finally:
                c.close()
            # the link notices that the sender went away before the next one connects
            wait_until(lambda: link._known_clients == 0, 2.0, what="the threats link dropping its TCP sender")


@pytest.mark.timeout(40)
def test_a_threat_addressed_to_another_planner_is_refused_on_the_threats_link(session):
    fs = session()
    rp = fs.replanner
    rp.start()
    tx = sender(fs)
    try:
        tx.mav.threat_send(0, 7, 1, 90, ADD, *e7(*SITE_KM), 1500.0, 0.9)  # for system 7
        tx.mav.threat_send(0, 1, 5, 91, ADD, *e7(*SITE_KM), 1500.0, 0.9)  # system 1, component 5
        tx.mav.threat_send(0, 1, 1, 92, ADD, *e7(*SITE_KM), 1500.0, 0.9)  # this planner here
        fly_until(fs, lambda: len(fs.events.of("threat_accepted")) + len(fs.events.of("threat_rejected")) >= 3)
    finally:
        tx.close()
    rejected = fs.events.of("threat_rejected")
    assert sorted((e["threat_id"], e["reason"]) for e in rejected) == [(90, "not_for_us"), (91, "not_for_us")]
    assert [e["threat_id"] for e in fs.events.of("threat_accepted")] == [92]


@pytest.mark.timeout(30)
def test_the_fence_event_names_the_uploader_whatever_others_send_meanwhile():
    from mavplan.replan.threat_link import ThreatLink

    all_types = 255  # MAV_MISSION_TYPE_ALL
    x, y = e7(*SITE_KM)
    with ThreatLink("udpin:127.0.0.1:0") as link:
        c = dialect.connect(link.connect_string, source_system=200, source_component=190)
        try:
            c.mav.heartbeat_send(6, 8, 0, 0, 0)  # a GCS HEARTBEAT: the link now knows us
            assert c.recv_match(type="HEARTBEAT", blocking=True, timeout=5.0) is not None
            c.mav.mission_count_send(1, 1, 1, FENCE)  # A starts a one-item fence
            req = c.recv_match(type=["MISSION_REQUEST", "MISSION_REQUEST_INT"], blocking=True, timeout=5.0)
            assert req is not None and req.seq == 0
            c.mav.srcSystem = 201  # B, meanwhile: refused or other
            c.mav.mission_count_send(1, 1, 1, all_types)  # a count of ALL (refused)
            c.mav.mission_count_send(1, 1, 1, MISSION)  # a MISSION upload (refused)
            c.mav.mission_count_send(42, 1, 1, FENCE)  # a fence upload to another system
            c.mav.srcSystem = 200
            c.mav.mission_item_int_send(1, 1, 0, 0, 5004, 0, 1, 2500.0, 0, 0, 0, x, y, 0, FENCE)
            deadline, fences = time.monotonic() + 5.0, []
            while not fences and time.monotonic() < deadline:
                fences = [e for e in link.take() if e[0] == "fence"]
                time.sleep(0.02)
        finally:
            c.close()
    [(_, _, items, sender)] = fences
    assert len(items) == 1 and sender == (200, 190)
