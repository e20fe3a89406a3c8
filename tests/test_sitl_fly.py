"""``mavplan fly`` on the real autopilots: ArduPlane flies the paper's 30 km scenario from the
command line with a threat sent on the ``--threats`` link; ArduCopter and PX4 fly the short
field, replan around a threat in flight (ArduPilot: a partial write from the item flown to;
PX4: an atomic upload with that item flagged current), and an operator's Hold during a second
replan is kept: no MISSION_START in flight. Skipped without the SITL variables."""

from __future__ import annotations

import json
import threading
import time

import numpy as np
import pytest
from sitlkit import ROOT, SHORT, ardupilot_binary, ardupilot_sitl, px4_sitl
from support import wait_until

from mavplan.cli import main
from mavplan.geo import enu_km_to_geodetic
from mavplan.mavlink import commands, dialect
from mavplan.mavlink.compare import mission_differences
from mavplan.mavlink.transfer import MissionClient
from mavplan.mission.items import MISSION
from mavplan.planning.pipeline import plan
from mavplan.planning.polyline import length_km, point_at_fraction
from mavplan.planning.scenario import load_scenario
from mavplan.replan import EventLog, FlyOptions, FlySession
from mavplan.replan.track import field_of, track_survivability
from mavplan.sim.testkit import free_udp_port

pytestmark = pytest.mark.sitl


def _e7(p_km, scenario):
    lat, lon = enu_km_to_geodetic(float(p_km[0]), float(p_km[1]), scenario.origin)
    return int(round(float(lat) * 1e7)), int(round(float(lon) * 1e7))


@pytest.mark.timeout(150)
def test_arduplane_flies_the_30_km_scenario_from_the_command_line_and_replans_around_a_threat(tmp_path):
    scenario_path = ROOT / "missions" / "paper-30km.toml"
    s = load_scenario(scenario_path)
    site = point_at_fraction(plan(s).optimized.waypoints_km, 0.55)
    lat, lon = enu_km_to_geodetic(*site, s.origin)
    binary = ardupilot_binary("arduplane")
    port, events = free_udp_port(), tmp_path / "fly.jsonl"
    sent = []

    def operator():  # a second terminal: `mavplan threat ... add` once the plane is on its way
        wait_until(lambda: events.exists() and '"mission_started"' in events.read_text(), 90.0, what="the start")
        argv = ["threat", "--connect", f"udpout:127.0.0.1:{port}", "--wait", "10", "--repeat", "2", "add",
                "--id", "500", "--lat", f"{float(lat):.7f}", "--lon", f"{float(lon):.7f}", "--sigma-m", "1500",
                "--pk-max", "0.9"]  # fmt: skip
        sent.append(main(argv))

    t = threading.Thread(target=operator, daemon=True)
    t.start()
    rc = main(["fly", str(scenario_path), "--ardupilot-sitl", str(binary), "--speedup", "80", "--threats",
               f"udpin:127.0.0.1:{port}", "--events", str(events), "--quiet", "--timeout", "120"])  # fmt: skip
    t.join(15)
    log = [json.loads(line) for line in events.read_text().splitlines()]
    kinds = [e["event"] for e in log]
    assert rc == 0 and sent == [0]
    replans = [e for e in log if e["event"] == "replan" and e["uploaded"]]
    assert replans and replans[0]["method"] == "write_partial" and replans[0]["survivability_after"] > 0.5
    assert "mission_complete" in kinds and log[-1]["event"] == "summary" and log[-1]["goal_reached"]
    assert log[-1]["upload_failures"] == 0 and log[-1]["inconsistent_s"]["max"] < 1.0


def _fly_with_a_replan_and_a_hold(sitl, expect_method, hold):
    """Fly SHORT: a threat on the route at 60 % once 20 % is flown (replan in AUTO), then the
    operator's Hold (mode ``hold``), a second threat (replan uploaded in Hold: the vehicle stays
    in Hold), then AUTO again to the goal. Returns the session's events and result."""
    events = EventLog()
    opts = FlyOptions(timeout_s=150.0, link_lost_s=10.0)
    with FlySession(SHORT, sitl=sitl, threats="udpin:127.0.0.1:0", events=events, options=opts,
                    connect_timeout_s=30.0) as fs:  # fmt: skip
        rp = fs.replanner
        rp.start()
        route = rp.plan.route_km
        length = length_km(route)
        tx = dialect.connect(fs.threat_link.connect_string, source_system=42, source_component=1)
        try:

            def fly_until(cond, what, timeout_s=60.0):
                deadline = time.monotonic() + timeout_s
                while not cond():
                    assert time.monotonic() < deadline, f"timed out waiting for {what}"
                    assert not rp._done(), f"the goal came before {what}"
                    rp.step()

            def threat(tid, p_km):
                for _ in range(3):
                    tx.mav.threat_send(0, 0, 0, tid, 1, *_e7(p_km, SHORT), 200.0, 0.95)

            def uploaded():
                return [e for e in events.of("replan") if e["uploaded"]]

            def along():
                p = rp._position_km()
                return 0.0 if p is None else float(np.hypot(*(p - route[0])))

            fly_until(lambda: along() > 0.2 * length, "20 % of the route")
            threat(901, point_at_fraction(route, 0.6))
            fly_until(lambda: len(uploaded()) == 1, "the first replan")
            first = uploaded()[0]
            assert first["method"] == expect_method and first["in_mission"] and first["set_current"]
            commands.set_mode(fs.link, hold)  # the operator holds the vehicle
            fly_until(lambda: fs.link.watch.mode == hold, "Hold")
            new_route = np.asarray(first["route_km"])
            threat(902, point_at_fraction(new_route, 0.7))
            fly_until(lambda: len(uploaded()) == 2, "the second replan")
            second = uploaded()[1]
            assert not second["in_mission"] and second["vehicle_mode"] == hold
            held_at = rp._position_km()
            t_end = time.monotonic() + 2.0
            while time.monotonic() < t_end:  # it stays in Hold: nothing pulls it back to the mission
                rp.step()
                assert fs.link.watch.mode == hold
            assert float(np.hypot(*(rp._position_km() - held_at))) < 0.1
            commands.set_mode(fs.link, "AUTO")  # the operator resumes: the new route
            deadline = time.monotonic() + 90.0
            while not rp._done():
                assert time.monotonic() < deadline, "the goal was not reached"
                rp.step()
            result = rp.finish("goal reached")
            held = MissionClient(fs.link, timeout_s=0.5, retries=6).download(MISSION)
            # what the vehicle holds is the last mission written, whole (ArduPilot's item 0: its home)
            assert not mission_differences(rp.writer.held, held, ignore_home=rp.link.profile.home_at_seq0)
        finally:
            tx.close()
    return events, result


@pytest.mark.timeout(200)
@pytest.mark.parametrize("which", ["arducopter", "px4"])
def test_a_replan_in_flight_flies_around_the_threat_and_an_operators_hold_is_kept(which):
    """The operator's Hold: BRAKE on ArduCopter (its LOITER follows the pilot's throttle, and
    SITL's throttle stick is down), Hold (AUTO.LOITER) on PX4."""
    copter = which == "arducopter"
    sitl = ardupilot_sitl("arducopter") if copter else px4_sitl()
    events, result = _fly_with_a_replan_and_a_hold(sitl, "write_partial" if copter else "upload",
                                                   "BRAKE" if copter else "LOITER")  # fmt: skip
    s = result.summary
    assert s["goal_reached"] and s["replans_uploaded"] == 2 and s["upload_failures"] == 0
    fld = field_of(result.threats)
    flown = track_survivability(result.track_km, fld)
    assert flown > 0.8  # around both threats (straight through the first alone would be < 0.1)
    if which == "arducopter":
        assert s["inconsistent_s"]["max"] < 1.0
