"""SIGTERM (``timeout``, systemd, a container stopping) ends a command as Ctrl-C does: ``mavplan
fly`` writes its summary, the ``mission_complete`` and ``summary`` events and its plot, then
exits 143 (130 for Ctrl-C); upload and download close the link and exit 143 without a
traceback or a file half written. Each test runs the real command as a subprocess and sends the
signal to its PID."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
from support import small_scenario_toml, wait_until

ROOT = Path(__file__).resolve().parent.parent
WAYPOINTS = ROOT / "missions" / "paper-30km.waypoints"

SCENARIO_TOML = small_scenario_toml("sigterm")


def _start(*argv, cwd) -> subprocess.Popen:
    env = dict(os.environ, PYTHONPATH=str(ROOT), PYTHONUNBUFFERED="1")
    return subprocess.Popen(
        [sys.executable, "-m", "mavplan", *map(str, argv)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
        cwd=cwd,
    )


def _end(proc: subprocess.Popen, timeout_s: float = 20.0):
    try:
        return proc.communicate(timeout=timeout_s)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()


@pytest.mark.timeout(90)
@pytest.mark.parametrize("sig, code", [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_fly_stopped_by_a_signal_writes_summary_events_and_plot(tmp_path, sig, code):
    scenario = tmp_path / "sigterm.toml"
    scenario.write_text(SCENARIO_TOML)
    events, plot = tmp_path / "fly.jsonl", tmp_path / "fly.png"
    # x2: the 24 km route takes minutes, so the signal comes mid-flight
    proc = _start("fly", scenario, "--speedup", "2", "--events", events, "--plot", plot, cwd=tmp_path)
    try:
        wait_until(lambda: events.exists() and '"mission_started"' in events.read_text(), 60.0, 0.05, "the start")
        time.sleep(0.5)
        os.kill(proc.pid, sig)
        out, err = _end(proc)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == code, err
    assert "Traceback" not in err
    assert ("terminated (SIGTERM)" if sig == signal.SIGTERM else "interrupted") in err
    assert "goal NOT reached (interrupted)" in out and "flown track S =" in out
    assert f"wrote {plot}" in out and plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    kinds = [json.loads(line)["event"] for line in events.read_text().splitlines()]
    assert kinds[-2:] == ["mission_complete", "summary"]
    last = json.loads(events.read_text().splitlines()[-1])
    assert last["reason"] == "interrupted" and last["goal_reached"] is False


@pytest.fixture
def silent_peer():
    """A UDP socket where no autopilot answers: the command waits for a HEARTBEAT, and the
    first GCS HEARTBEAT it sends shows that it is waiting."""
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    s.settimeout(30.0)
    yield s
    s.close()


@pytest.mark.timeout(60)
@pytest.mark.parametrize("cmd", ["upload", "download"])
def test_upload_and_download_end_cleanly_on_sigterm(tmp_path, silent_peer, cmd):
    port = silent_peer.getsockname()[1]
    out_file = tmp_path / "back.plan"
    args = [WAYPOINTS] if cmd == "upload" else ["-o", out_file]
    proc = _start(cmd, *args, "--connect", f"udpout:127.0.0.1:{port}", "--wait", "30", cwd=tmp_path)
    try:
        silent_peer.recv(1024)  # its GCS HEARTBEAT: it is waiting for the vehicle
        os.kill(proc.pid, signal.SIGTERM)
        out, err = _end(proc)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 143, err
    assert f"mavplan {cmd}: terminated (SIGTERM)" in err and "Traceback" not in err
    assert sorted(p.name for p in tmp_path.iterdir()) == []  # no file, no temporary left
