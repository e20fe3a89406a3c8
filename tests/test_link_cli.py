"""``mavplan upload / download / clear / sitl`` end to end against the simulated vehicle on
loopback: through ``mavplan.cli.main`` in-process, and ``mavplan sitl`` as a subprocess."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from mavplan.cli import main
from mavplan.mavlink.connection import open_link
from mavplan.mavlink.transfer import MissionClient
from mavplan.mission.items import FENCE, MISSION, RALLY
from mavplan.missionfiles import read_mission_file
from mavplan.sim.testkit import free_udp_port
from mavplan.sim.vehicle import SimVehicle

ROOT = Path(__file__).resolve().parent.parent
WAYPOINTS = ROOT / "missions" / "paper-30km.waypoints"
PLAN = ROOT / "missions" / "paper-30km.plan"
SCENARIO = ROOT / "missions" / "paper-30km.toml"


@pytest.fixture
def vehicle(request):
    flavour = getattr(request, "param", "ardupilot")
    v = SimVehicle(
        "udpin:127.0.0.1:0",
        flavour=flavour,
        upload_timeout_s=1.0,
        request_retry_s=0.1,
        home=(36.0180226, 127.0221869, 0.0),
        readiness=False,  # these tests are about the commands, not the autopilot's boot
    )
    v.start()
    yield v
    v.stop()
    assert not v.running


def run(*argv) -> int:
    return main([str(a) for a in argv])


@pytest.mark.timeout(15)
def test_upload_download_clear_waypoints(vehicle, tmp_path, capsys):
    assert run("upload", WAYPOINTS, "--connect", vehicle.connect_string) == 0
    out, err = capsys.readouterr()
    assert "verified" in out and "upload" in err and "verify" in err  # progress bar on stderr
    sent = read_mission_file(WAYPOINTS).mission
    assert vehicle.holds(sent)
    dl = tmp_path / "back.waypoints"
    assert run("download", "--connect", vehicle.connect_string, "-o", dl, "-q") == 0
    # the file holds what ArduPilot stores of what was sent (e.g. frame GLOBAL for DO_CHANGE_SPEED)
    assert read_mission_file(dl).mission.items[1:] == vehicle.profile.stored_mission(sent).items[1:]
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temp file left
    assert run("clear", "--connect", vehicle.connect_string) == 0
    assert len(vehicle.mission(MISSION)) == 0


@pytest.mark.timeout(15)
@pytest.mark.parametrize("vehicle", ["px4"], indirect=True)
def test_px4_gets_no_home_item_and_download_restores_it(vehicle, tmp_path):
    assert run("upload", PLAN, "--connect", vehicle.connect_string, "--fence", "-q") == 0
    mf = read_mission_file(PLAN)
    held = vehicle.mission(MISSION)
    assert len(held) == len(mf.mission) - 1
    assert held[0].command == mf.mission[1].command and held[0].x == mf.mission[1].x
    assert vehicle.holds(mf.fence_mission())  # on the wire: float32 params
    dl = tmp_path / "back.plan"
    assert run("download", "--connect", vehicle.connect_string, "-o", dl, "-q") == 0
    back = read_mission_file(dl)
    assert back.flavour == "px4"
    assert back.mission.items[1:] == vehicle.profile.stored_mission(mf.mission).items[1:]
    assert back.mission[0].x == round(36.0180226e7)  # from the vehicle's HOME_POSITION
    fence = tmp_path / "fence.plan"
    assert run("download", "--connect", vehicle.connect_string, "-o", fence, "--type", "fence", "-q") == 0
    assert [(round(c.lat_deg, 6), round(c.radius_m, 1)) for c in read_mission_file(fence).circles] == [
        (round(c.lat_deg, 6), round(c.radius_m, 1)) for c in mf.circles
    ]
    assert run("clear", "--connect", vehicle.connect_string, "--type", "all", "-q") == 0
    assert all(len(vehicle.mission(t)) == 0 for t in (MISSION, FENCE, RALLY))


@pytest.mark.timeout(30)
@pytest.mark.parametrize("vehicle", ["ardupilot", "px4"], indirect=True)
def test_upload_scenario_is_planned_and_built_for_the_flavour(vehicle, capsys):
    assert run("upload", SCENARIO, "--connect", vehicle.connect_string, "--fence", "-q") == 0
    held = vehicle.mission(MISSION)
    first = held[0]
    if vehicle.flavour == "ardupilot":
        assert first.frame == 0 and first.command == 16  # home, GLOBAL
    else:
        assert first.command == 22  # NAV_TAKEOFF first: no home item
    assert held[len(held) - 1].command == 20  # RTL
    assert len(vehicle.mission(FENCE)) > 0
    assert "survivability" in capsys.readouterr().out


@pytest.mark.timeout(15)
@pytest.mark.parametrize("vehicle", ["px4"], indirect=True)
def test_rally_and_fence_round_trip_through_files(vehicle, tmp_path):
    from mavplan.sim.testkit import sample_mission

    with open_link(vehicle.connect_string, timeout_s=5) as link:
        c = MissionClient(link, timeout_s=0.3, retries=2)
        c.upload(sample_mission(3, RALLY), verify=True)
        c.upload(sample_mission(4, FENCE), verify=True)
    rally, fence = tmp_path / "rally.plan", tmp_path / "fence.geojson"
    assert run("download", "--connect", vehicle.connect_string, "-o", rally, "--type", "rally", "-q") == 0
    assert run("download", "--connect", vehicle.connect_string, "-o", fence, "--type", "fence", "-q") == 0
    assert len(read_mission_file(rally).rally) == 3 and len(read_mission_file(fence).circles) == 4
    assert run("clear", "--connect", vehicle.connect_string, "--type", "all", "-q") == 0
    # a file with only its home item: refused alone, but carries its rally points / fence
    assert run("upload", rally, "--connect", vehicle.connect_string, "-q") == 2
    assert run("upload", rally, "--connect", vehicle.connect_string, "--rally", "-q") == 0
    assert run("upload", fence, "--connect", vehicle.connect_string, "--fence", "-q") == 0
    assert vehicle.holds(sample_mission(3, RALLY))
    assert vehicle.holds(sample_mission(4, FENCE))
    assert len(vehicle.mission(MISSION)) == 0


@pytest.mark.timeout(10)
def test_bad_connection_string_is_exit_2_naming_the_field(capsys):
    assert run("upload", WAYPOINTS, "--connect", "udpout:127.0.0.1:port") == 2
    err = capsys.readouterr().err
    assert "--connect" in err and "udpout:127.0.0.1:port" in err
    assert run("download", "--connect", "bogus", "-o", "x.waypoints") == 2
    assert "--connect" in capsys.readouterr().err


@pytest.mark.timeout(10)
def test_bad_files_are_exit_2(tmp_path, capsys):
    bad = tmp_path / "bad.waypoints"
    bad.write_text("not a mission\n")
    assert run("upload", bad, "--connect", "udpout:127.0.0.1:9") == 2
    assert run("upload", tmp_path / "x.txt", "--connect", "udpout:127.0.0.1:9") == 2
    assert "SOURCE" in capsys.readouterr().err
    assert run("download", "--connect", "udpout:127.0.0.1:9", "-o", tmp_path / "x.waypoints", "--type", "fence") == 2
    assert run("download", "--connect", "udpout:127.0.0.1:9", "-o", tmp_path / "nodir" / "x.plan") == 2
    assert run("upload", WAYPOINTS, "--fence", "--connect", "udpout:127.0.0.1:9") == 2


@pytest.mark.timeout(10)
def test_no_vehicle_is_exit_1_in_bounded_time(capsys):
    port = free_udp_port()
    t = time.monotonic()
    assert run("upload", WAYPOINTS, "--connect", f"udpout:127.0.0.1:{port}", "--wait", "0.5") == 1
    assert time.monotonic() - t < 5
    assert "HEARTBEAT" in capsys.readouterr().err


@pytest.mark.timeout(10)
def test_transfer_failure_is_exit_1_naming_the_result(capsys):
    v = SimVehicle("udpin:127.0.0.1:0", fault="error-ack-0", readiness=False)
    v.start()
    try:
        assert run("upload", WAYPOINTS, "--connect", v.connect_string, "--timeout", "0.2", "-q") == 1
    finally:
        v.stop()
    assert "ERROR" in capsys.readouterr().err


def _wait_line(proc, needle: str, timeout_s: float) -> str:
    """Read proc's stdout lines until one contains ``needle`` (reader thread, bounded)."""
    found = []

    def reader():
        for line in proc.stdout:
            found.append(line)
            if needle in line:
                return

    t = threading.Thread(target=reader, daemon=True)
    t.start()
    t.join(timeout_s)
    assert any(needle in line for line in found), found
    return "".join(found)


@pytest.mark.timeout(20)
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_sitl_subprocess_serves_and_exits_cleanly(sig):
    port = free_udp_port()
    env = dict(os.environ, PYTHONPATH=str(ROOT), PYTHONUNBUFFERED="1")
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "mavplan",
            "sitl",
            "--listen",
            f"udpin:127.0.0.1:{port}",
            "--flavour",
            "px4",
            "--speedup",
            "10",
            "--home",
            "36.0,127.0,50",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
        cwd=ROOT,
    )
    try:
        _wait_line(proc, "mavplan sitl:", 10)
        with open_link(f"udpout:127.0.0.1:{port}", timeout_s=5) as link:
            assert link.flavour == "px4"
            c = MissionClient(link, timeout_s=0.3, retries=2)
            mf = read_mission_file(WAYPOINTS)
            from mavplan.mission.layout import to_vehicle

            assert c.upload(to_vehicle(mf.mission, "px4"), verify=True).verified
        _wait_line(proc, "mission v1", 5)
        proc.send_signal(sig)
        out, err = proc.communicate(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 0, err
    assert "stopped" in out
    # its socket is closed: the port can be bound again
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", port))


@pytest.mark.timeout(10)
def test_sitl_bad_options_are_exit_2(capsys):
    assert run("sitl", "--fail", "gremlins") == 2
    assert "--fail" in capsys.readouterr().err
    assert run("sitl", "--home", "91,0,0") == 2
    assert run("sitl", "--listen", "udpin:127.0.0.1") == 2
    assert run("sitl", "--speedup", "0") == 2
