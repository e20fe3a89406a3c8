"""`mavplan fly MISSION.plan --threats-from FILE`: an existing mission flown by the embedded simulated
vehicle over real UDP sockets on 127.0.0.1, a threat injected on the route ahead: it replans, keeps
the mission's other items and reaches the goal (issue 13)."""

from __future__ import annotations

import json
import socket
import threading
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import common as mav
from support import wait_until

from mavplan import geo
from mavplan.cli import main
from mavplan.missionfiles import read_mission_file
from mavplan.planning.scenario import load_scenario

MISSIONS = Path(__file__).resolve().parent.parent / "missions"
SCENARIO = MISSIONS / "paper-30km.toml"


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _threat_ahead():
    """A threat on the mission's second leg (north along x = 0 km), well ahead of the start."""
    lat, lon = geo.enu_km_to_geodetic(0.3, 18.0, load_scenario(SCENARIO).origin)
    return f"{lat:.7f}", f"{lon:.7f}"


def _operator(events: Path, port: int, codes: list):
    def send():
        wait_until(lambda: events.exists() and '"mission_started"' in events.read_text(), 30.0, what="the start")
        lat, lon = _threat_ahead()
        argv = ["threat", "--connect", f"udpout:127.0.0.1:{port}", "--wait", "5", "add", "--id", "42",
                "--lat", lat, "--lon", lon, "--sigma-m", "2000", "--pk-max", "0.9"]  # fmt: skip
        codes.append(main(argv))

    t = threading.Thread(target=send, daemon=True)
    t.start()
    return t


def _kept(mission):
    return [
        (it.command, it.frame, it.param1, it.param2, it.param3, it.param4, it.x, it.y, it.z)
        for it in mission.items
        if it.command != mav.MAV_CMD_NAV_WAYPOINT
    ]


@pytest.mark.timeout(60)
@pytest.mark.parametrize("flavour", ["ardupilot", "px4"])
def test_fly_a_plan_with_a_threat_injected_replans_and_reaches_the_goal(tmp_path, capsys, flavour):
    events = tmp_path / "fly.jsonl"
    port = free_udp_port()
    codes: list = []
    t = _operator(events, port, codes)
    src = MISSIONS / "paper-30km.plan"
    try:
        rc = main(["fly", str(src), "--threats-from", str(SCENARIO), "--threats", f"udpin:127.0.0.1:{port}",
                   "--events", str(events), "--speedup", "200", "--timeout", "45", "--flavour", flavour])  # fmt: skip
    finally:
        t.join(10)
    assert rc == 0 and codes == [0]
    lines = [json.loads(s) for s in events.read_text().splitlines()]
    first = next(e for e in lines if e["event"] == "mission_uploaded")
    assert first["items"] == len(read_mission_file(src).mission) - (1 if flavour == "px4" else 0)  # as it is
    rep = [e for e in lines if e["event"] == "replan" and e["uploaded"]]
    assert rep and rep[0]["survivability_after"] > rep[0]["survivability_before"]
    summary = lines[-1]
    assert summary["event"] == "summary" and summary["goal_reached"]
    assert summary["flown_survivability"] > summary["initial_route_survivability"]
    assert "goal reached" in capsys.readouterr().out


@pytest.mark.timeout(60)
def test_fly_keeps_the_missions_other_items_on_replans(tmp_path):
    from mavplan.cli.fly_mission import load_flight
    from mavplan.replan import FlyOptions, FlySession

    class Args:
        scenario = str(MISSIONS / "paper-30km.waypoints")
        threats_from = str(SCENARIO)
        fence_pk = 0.05

    scenario, plan = load_flight(Args)
    port = free_udp_port()
    events = tmp_path / "e.jsonl"
    from mavplan.replan import EventLog

    codes: list = []
    t = _operator(events, port, codes)
    try:
        with FlySession(scenario, threats=f"udpin:127.0.0.1:{port}", events=EventLog(events), speedup=200,
                        options=FlyOptions(timeout_s=45), mission_plan=plan) as fs:  # fmt: skip
            result = fs.fly()
            missions = list(fs.replanner.missions)
    finally:
        t.join(10)
    assert result.goal_reached and codes == [0] and len(missions) >= 2
    original = read_mission_file(Args.scenario).mission
    for m in missions[1:]:
        assert _kept(m) == _kept(original)  # takeoff, speed, RTL: item for item
        assert (m[0].command, m[0].x, m[0].y, m[0].z) == (
            original[0].command,
            original[0].x,
            original[0].y,
            original[0].z,
        )


def test_fly_a_mission_needs_threats_from(capsys):
    assert main(["fly", str(MISSIONS / "paper-30km.plan")]) == 2
    assert "--threats-from" in capsys.readouterr().err
    assert main(["fly", str(SCENARIO), "--threats-from", str(SCENARIO)]) == 2
