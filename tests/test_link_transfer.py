"""Mission transfers over real loopback sockets against the simulated vehicle: upload and
download equality for MISSION, FENCE and RALLY, clear, set-current, both flavours and their
home items, the layout of mission files, TCP, bad connection strings, no vehicle, and a
scripted peer that breaks the protocol in ways the SimVehicle does not (no pymavlink mocks)."""

from __future__ import annotations

import math
import threading
import time
from dataclasses import replace

import pytest

from mavplan.errors import InputError
from mavplan.mavlink.connection import LinkError, mavlink, open_link, open_mavfile, parse_connection
from mavplan.mavlink.results import MissionTransferError, TransferResult
from mavplan.mavlink.transfer import MissionClient
from mavplan.mission import layout
from mavplan.mission.builder import drop_home
from mavplan.mission.items import FENCE, MISSION, RALLY, Mission
from mavplan.sim.testkit import free_udp_port, sample_mission, vehicle_link
from mavplan.sim.vehicle import SimVehicle

FAST_CLIENT = dict(timeout_s=0.3, retries=2)
FAST_VEHICLE = dict(upload_timeout_s=1.0, request_retry_s=0.1, readiness=False)


@pytest.mark.timeout(10)
@pytest.mark.parametrize("flavour", ["ardupilot", "px4"])
@pytest.mark.parametrize("mission_type", [MISSION, FENCE, RALLY])
def test_upload_download_equal(flavour, mission_type):
    with vehicle_link(flavour=flavour, client_kw=FAST_CLIENT, **FAST_VEHICLE) as (v, link, c):
        assert link.flavour == flavour
        m = sample_mission(12, mission_type, home=flavour == "ardupilot")
        rep = c.upload(m, verify=True)
        assert rep.verified and rep.count == 12
        assert v.holds(m)
        got = c.download(mission_type)
        assert got == v.profile.stored_mission(m)  # what the autopilot keeps of what was sent
        # the other types are untouched
        for other in {MISSION, FENCE, RALLY} - {mission_type}:
            assert len(v.mission(other)) == 0


@pytest.mark.timeout(10)
def test_progress_reports_every_item():
    seen = []
    with vehicle_link(client_kw=FAST_CLIENT, **FAST_VEHICLE) as (v, link, c):
        c.upload(sample_mission(7), verify=True, progress=lambda *a: seen.append(a))
    assert [s for s in seen if s[0] == "upload"] == [("upload", i, 7) for i in range(1, 8)]
    assert [s for s in seen if s[0] == "verify"] == [("verify", i, 7) for i in range(1, 8)]


@pytest.mark.timeout(10)
def test_500_items_verified():
    with vehicle_link(client_kw=FAST_CLIENT, **FAST_VEHICLE) as (v, link, c):
        m = sample_mission(500)
        assert c.upload(m, verify=True).verified
        assert v.holds(m)


@pytest.mark.timeout(10)
def test_replacing_a_mission_and_uploading_an_empty_one():
    with vehicle_link(flavour="px4", client_kw=FAST_CLIENT, **FAST_VEHICLE) as (v, link, c):
        c.upload(sample_mission(10, home=False), verify=True)
        b = sample_mission(4, offset=5000, home=False)
        c.upload(b, verify=True)
        assert v.holds(b)
        c.upload(Mission((), MISSION), verify=True)
        assert len(v.mission(MISSION)) == 0


@pytest.mark.timeout(10)
@pytest.mark.parametrize("flavour", ["ardupilot", "px4"])
def test_clear_one_type_keeps_the_others(flavour):
    fast = {k: v for k, v in FAST_VEHICLE.items() if k != "readiness"}
    with vehicle_link(flavour=flavour, client_kw=FAST_CLIENT, **fast, home=(47.3977, 8.5456, 488.0)) as (
        v,
        link,
        c,
    ):
        for mt in (MISSION, FENCE, RALLY):
            c.upload(sample_mission(5, mt), verify=True)
        c.clear(MISSION)
        assert len(v.mission(MISSION)) == 0
        assert len(v.mission(FENCE)) == 5 and len(v.mission(RALLY)) == 5
        got = c.download(MISSION)
        # an empty mission lists count 0 on both (ArduPilot SITL measured: MISSION_COUNT 0 after a
        # clear); ArduPilot still answers a request for item 0 with its home
        # (MissionItemProtocol_Waypoints::get_item "always allow HOME to be read")
        assert len(got) == 0
        if flavour == "ardupilot":
            link.mav.mission_request_int_send(1, 1, 0, MISSION)
            home = link.recv(2.0, ("MISSION_ITEM_INT",))
            assert home is not None and home.command == mavlink.MAV_CMD_NAV_WAYPOINT and home.x == round(47.3977e7)
        c.clear(FENCE)
        c.clear(RALLY)
        assert all(len(v.mission(t)) == 0 for t in (FENCE, RALLY))


@pytest.mark.timeout(10)
def test_set_current():
    with vehicle_link(client_kw=FAST_CLIENT, **FAST_VEHICLE) as (v, link, c):
        c.upload(sample_mission(8), verify=True)
        c.set_current(5)
        assert v.state().current_seq == 5
        c.set_current(2)
        assert v.state().current_seq == 2


@pytest.mark.timeout(10)
def test_set_current_out_of_range_fails_cleanly():
    """MAV_CMD_DO_SET_MISSION_CURRENT to an index the vehicle lacks is DENIED, as ArduPilot
    answers it (GCS_Common.cpp handle_command_do_set_mission_current: is_valid_index)."""
    with vehicle_link(client_kw=dict(timeout_s=0.2, retries=1), **FAST_VEHICLE) as (v, link, c):
        c.upload(sample_mission(4), verify=True)
        with pytest.raises(MissionTransferError) as e:
            c.set_current(40)
        assert e.value.result is TransferResult.DENIED
        with pytest.raises(InputError):
            c.set_current(-1)


@pytest.mark.timeout(10)
def test_invalid_item_rejected_with_its_result_and_old_mission_kept():
    with vehicle_link(client_kw=FAST_CLIENT, **FAST_VEHICLE) as (v, link, c):
        old = sample_mission(3)
        c.upload(old, verify=True)
        wrong = Mission.renumbered(list(sample_mission(3)), RALLY)
        with pytest.raises(MissionTransferError) as e:
            c.upload(wrong)
        assert e.value.result is TransferResult.UNSUPPORTED
        assert v.holds(old) and len(v.mission(RALLY)) == 0
        far = Mission.renumbered([old[0], replace(old[1], x=950_000_000)], MISSION)
        with pytest.raises(MissionTransferError) as e:
            c.upload(far)
        assert e.value.result is TransferResult.INVALID_PARAM5_X
        # ArduPilot is not atomic (MissionItemProtocol::handle_mission_count truncates to the new
        # count, handle_mission_item writes each item): the 2-item COUNT cut the old mission to 2
        # and item 0 was written before item 1 was refused; measured on SITL (r06abc)
        assert v.holds(Mission.renumbered([far[0], old[1]], MISSION))


@pytest.mark.timeout(10)
def test_no_space():
    with vehicle_link(client_kw=FAST_CLIENT, max_items=20, **FAST_VEHICLE) as (v, link, c):
        with pytest.raises(MissionTransferError) as e:
            c.upload(sample_mission(21))
        assert e.value.result is TransferResult.NO_SPACE


@pytest.mark.timeout(10)
def test_tcp_link():
    v = SimVehicle("tcpin:127.0.0.1:0", **FAST_VEHICLE)
    try:
        v.start()
        assert v.connect_string.startswith("tcp:127.0.0.1:")
        with open_link(v.connect_string, timeout_s=5) as link:
            c = MissionClient(link, **FAST_CLIENT)
            m = sample_mission(20)
            assert c.upload(m, verify=True).verified
        # a second ground station after the first went away
        with open_link(v.connect_string, timeout_s=5) as link:
            assert MissionClient(link, **FAST_CLIENT).download(MISSION) == v.profile.stored_mission(m)
    finally:
        v.stop()


@pytest.mark.timeout(10)
def test_vehicle_sending_to_a_listening_ground_station():
    """PX4 SITL style: the vehicle sends to udpin:127.0.0.1:PORT where the ground station listens."""
    port = free_udp_port()
    v = SimVehicle(f"udpout:127.0.0.1:{port}", flavour="px4", **FAST_VEHICLE)
    try:
        with open_link_after_start(v, f"udpin:127.0.0.1:{port}") as link:
            assert link.flavour == "px4"
            c = MissionClient(link, **FAST_CLIENT)
            m = sample_mission(6, home=False)
            assert c.upload(m, verify=True).verified
    finally:
        v.stop()


def open_link_after_start(v, connect):
    v.start()
    return open_link(connect, timeout_s=5)


@pytest.mark.parametrize(
    "text",
    ["", "udpin:127.0.0.1", "udpout:127.0.0.1:notaport", "tcp:127.0.0.1:70000", "carrier-pigeon:1", "udp::14550"],
)
def test_bad_connection_strings_name_the_field(text):
    with pytest.raises(InputError) as e:
        parse_connection(text, "--connect")
    assert e.value.field == "--connect"


def test_good_connection_strings():
    assert parse_connection("tcp:127.0.0.1:5760").kind == "tcp"
    assert parse_connection("udpin:127.0.0.1:14540").port == 14540
    assert parse_connection("udp:127.0.0.1:14550").kind == "udpin"
    ep = parse_connection("serial:/dev/ttyACM0:115200")
    assert (ep.kind, ep.device, ep.baud) == ("serial", "/dev/ttyACM0", 115200)


@pytest.mark.timeout(10)
def test_no_vehicle_is_a_link_error_in_bounded_time():
    port = free_udp_port()
    t = time.monotonic()
    with pytest.raises(LinkError):
        open_link(f"udpout:127.0.0.1:{port}", timeout_s=0.5)
    assert time.monotonic() - t < 3.0


# -- layout ----------------------------------------------------------------------------------
def test_layout_px4_drops_home_and_shifts():
    m = sample_mission(6)
    px4 = layout.to_vehicle(m, "px4")
    assert px4 == drop_home(m)
    assert len(px4) == 5 and [it.seq for it in px4] == list(range(5))
    assert px4[0].x == m[1].x and px4[0].current == 1
    assert layout.to_vehicle(m, "ardupilot") is m
    assert layout.to_vehicle(m, "generic") is m
    fence = sample_mission(4, FENCE)
    assert layout.to_vehicle(fence, "px4") is fence
    with pytest.raises(InputError):
        layout.to_vehicle(m, "betaflight")


def test_layout_back_to_file():
    m = sample_mission(6)
    home = layout.home_item(m[0].lat_deg, m[0].lon_deg, m[0].z)
    back = layout.to_file(layout.to_vehicle(m, "px4"), "px4", home)
    assert back == m
    assert layout.to_file(m, "ardupilot", None) is m
    guessed = layout.to_file(layout.to_vehicle(m, "px4"), "px4", None)
    assert guessed[0].x == m[1].x and len(guessed) == 6


@pytest.mark.timeout(10)
def test_mission_file_to_px4_and_back():
    m = sample_mission(9)
    with vehicle_link(flavour="px4", client_kw=FAST_CLIENT, **FAST_VEHICLE) as (v, link, c):
        c.upload(layout.to_vehicle(m, link.flavour), verify=True)
        held = v.mission(MISSION)
        assert len(held) == 8 and held[0].x == m[1].x
        home = layout.home_item(m[0].lat_deg, m[0].lon_deg, m[0].z)
        assert (
            layout.to_file(c.download(MISSION), link.flavour, home).items[1:] == v.profile.stored_mission(m).items[1:]
        )


# -- a scripted peer for what the simulated vehicle never does -------------------------------
class ScriptedVehicle:
    """A minimal autopilot on loopback (pymavlink, real sockets) whose answer to an upload is a
    script: ``on_count(conn, msg)`` and ``on_item(conn, msg)`` send what they like, and
    ``on_other(conn, msg)`` answers any other message."""

    def __init__(self, on_count, on_item=lambda conn, m: None, on_other=lambda conn, m: None):
        self.conn = open_mavfile("udpin:127.0.0.1:0", source_system=1, source_component=1)
        self.port = self.conn.port.getsockname()[1]
        self.on_count, self.on_item, self.on_other = on_count, on_item, on_other
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="ScriptedVehicle", daemon=True)

    def __enter__(self):
        self._thread.start()
        return self

    def __exit__(self, *exc):
        self._stop.set()
        self._thread.join(5)
        self.conn.close()

    def _run(self):
        next_hb = 0.0
        while not self._stop.is_set():
            if time.monotonic() >= next_hb:
                try:
                    self.conn.mav.heartbeat_send(
                        mavlink.MAV_TYPE_FIXED_WING, mavlink.MAV_AUTOPILOT_PX4, 0, 0, mavlink.MAV_STATE_STANDBY
                    )
                except OSError:
                    pass
                next_hb = time.monotonic() + 0.2
            m = self.conn.recv_msg()
            if m is None:
                self.conn.select(0.02)
                continue
            t = m.get_type()
            if t == "MISSION_COUNT":
                self.on_count(self.conn, m)
            elif t in ("MISSION_ITEM_INT", "MISSION_ITEM"):
                self.on_item(self.conn, m)
            else:
                self.on_other(self.conn, m)


@pytest.mark.timeout(10)
def test_request_out_of_range_is_a_protocol_error():
    def on_count(conn, m):
        conn.mav.mission_request_int_send(255, 190, 0, m.mission_type)

    def on_item(conn, m):
        conn.mav.mission_request_int_send(255, 190, 99, m.mission_type)

    with ScriptedVehicle(on_count, on_item) as sv:
        with open_link(f"udpout:127.0.0.1:{sv.port}", timeout_s=5) as link:
            with pytest.raises(MissionTransferError) as e:
                MissionClient(link, **FAST_CLIENT).upload(sample_mission(5))
    assert e.value.result is TransferResult.PROTOCOL_ERROR
    assert "item 99" in str(e.value)


@pytest.mark.timeout(10)
def test_an_ack_result_out_of_the_enum_is_error():
    """MISSION_ACK with a MAV_MISSION_RESULT the enum does not have (200) fails the upload as
    ERROR, named, instead of raising (issue 11)."""

    def on_count(conn, m):
        conn.mav.mission_ack_send(255, 190, 200, m.mission_type)

    with ScriptedVehicle(on_count) as sv:
        with open_link(f"udpout:127.0.0.1:{sv.port}", timeout_s=5) as link:
            with pytest.raises(MissionTransferError) as e:
                MissionClient(link, **FAST_CLIENT).upload(sample_mission(3))
    assert e.value.result is TransferResult.ERROR and "before item 0" in str(e.value)


@pytest.mark.timeout(10)
def test_a_downloaded_item_that_cannot_be_read_is_a_protocol_error():
    """A legacy MISSION_ITEM whose x is NaN (no int32 degE7) fails the download, named, instead
    of raising out of the client (issue 11)."""

    def on_other(conn, m):
        if m.get_type() == "MISSION_REQUEST_LIST":
            conn.mav.mission_count_send(255, 190, 2, m.mission_type)
        elif m.get_type() == "MISSION_REQUEST_INT":
            conn.mav.mission_item_send(255, 190, m.seq, 0, 16, 0, 1, 0, 0, 0, 0, math.nan, 8.5, 50, m.mission_type)

    with ScriptedVehicle(lambda conn, m: None, on_other=on_other) as sv:
        with open_link(f"udpout:127.0.0.1:{sv.port}", timeout_s=5) as link:
            with pytest.raises(MissionTransferError) as e:
                MissionClient(link, **FAST_CLIENT).download(MISSION)
    assert e.value.result is TransferResult.PROTOCOL_ERROR
    assert "item 0 cannot be read" in str(e.value)


@pytest.mark.timeout(10)
def test_messages_of_another_mission_type_are_ignored():
    """Requests and ACKs about the FENCE during a MISSION upload change nothing."""

    def on_count(conn, m):
        conn.mav.mission_ack_send(255, 190, mavlink.MAV_MISSION_ERROR, FENCE)
        conn.mav.mission_request_int_send(255, 190, 3, FENCE)
        conn.mav.mission_request_int_send(255, 190, 0, m.mission_type)

    def on_item(conn, m):
        conn.mav.mission_request_int_send(255, 190, 77, RALLY)
        if m.seq + 1 < 4:
            conn.mav.mission_request_int_send(255, 190, m.seq + 1, m.mission_type)
        else:
            conn.mav.mission_ack_send(255, 190, mavlink.MAV_MISSION_ERROR, RALLY)
            conn.mav.mission_ack_send(255, 190, mavlink.MAV_MISSION_ACCEPTED, m.mission_type)

    with ScriptedVehicle(on_count, on_item) as sv:
        with open_link(f"udpout:127.0.0.1:{sv.port}", timeout_s=5) as link:
            rep = MissionClient(link, **FAST_CLIENT).upload(sample_mission(4))
    assert rep.count == 4 and not rep.warnings


@pytest.mark.timeout(10)
def test_legacy_request_answered_and_accept_counts():
    """MISSION_REQUEST (ArduPilot's) is answered with MISSION_ITEM_INT too."""
    got = []

    def on_count(conn, m):
        conn.mav.mission_request_send(255, 190, 0, m.mission_type)

    def on_item(conn, m):
        got.append(m.get_type())
        if m.seq + 1 < 3:
            conn.mav.mission_request_send(255, 190, m.seq + 1, m.mission_type)
        else:
            conn.mav.mission_ack_send(255, 190, mavlink.MAV_MISSION_ACCEPTED, m.mission_type)

    with ScriptedVehicle(on_count, on_item) as sv:
        with open_link(f"udpout:127.0.0.1:{sv.port}", timeout_s=5) as link:
            MissionClient(link, **FAST_CLIENT).upload(sample_mission(3))
    assert got == ["MISSION_ITEM_INT"] * 3


@pytest.mark.timeout(15)
def test_flight_telemetry_after_arm_and_start():
    """The telemetry asked for, arming and MISSION_START over COMMAND_LONG (as a plane's start
    needs, commands.start_flight); the vehicle flies and reports GLOBAL_POSITION_INT,
    MISSION_CURRENT, MISSION_ITEM_REACHED and HOME_POSITION."""
    from mavplan.mavlink import commands

    with vehicle_link(client_kw=FAST_CLIENT, speedup=200.0, **FAST_VEHICLE) as (v, link, c):
        # ArduPlane leaves the ground only for a NAV_TAKEOFF (Plane::suppress_throttle; r04p)
        m = sample_mission(4)
        takeoff = replace(m[1], command=mavlink.MAV_CMD_NAV_TAKEOFF, param2=0.0, z=30.0)
        m = Mission.renumbered([m[0], takeoff, *m.items[1:]], MISSION)
        c.upload(m, verify=True)
        commands.request_telemetry(link, timeout_s=0.5)
        assert commands.start_flight(link, timeout_s=0.5) == ["current 1", "armed", "MISSION_START"]
        seen = {}
        deadline = time.monotonic() + 8
        while time.monotonic() < deadline and not {
            "MISSION_ITEM_REACHED",
            "GLOBAL_POSITION_INT",
            "MISSION_CURRENT",
            "HOME_POSITION",
        } <= set(seen):
            msg = link.recv(0.5, ("MISSION_ITEM_REACHED", "GLOBAL_POSITION_INT", "MISSION_CURRENT", "HOME_POSITION"))
            if msg is not None:
                seen.setdefault(msg.get_type(), msg)
        assert {"MISSION_ITEM_REACHED", "GLOBAL_POSITION_INT", "MISSION_CURRENT", "HOME_POSITION"} <= set(seen)
        assert seen["HOME_POSITION"].latitude == m[0].x
        s = v.state()
        # after its last item ArduPlane switches itself to RTL (Plane::exit_mission_callback, r03)
        assert s.armed and s.mode in ("AUTO", "RTL")


@pytest.mark.timeout(10)
def test_a_busy_udp_port_is_refused():
    """pymavlink's udpin would share a busy port silently (SO_REUSEADDR): refused instead."""
    v = SimVehicle("udpin:127.0.0.1:0", **FAST_VEHICLE)
    try:
        v.start()
        with pytest.raises(LinkError, match="cannot listen"):
            SimVehicle(f"udpin:127.0.0.1:{v.address[1]}").start()
        with pytest.raises(LinkError, match="cannot listen"):
            open_link(f"udpin:127.0.0.1:{v.address[1]}", timeout_s=0.2)
    finally:
        v.stop()
