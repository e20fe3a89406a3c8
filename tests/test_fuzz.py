"""Issue 11, "one packet ends a link": a seeded fuzz of every message of mavplan's dialect
against every receive loop, and the packet that reproduced it.

What is sent: every message of the dialect (pymavlink's common.xml plus THREAT of
``mavplan/mavlink/dialects/mavplan.xml``, as ``dialect.load().mavlink_map`` lists them), each
field random for its wire type: integers over the type's whole range (its limits, small values,
anything; a valid enum value half the time where the field has an enum, so out-of-enum values
come the other half), floats NaN, +-inf, +-0, the float32/float64 extremes, a denormal and
ordinary values, char arrays of random bytes, number arrays element by element; the target ids
are the receiver's (0 or 1) 70 % of the time so that the handlers run. The mission and command
messages and THREAT go ten times a round, with a COMMAND_LONG's command one the receiver
handles 60 % of the time; each round ends with random datagrams that are no MAVLink at all.
After every 40 packets the fuzzer waits for the receiver's COMMAND_ACK to a REQUEST_MESSAGE
(the receiver has read them all, so nothing is lost to a full socket buffer and every run sends
the same packets in the same order).

Bounds: seed :data:`SEED`, :data:`ROUNDS` rounds (about 370 messages a round), over real UDP
sockets on 127.0.0.1; each test has its own ``pytest.mark.timeout`` and leaves no process or
thread behind.

After the fuzz every receiver must still do its job: the simulated vehicle (``mavplan sitl`` as
a process, both flavours) takes a normal upload, verified by read-back, and exits 0 on SIGTERM;
a ``mavplan fly --threats`` session (``FlySession`` in-process, the embedded vehicle) takes a
normal FENCE upload on its threats link and a normal THREAT, which is accepted and replanned
around, and the same after its embedded vehicle's port was fuzzed. No handler may raise at all
(the counters of :mod:`mavplan.mavlink.handler_errors` stay 0): what the fuzz sends is answered
or ignored, never an exception that was merely caught.
"""

from __future__ import annotations

import math
import os
import random
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from support import small_scenario_toml, wait_until

from mavplan.geo import enu_km_to_geodetic
from mavplan.mavlink import commands, dialect
from mavplan.mavlink.connection import mavlink, open_link
from mavplan.mavlink.transfer import MissionClient
from mavplan.mission.items import FENCE, Mission, MissionItem
from mavplan.planning.polyline import point_at_fraction
from mavplan.planning.scenario import load_scenario
from mavplan.replan import EventLog, FlyOptions, FlySession
from mavplan.sim.testkit import free_udp_port, sample_mission

ROOT = Path(__file__).resolve().parent.parent
SEED = 11
ROUNDS = 3
D = dialect.load()
MESSAGES = [D.mavlink_map[k] for k in sorted(D.mavlink_map)]
#: Sent ten times a round: the messages the receivers handle.
FOCUS = frozenset(
    {
        "HEARTBEAT",
        "MISSION_COUNT",
        "MISSION_REQUEST_LIST",
        "MISSION_REQUEST",
        "MISSION_REQUEST_INT",
        "MISSION_ITEM",
        "MISSION_ITEM_INT",
        "MISSION_CLEAR_ALL",
        "MISSION_WRITE_PARTIAL_LIST",
        "MISSION_ACK",
        "MISSION_SET_CURRENT",
        "COMMAND_LONG",
        "COMMAND_INT",
        "SET_MODE",
        "REQUEST_DATA_STREAM",
        "PARAM_REQUEST_LIST",
        "PARAM_REQUEST_READ",
        "THREAT",
    }
)
#: The commands the simulated vehicle and the threats link handle (a COMMAND_LONG/INT's command
#: is one of them 60 % of the time).
COMMANDS = (
    mavlink.MAV_CMD_COMPONENT_ARM_DISARM,
    mavlink.MAV_CMD_DO_SET_MODE,
    mavlink.MAV_CMD_MISSION_START,
    mavlink.MAV_CMD_DO_SET_MISSION_CURRENT,
    mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH,
    mavlink.MAV_CMD_DO_SET_HOME,
    mavlink.MAV_CMD_GET_HOME_POSITION,
    mavlink.MAV_CMD_REQUEST_MESSAGE,
    mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES,
    mavlink.MAV_CMD_SET_MESSAGE_INTERVAL,
    mavlink.MAV_CMD_GET_MESSAGE_INTERVAL,
)
_INT = {
    "int8_t": (-(2**7), 2**7 - 1),
    "uint8_t": (0, 2**8 - 1),
    "int16_t": (-(2**15), 2**15 - 1),
    "uint16_t": (0, 2**16 - 1),
    "int32_t": (-(2**31), 2**31 - 1),
    "uint32_t": (0, 2**32 - 1),
    "int64_t": (-(2**63), 2**63 - 1),
    "uint64_t": (0, 2**64 - 1),
}
_FLOAT_MAX = {"float": 3.4028234663852886e38, "double": 1.7976931348623157e308}
_FLOAT_EXP = {"float": 38, "double": 307}


# -- the generator ---------------------------------------------------------------------------
def random_number(rng: random.Random, wire_type: str, enum: str | None = None):
    if wire_type in _INT:
        lo, hi = _INT[wire_type]
        if enum is not None and rng.random() < 0.5:
            values = [v for v in D.enums[enum] if lo <= v <= hi]
            if values:
                return rng.choice(values)
        r = rng.random()
        if r < 0.15:
            return rng.choice((lo, hi, hi - 1, 0, 1))
        if r < 0.4:
            return rng.randint(max(lo, -300), min(hi, 300))
        return rng.randint(lo, hi)
    big = _FLOAT_MAX[wire_type]
    r = rng.random()
    if r < 0.15:
        return math.nan
    if r < 0.25:
        return rng.choice((math.inf, -math.inf))
    if r < 0.35:
        return rng.choice((0.0, -0.0, big, -big, 1e-45, 1.0, -1.0))
    if r < 0.6:
        return rng.uniform(-100.0, 100.0)
    return rng.uniform(-1.0, 1.0) * 10 ** rng.uniform(0, _FLOAT_EXP[wire_type])


def random_message(rng: random.Random, cls, targets=(1, 1)):
    """An instance of message class ``cls`` with random fields (see the module doc)."""
    lengths = dict(zip(cls.ordered_fieldnames, cls.array_lengths))
    enums = getattr(cls, "fieldenums_by_name", None) or {}
    values = []
    for name, wire_type in zip(cls.fieldnames, cls.fieldtypes):
        n = lengths[name]
        if name in ("target_system", "target_component") and rng.random() < 0.7:
            values.append(rng.choice((0, targets[name == "target_component"])))
        elif name == "command" and cls.msgname in ("COMMAND_LONG", "COMMAND_INT") and rng.random() < 0.6:
            values.append(rng.choice(COMMANDS))
        elif wire_type == "char":
            values.append(bytes(rng.randrange(256) for _ in range(rng.randint(0, n))))
        elif n:
            values.append([random_number(rng, wire_type, enums.get(name)) for _ in range(n)])
        else:
            values.append(random_number(rng, wire_type, enums.get(name)))
    return cls(*values)


def round_messages():
    for cls in MESSAGES:
        yield from [cls] * (10 if cls.msgname in FOCUS else 1)


# -- sending -----------------------------------------------------------------------------------
def connect(target: str, system: int = 250, component: int = 190):
    """A sender of the dialect on ``target`` (a connection string), MAVLink 2."""
    return dialect.connect(target, source_system=system, source_component=component)


def ping(conn, timeout_s: float = 5.0) -> None:
    """REQUEST_MESSAGE(AUTOPILOT_VERSION) to system 1 and wait for its COMMAND_ACK: the receiver
    is alive and has read what was sent before."""
    while conn.recv_msg() is not None:
        pass
    conn.mav.command_long_send(1, 1, mavlink.MAV_CMD_REQUEST_MESSAGE, 0, 148, 0, 0, 0, 0, 0, 0)
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        m = conn.recv_match(type="COMMAND_ACK", blocking=True, timeout=0.2)
        if m is not None and m.command == mavlink.MAV_CMD_REQUEST_MESSAGE and m.get_srcSystem() == 1:
            return
        conn.mav.command_long_send(1, 1, mavlink.MAV_CMD_REQUEST_MESSAGE, 0, 148, 0, 0, 0, 0, 0, 0)
    raise AssertionError(f"no answer from {conn.address} within {timeout_s:g} s")


def fuzz(conn, rng: random.Random, rounds: int = ROUNDS, between=None) -> int:
    """Send ``rounds`` rounds of the fuzz on ``conn``; ``between()`` runs at each sync. Returns
    how many packets went out."""
    sent = 0
    for _ in range(rounds):
        for cls in round_messages():
            conn.mav.send(random_message(rng, cls))
            sent += 1
            if sent % 40 == 0:
                ping(conn)
                if between is not None:
                    between()
        for _ in range(5):  # no MAVLink at all
            conn.write(bytes(rng.randrange(256) for _ in range(rng.randint(1, 280))))
            sent += 1
    ping(conn)
    return sent


def assert_no_handler_errors(*errors) -> None:
    for e in errors:
        assert e.total == 0, f"{e.where}: {e.as_dict()} (last: {e.last})"


# -- mavplan sitl as a process -------------------------------------------------------------------
class Sitl:
    """``python -m mavplan sitl`` on a free port, its stdout and stderr read by threads (a full
    pipe would block it); stopped by its PID."""

    def __init__(self, *args: str):
        self.port = free_udp_port()
        env = dict(os.environ, PYTHONPATH=str(ROOT), PYTHONUNBUFFERED="1")
        cmd = [sys.executable, "-m", "mavplan", "sitl", "--listen", f"udpin:127.0.0.1:{self.port}", *args]
        self.proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env, cwd=ROOT)
        self.lines: list[str] = []
        self.err: list[str] = []
        self._readers = [
            threading.Thread(target=self._read, args=(self.proc.stdout, self.lines), name="sitl-out", daemon=True),
            threading.Thread(target=self._read, args=(self.proc.stderr, self.err), name="sitl-err", daemon=True),
        ]
        for t in self._readers:
            t.start()
        wait_until(lambda: any("mavplan sitl:" in s for s in self.lines), 10.0, what="mavplan sitl starting")

    @staticmethod
    def _read(stream, into: list) -> None:
        for line in stream:
            into.append(line)

    @property
    def connect_string(self) -> str:
        return f"udpout:127.0.0.1:{self.port}"

    def terminate(self) -> tuple[int, str]:
        """SIGTERM to its PID; (exit code, stderr)."""
        os.kill(self.proc.pid, signal.SIGTERM)
        rc = self.proc.wait(timeout=10)
        for t in self._readers:
            t.join(5)
        return rc, "".join(self.err)

    def kill(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait(10)
        for t in self._readers:
            t.join(5)
        self.proc.stdout.close()
        self.proc.stderr.close()


def wait_for(conn, what, timeout_s: float = 2.0):
    """The first message for which ``what(m)`` holds, or None after ``timeout_s``."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        m = conn.recv_match(blocking=True, timeout=0.1)
        if m is not None and what(m):
            return m
    return None


def mission_ack(mt: int):
    return lambda m: m.get_type() == "MISSION_ACK" and m.mission_type == mt and m.get_srcSystem() == 1


@pytest.mark.timeout(15)
@pytest.mark.parametrize("flavour", ["ardupilot", "px4"])
def test_the_reproduction_unknown_mission_types_are_answered_and_sitl_lives(flavour):
    """The packet of issue 11 (MISSION_REQUEST_INT of mission_type 46 made ``mavplan sitl`` exit 1
    with "error: 46"), and 255, 201, 62, then every other mission message with those types.

    As ArduPilot answers them (``libraries/GCS_MAVLink/GCS_Common.cpp``: each handler asks
    ``get_prot_for_mission_type``, which has no protocol for these types):
    ``handle_mission_request_int`` and ``handle_mission_request`` return without an answer;
    ``handle_mission_count``, ``handle_mission_request_list``, ``handle_mission_clear_all``,
    ``handle_mission_write_partial_list`` and ``handle_mission_item`` send MISSION_ACK
    MAV_MISSION_UNSUPPORTED with the message's mission type (255, MAV_MISSION_TYPE_ALL, is a
    type of the enum for MISSION_CLEAR_ALL only). PX4 (``src/modules/mavlink/mavlink_mission.cpp``)
    also ignores a request for an item outside a download of that type; mavplan answers as
    ArduPilot for both flavours (``docs/link.md``)."""
    sitl = Sitl("--flavour", flavour, "--no-readiness", "--speedup", "10", "--home", "36.0,127.0,50")
    try:
        gcs = connect(sitl.connect_string, 255, 190)
        ping(gcs)
        for mt in (46, 255, 201, 62):
            gcs.mav.mission_request_int_send(1, 1, 0, mt)  # the reproduction, byte for byte
            gcs.mav.mission_request_send(1, 1, 0, mt)
            gcs.mav.mission_ack_send(1, 1, mavlink.MAV_MISSION_ACCEPTED, mt)
            ping(gcs)  # alive, and it answered none of the three
            assert sitl.proc.poll() is None
            mav = gcs.mav
            senders = [
                (mav.mission_count_send, (3,)),
                (mav.mission_request_list_send, ()),
                (mav.mission_write_partial_list_send, (0, 0)),
                (mav.mission_item_int_send, (0, 0, 16, 0, 1, 0, 0, 0, 0, 360000000, 1270000000, 50)),
                (mav.mission_item_send, (0, 0, 16, 0, 1, 0, 0, 0, 0, 36.0, 127.0, 50)),
            ]
            if mt != mavlink.MAV_MISSION_TYPE_ALL:
                senders.append((mav.mission_clear_all_send, ()))
            for send, args in senders:
                while gcs.recv_msg() is not None:
                    pass
                send(1, 1, *args, mt)
                ack = wait_for(gcs, mission_ack(mt))
                assert ack is not None and ack.type == mavlink.MAV_MISSION_UNSUPPORTED, (mt, ack)
        gcs.close()
        assert sitl.proc.poll() is None
        with open_link(sitl.connect_string, timeout_s=5) as link:  # and it still does its job
            m = sample_mission(6, home=flavour == "ardupilot")
            assert MissionClient(link, timeout_s=0.3, retries=3).upload(m, verify=True).verified
        rc, err = sitl.terminate()
    finally:
        sitl.kill()
    assert rc == 0, err
    assert "stopped" in "".join(sitl.lines) and "error" not in err


@pytest.mark.timeout(15)
@pytest.mark.parametrize("flavour", ["ardupilot", "px4"])
def test_fuzz_mavplan_sitl_then_a_normal_upload_and_sigterm(flavour):
    """Every message, fuzzed, at ``mavplan sitl`` (a process, stopped by its PID): it answers
    all of it (no handler raises: its status line never shows "bad messages"), then takes a
    normal upload verified by read-back and exits 0 on SIGTERM. The fuzzer (system 250) may
    leave an upload or a download open at the vehicle, which then refuses another ground
    station's transfer until it gives up (ArduPilot 8 s, PX4 5 s of its time; 1 s of wall time
    at least, ``docs/link.md``): the upload comes after that."""
    sitl = Sitl("--flavour", flavour, "--no-readiness", "--speedup", "10", "--home", "36.0,127.0,50")
    try:
        fuzzer = connect(sitl.connect_string)
        sent = fuzz(fuzzer, random.Random(SEED))
        fuzzer.close()
        assert sent > 1000 and sitl.proc.poll() is None
        time.sleep(1.2)  # the vehicle gives up what the fuzzer left open (see the docstring)
        with open_link(sitl.connect_string, timeout_s=5) as link:
            m = sample_mission(12, home=flavour == "ardupilot", offset=7_000)
            assert MissionClient(link, timeout_s=0.3, retries=3).upload(m, verify=True).verified
        rc, err = sitl.terminate()
    finally:
        sitl.kill()
    out = "".join(sitl.lines)
    assert rc == 0, err
    assert "stopped" in out and "bad messages" not in out, out[-2000:]
    assert "Traceback" not in err and "raised" not in err, err[-2000:]


SCENARIO_TOML = small_scenario_toml("fuzz-fly")


def _steps(r, seconds: float) -> None:
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        r.step()


def _replanned_around(r, events, threat_id: int) -> dict:
    """Step ``r`` until threat ``threat_id`` was accepted and a replan followed; that replan."""

    def done():
        r.step()
        added = [e for e in events.of("threat_accepted") if e["threat_id"] == threat_id and e["outcome"] == "added"]
        after = [e for e in events.of("replan") if added and e["t_s"] >= added[0]["t_s"]]
        return after[0] if after else None

    return wait_until(done, 10.0, what=f"a replan after THREAT {threat_id}")


def _threat_ahead(fs, conn, threat_id: int) -> None:
    """A normal THREAT (ADD, sigma 1.5 km, pk_max 0.9) on the route still to fly, from ``conn``."""
    r = fs.replanner
    wait_until(
        lambda: r.step() or (r._position_km() is not None and r.inbox.current_seq is not None), 5.0, what="a position"
    )
    remaining = r.plan.remaining_km(r._position_km(), r.inbox.current_seq)
    # halfway along the route, not the chord's midpoint: a route round an earlier threat can
    # pass far from its chord (issue 12's default plan goes round by the area's corner here)
    x, y = point_at_fraction(remaining, 0.5)
    lat, lon = enu_km_to_geodetic(float(x), float(y), fs.scenario.origin)
    conn.mav.threat_send(
        int(time.time() * 1e6), 0, 0, threat_id, dialect.THREAT_ADD, round(lat * 1e7), round(lon * 1e7), 1500.0, 0.9
    )


@pytest.mark.timeout(15)
def test_fuzz_a_fly_session_threats_link_and_embedded_vehicle(tmp_path):
    """``mavplan fly --threats`` (FlySession, the embedded ArduPlane): the reproduction packet,
    then every message fuzzed, first at the threats link, then at the embedded vehicle's port.
    After each, a normal upload (mavplan's MissionClient, verified) and a normal THREAT, which
    is accepted and replanned around. Both threads live on, nothing raised in a handler, no
    ``link_failed``. The fuzz may command the vehicle (disarm, other modes, a cleared mission,
    streams stopped: that is what its port is for), so the ground station that uploads after it
    asks for the telemetry again and starts the mission again (``commands.start_flight``) before
    the THREAT."""
    p = tmp_path / "fuzz-fly.toml"
    p.write_text(SCENARIO_TOML)
    events = EventLog()
    opts = FlyOptions(timeout_s=60)
    with FlySession(
        load_scenario(p), threats="udpin:127.0.0.1:0", events=events, options=opts, speedup=20.0,
        sim_kw={"readiness": False},
    ) as fs:  # fmt: skip
        r, tl, sim = fs.replanner, fs.threat_link, fs.sim
        r.start()
        _steps(r, 0.2)
        for target in (tl.connect_string, sim.connect_string):  # the packet of issue 11
            c = connect(target, 255, 190)
            c.mav.mission_request_int_send(1, 1, 0, 46)
            ping(c)
            c.close()
        assert tl.running and sim.running

        # (1) the threats link; then a normal FENCE upload and a normal THREAT
        fuzzer = connect(tl.connect_string, 255, 190)  # the ground station that uploads next
        assert fuzz(fuzzer, random.Random(SEED), between=r.step) > 1000
        fuzzer.close()
        _steps(r, 0.3)
        assert tl.running and sim.running
        circle = MissionItem(0, mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION, param1=900.0,
                             x=361500000, y=1270200000, mission_type=FENCE)  # fmt: skip
        fences = len(events.of("fence_received"))
        with open_link(tl.connect_string, timeout_s=5) as link:
            assert MissionClient(link, timeout_s=0.3, retries=3).upload(Mission((circle,), FENCE), verify=True).verified
        wait_until(lambda: r.step() or len(events.of("fence_received")) > fences, 5.0, what="the fence taken")
        _steps(r, 0.3)  # the fence's own replan
        sender = connect(tl.connect_string, 42, 1)
        _threat_ahead(fs, sender, 9001)
        rep = _replanned_around(r, events, 9001)
        assert rep["uploaded"] and rep["survivability_after"] > rep["survivability_before"], rep
        sender.close()

        # (2) the embedded vehicle's port; then a normal upload, the mission started again, a THREAT
        fuzzer = connect(sim.connect_string)
        assert fuzz(fuzzer, random.Random(SEED + 1), between=r.step) > 1000
        fuzzer.close()
        _steps(r, 1.2)  # what the fuzzer left open is given up (1 s of wall time at least)
        assert sim.running and tl.running
        with open_link(sim.connect_string, timeout_s=5, source_system=254) as link:
            assert MissionClient(link, timeout_s=0.3, retries=3).upload(r.plan.mission, verify=True).verified
            commands.request_telemetry(link)  # the fuzz may have stopped the streams
            commands.start_flight(link, arm_wait_s=5.0)
        _steps(r, 0.3)  # a replan the fuzz made fail is retried
        sender = connect(tl.connect_string, 43, 1)
        _threat_ahead(fs, sender, 9002)
        rep = _replanned_around(r, events, 9002)
        assert rep["uploaded"] and rep["survivability_after"] > rep["survivability_before"], rep
        sender.close()
        assert tl.running and sim.running and not events.of("link_failed")
        assert_no_handler_errors(tl.handler_errors, sim.handler_errors, fs.link.errors)
        result = r.finish("test over")
    assert result.summary["link_failed"] == []
    assert all(v is None or v["total"] == 0 for v in result.summary["handler_errors"].values())


@pytest.mark.timeout(15)
def test_fuzz_a_ground_station_link_with_the_autopilots_ids():
    """The ground-station side: every message, fuzzed, claiming to come from the autopilot
    (system 1, component 1), at the socket of a Link while it reads (``Link.recv`` and
    ``drain``, the hooks of its VehicleWatch and of the replanner's Inbox). No hook raises,
    what the watch and the inbox keep stays sane (positions within +-90 / +-180 degrees, at most
    16 STATUSTEXTs being joined), and a normal upload through the link is verified afterwards."""
    from mavplan.mavlink.watch import MAX_OPEN_TEXTS
    from mavplan.replan.vehicle_link import Inbox
    from mavplan.sim.vehicle import SimVehicle

    rng = random.Random(SEED + 2)
    with SimVehicle("udpin:127.0.0.1:0", readiness=False, home=(36.0, 127.0, 50.0)) as v:
        with open_link(v.connect_string, timeout_s=5, dialect=D) as link:
            inbox = Inbox(link)
            spoof = connect(f"udpout:127.0.0.1:{link.conn.port.getsockname()[1]}", 1, 1)
            sent = 0
            for _ in range(ROUNDS):
                for cls in round_messages():
                    spoof.mav.send(random_message(rng, cls, targets=(255, 190)))
                    sent += 1
                    if sent % 40 == 0:
                        link.idle(0.005)  # reads (and hooks) everything sent so far
            link.idle(0.05)
            spoof.close()
            assert sent > 1000
            assert_no_handler_errors(link.errors)
            for p in (link.watch.position, inbox.position_deg, link.watch.home):
                assert p is None or (abs(p[0]) <= 90 and abs(p[1]) <= 180), p
            assert len(link.watch._chunks) <= MAX_OPEN_TEXTS and len(inbox.threats) > 0
            # pymavlink's tables of named messages (PARAM_VALUE, NAMED_VALUE_*) do not grow
            assert all(not ps.params for ps in link.conn.param_state.values())
            assert "NAMED_VALUE_FLOAT" not in link.conn.sysid_state[1].messages
            m = sample_mission(10, offset=3_000)
            assert MissionClient(link, timeout_s=0.3, retries=3).upload(m, verify=True).verified
            inbox.detach()
