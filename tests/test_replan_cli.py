"""`mavplan fly` and `mavplan threat` end to end through the CLI (embedded vehicle, loopback)."""

from __future__ import annotations

import json
import socket
import threading

import pytest
from support import small_scenario_toml, wait_until

from mavplan.cli import main

SCENARIO_TOML = small_scenario_toml("cli-fly")


@pytest.fixture
def scenario(tmp_path):
    p = tmp_path / "cli-fly.toml"
    p.write_text(SCENARIO_TOML)
    return p


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.timeout(60)
def test_fly_signed_with_a_threat_sent_by_mavplan_threat_writes_events_and_exits_0(scenario, tmp_path, capsys):
    events = tmp_path / "events.jsonl"
    plot = tmp_path / "fly.png"
    key = tmp_path / "key.hex"
    key.write_text("3c" * 32 + "\n")
    key.chmod(0o600)
    port = free_udp_port()
    codes = []

    def operator():  # a second terminal: `mavplan threat ... add` once the flight is under way
        wait_until(
            lambda: events.exists() and '"mission_started"' in events.read_text(), 30.0, what="the flight starting"
        )
        codes.append(
            main(
                [
                    "threat",
                    "--connect",
                    f"udpout:127.0.0.1:{port}",
                    "--wait",
                    "5",
                    "--repeat",
                    "2",
                    "--signing-key",
                    str(key),
                    "add",
                    "--id",
                    "7",
                    "--lat",
                    "36.13507",
                    "--lon",
                    "127.16665",
                    "--sigma-m",
                    "1500",
                    "--pk-max",
                    "0.9",
                ]
            )
        )

    t = threading.Thread(target=operator)
    t.start()
    try:
        rc = main(
            [
                "fly",
                str(scenario),
                "--threats",
                f"udpin:127.0.0.1:{port}",
                "--events",
                str(events),
                "--speedup",
                "200",
                "--plot",
                str(plot),
                "--timeout",
                "40",
                "--length-weight",
                "0.01",
                "--signing-key",
                str(key),
            ]
        )
    finally:
        t.join(10)
    assert rc == 0 and codes == [0]
    lines = [json.loads(s) for s in events.read_text().splitlines()]
    kinds = [e["event"] for e in lines]
    assert kinds[0] == "connected" and kinds[-1] == "summary"
    for k in ("mission_uploaded", "mission_started", "threat_accepted", "replan", "mission_complete"):
        assert k in kinds, k
    accepted = [e for e in lines if e["event"] == "threat_accepted"]
    assert [(e["threat_id"], e["outcome"]) for e in accepted] == [(7, "added"), (7, "unchanged")]
    rep = [e for e in lines if e["event"] == "replan" and e["uploaded"]]
    assert rep and rep[0]["latency_s"] > 0 and rep[0]["survivability_after"] > rep[0]["survivability_before"]
    summary = lines[-1]
    assert summary["goal_reached"] and 0 < summary["flown_survivability"] <= 1
    assert lines[0]["signing"] and summary["signing"]["threats"]["signed_accepted"] >= 1
    assert summary["signing"]["vehicle"]["rejected"] == 0
    assert summary["flown_survivability"] > summary["initial_route_survivability"]
    assert all(e["t_s"] >= 0 for e in lines)
    out = capsys.readouterr()
    assert "goal reached" in out.out and "replan #1" in out.err
    # the embedded vehicle is ArduPlane: item 1 made current, armed, started; replans written in place
    assert "mission started (current 1, armed, MISSION_START)" in out.err
    assert "written in place" in out.err
    assert plot.stat().st_size > 10_000


@pytest.mark.timeout(30)
def test_fly_without_threats_exits_0(scenario, tmp_path, capsys):
    rc = main(["fly", str(scenario), "--speedup", "1000", "--quiet", "--flavour", "px4"])
    assert rc == 0
    assert "goal reached" in capsys.readouterr().out


@pytest.mark.parametrize(
    "argv, field",
    [
        (["--speedup", "-2"], "--speedup"),
        (["--speedup", "nan"], "--speedup"),
        (["--timeout", "0"], "--timeout"),
        (["--length-weight", "-1"], "--length-weight"),
        (["--connect", "bogus:1"], "connect"),
        (["--threats", "udpin:127.0.0.1:notaport"], "threats"),
        (["--signing-key", "/nonexistent/key"], "signing key file"),
        (["--events", "/nonexistent/dir/e.jsonl"], "--events"),
    ],
)
@pytest.mark.timeout(20)
def test_fly_bad_input_exits_2_naming_the_field(scenario, capsys, argv, field):
    assert main(["fly", str(scenario), *argv]) == 2
    err = capsys.readouterr().err
    assert field in err and "Traceback" not in err


@pytest.mark.timeout(20)
def test_fly_bad_scenario_exits_2(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text(SCENARIO_TOML.replace("sigma_km = 1.5", "sigma_km = -1.5"))
    assert main(["fly", str(bad)]) == 2
    assert "threats[0].sigma_km" in capsys.readouterr().err
    assert main(["fly", str(tmp_path / "absent.toml")]) == 2


@pytest.mark.parametrize(
    "argv, field",
    [
        (["add", "--id", "1", "--lat", "95", "--lon", "127", "--sigma-m", "100"], "--lat"),
        (["add", "--id", "1", "--lat", "36", "--lon", "127", "--sigma-m", "0"], "--sigma-m"),
        (["add", "--id", "1", "--lat", "36", "--lon", "127", "--sigma-m", "100", "--pk-max", "1.5"], "--pk-max"),
        (["update", "--id", "-1", "--lat", "36", "--lon", "127", "--sigma-m", "100"], "--id"),
        (["--repeat", "0", "clear"], "--repeat"),
    ],
)
@pytest.mark.timeout(20)
def test_threat_bad_input_exits_2(capsys, argv, field):
    assert main(["threat", "--connect", "udpout:127.0.0.1:9", "--wait", "0", *argv]) == 2
    assert field in capsys.readouterr().err


@pytest.mark.timeout(20)
def test_threat_without_a_planner_exits_1(capsys):
    port = free_udp_port()
    assert main(["threat", "--connect", f"udpout:127.0.0.1:{port}", "--wait", "0.3", "clear"]) == 1
    assert "no HEARTBEAT" in capsys.readouterr().err


def test_the_operator_lines_say_what_the_vehicle_holds_and_does():
    """A failed write that may have left a mix says so; a replan written while the operator holds
    the vehicle says it flies the new route only when AUTO is chosen again."""
    from mavplan.replan.events import status_line

    failed = {"event": "upload_failed", "t_s": 1.0, "error": "TIMEOUT", "retry_in_s": 0.0, "inconsistent": True}
    assert "part old, part new" in status_line(failed)
    assert "keeps its mission" in status_line({**failed, "inconsistent": False})
    held = {
        "event": "replan",
        "t_s": 2.0,
        "n": 1,
        "trigger": "threats",
        "survivability_before": 0.1,
        "survivability_after": 0.5,
        "uploaded": True,
        "items": 9,
        "latency_s": 0.02,
        "method": "write_partial",
        "in_mission": False,
        "vehicle_mode": "BRAKE",
    }
    line = status_line(held)
    assert "written in place" in line and "vehicle in BRAKE" in line
    assert "vehicle in" not in status_line({**held, "in_mission": True, "method": "upload"})
    home = {"event": "home", "t_s": 0.5, "lat_deg": 36.0, "lon_deg": 127.0, "alt_m": 0.0, "from_start_m": 12.4}
    assert "12 m from the route's start" in status_line(home)
