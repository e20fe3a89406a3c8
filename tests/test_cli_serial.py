"""Serial links without hardware: a pseudo-terminal pair is the serial port. Its slave is what
``mavplan upload --connect serial:/dev/pts/N:57600`` opens (pyserial, through pymavlink's
serial connection); a thread relays the bytes between its master and the simulated vehicle on a
127.0.0.1 UDP port. Also the refusals: a path that is no serial device (exit 2), a port that
does not exist (exit 1, naming it)."""

from __future__ import annotations

import os
import select
import socket
import termios
import threading
import tty
from pathlib import Path

import pytest

from mavplan.cli import main
from mavplan.missionfiles import read_mission_file
from mavplan.sim.vehicle import SimVehicle

ROOT = Path(__file__).resolve().parent.parent
WAYPOINTS = ROOT / "missions" / "paper-30km.waypoints"


class PtyRelay:
    """A pty pair relayed to a UDP peer: bytes written to the slave go to ``peer`` as datagrams,
    datagrams from it are written to the master (and read from the slave). The master is
    non-blocking and what does not fit is dropped, as a serial line without a reader drops it."""

    def __init__(self, peer: tuple[str, int]):
        self.master, self.slave = os.openpty()
        tty.setraw(self.slave)
        os.set_blocking(self.master, False)
        self.path = os.ttyname(self.slave)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.connect(peer)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="ScriptedPtyRelay", daemon=True)

    def _run(self) -> None:
        while not self._stop.is_set():
            ready, _, _ = select.select([self.master, self.sock], [], [], 0.05)
            if self.master in ready:
                try:
                    data = os.read(self.master, 4096)
                except (BlockingIOError, OSError):
                    data = b""
                if data:
                    self.sock.send(data)
            if self.sock in ready:
                try:
                    data = self.sock.recv(65535)
                    os.write(self.master, data)
                except (BlockingIOError, ConnectionRefusedError, OSError):
                    pass

    def flush(self) -> None:
        """Drop what waits unread on the slave (the vehicle's messages while nobody listened)."""
        termios.tcflush(self.slave, termios.TCIFLUSH)

    def __enter__(self) -> PtyRelay:
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self._stop.set()
        self._thread.join(5.0)
        self.sock.close()
        os.close(self.master)
        os.close(self.slave)


@pytest.fixture
def vehicle():
    v = SimVehicle(
        "udpin:127.0.0.1:0",
        upload_timeout_s=1.0,
        request_retry_s=0.1,
        home=(36.0180226, 127.0221869, 0.0),
        readiness=False,
    )
    v.start()
    yield v
    v.stop()


@pytest.mark.timeout(30)
def test_upload_and_download_over_a_serial_port(vehicle, tmp_path, capsys):
    with PtyRelay(vehicle.address) as pty:
        assert main(["upload", str(WAYPOINTS), "--connect", f"serial:{pty.path}:57600", "-q"]) == 0
        out = capsys.readouterr().out
        assert "verified" in out and pty.path in out
        assert vehicle.holds(read_mission_file(WAYPOINTS).mission)
        pty.flush()
        back = tmp_path / "back.waypoints"
        assert main(["download", "--connect", pty.path, "-o", str(back), "-q"]) == 0  # the bare path
        assert len(read_mission_file(back).mission) == len(read_mission_file(WAYPOINTS).mission)


@pytest.mark.parametrize(
    "connect, why",
    [
        ("/etc/passwd", "is not a serial device"),
        ("serial:/etc/passwd:57600", "is not a serial device"),
        (str(ROOT), "is not a serial device"),
        ("/dev/null", "is not a serial device (not a terminal)"),
        ("serial:/dev/ttyUSB0:0", "baud rate"),
    ],
)
@pytest.mark.timeout(10)
def test_a_path_that_is_no_serial_port_is_exit_2_naming_connect(connect, why, capsys):
    assert main(["upload", str(WAYPOINTS), "--connect", connect]) == 2
    err = capsys.readouterr().err
    assert "--connect" in err and why in err and "Traceback" not in err


@pytest.mark.parametrize("cmd", [["upload", str(WAYPOINTS)], ["clear"]])
@pytest.mark.timeout(10)
def test_a_missing_serial_port_is_exit_1_naming_it(cmd, capsys):
    assert main([*cmd, "--connect", "serial:/dev/nonexist:57600"]) == 1
    err = capsys.readouterr().err
    assert "cannot open serial port /dev/nonexist" in err and "Traceback" not in err


@pytest.mark.timeout(20)
def test_fly_on_a_missing_serial_port_is_exit_1_naming_it(tmp_path, capsys):
    assert main(["fly", str(ROOT / "missions" / "paper-30km.toml"), "--connect", "/dev/ttyUSB9", "--quiet"]) == 1
    err = capsys.readouterr().err
    assert "/dev/ttyUSB9" in err and "Traceback" not in err


def test_pyserial_is_installed():
    import serial

    assert tuple(int(p) for p in serial.__version__.split(".")[:2]) >= (3, 5)
