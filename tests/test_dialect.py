"""The mavplan dialect: mavgen's code for THREAT, its cache, and its use on mavutil connections."""

from __future__ import annotations

import re
from pathlib import Path

import pymavlink
import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import common

from mavplan.mavlink import dialect

mod = dialect.load()


def roundtrip(msg, src=(42, 1)):
    """Pack with the generated code and decode with a fresh parser of it."""
    tx = mod.MAVLink(None, srcSystem=src[0], srcComponent=src[1])
    buf = msg.pack(tx)
    rx = mod.MAVLink(None)
    out = rx.parse_buffer(buf)
    assert out is not None and len(out) == 1
    return buf, out[0]


@pytest.fixture
def udp_pair():
    """A receiving (udpin) and a sending (udpout) connection on 127.0.0.1, both in the dialect."""
    opened = []
    rx = dialect.connect("udpin:127.0.0.1:0", source_system=255, source_component=190)
    opened.append(rx)
    port = rx.port.getsockname()[1]

    def sender(**kw):
        c = dialect.connect(f"udpout:127.0.0.1:{port}", **kw)
        opened.append(c)
        return c

    yield rx, sender, port
    for c in opened:
        c.close()


def test_threat_message_is_generated_as_the_xml_defines_it():
    assert mod.MAVLINK_MSG_ID_THREAT == dialect.MSG_ID_THREAT == 25000
    cls = mod.MAVLink_threat_message
    assert cls.fieldnames == [
        "time_usec",
        "target_system",
        "target_component",
        "threat_id",
        "action",
        "lat",
        "lon",
        "sigma",
        "pk_max",
    ]
    assert dict(zip(cls.fieldnames, cls.fieldtypes)) == {
        "time_usec": "uint64_t",
        "target_system": "uint8_t",
        "target_component": "uint8_t",
        "threat_id": "uint32_t",
        "action": "uint8_t",
        "lat": "int32_t",
        "lon": "int32_t",
        "sigma": "float",
        "pk_max": "float",
    }
    assert cls.fieldunits_by_name == {"time_usec": "us", "lat": "degE7", "lon": "degE7", "sigma": "m"}
    entries = {v: e.name for v, e in mod.enums["MAVPLAN_THREAT_ACTION"].items() if not e.name.endswith("ENUM_END")}
    assert entries == {
        1: "MAVPLAN_THREAT_ACTION_ADD",
        2: "MAVPLAN_THREAT_ACTION_UPDATE",
        3: "MAVPLAN_THREAT_ACTION_REMOVE",
        4: "MAVPLAN_THREAT_ACTION_CLEAR_ALL",
    }
    assert (dialect.THREAT_ADD, dialect.THREAT_UPDATE, dialect.THREAT_REMOVE, dialect.THREAT_CLEAR_ALL) == (
        mod.MAVPLAN_THREAT_ACTION_ADD,
        mod.MAVPLAN_THREAT_ACTION_UPDATE,
        mod.MAVPLAN_THREAT_ACTION_REMOVE,
        mod.MAVPLAN_THREAT_ACTION_CLEAR_ALL,
    )


def test_message_id_is_used_by_no_dialect_pymavlink_ships():
    xml_dir = Path(pymavlink.__file__).parent / "dialects" / "v20"
    ids = {}
    for f in xml_dir.glob("*.xml"):
        for m in re.finditer(r'<message\s+id="(\d+)"\s+name="(\w+)"', f.read_text(encoding="utf-8")):
            ids.setdefault(int(m.group(1)), []).append((f.name, m.group(2)))
    assert len(ids) > 300  # the scan found the dialects
    assert not any(25000 <= i < 25100 for i in ids), [ids[i] for i in ids if 25000 <= i < 25100]
    assert "THREAT" not in {name for v in ids.values() for _, name in v}


def test_threat_packs_and_unpacks_at_the_field_limits():
    msg = mod.MAVLink_threat_message(
        2**64 - 1, 255, 190, 2**32 - 1, mod.MAVPLAN_THREAT_ACTION_UPDATE, -900000000, 1800000000, 12345.5, 1.0
    )
    buf, out = roundtrip(msg)
    assert buf[0] == 0xFD  # MAVLink 2 (id 25000 does not fit MAVLink 1)
    assert out.get_type() == "THREAT" and out.get_msgId() == 25000
    assert (
        out.time_usec,
        out.target_system,
        out.target_component,
        out.threat_id,
        out.action,
        out.lat,
        out.lon,
        out.sigma,
        out.pk_max,
    ) == (2**64 - 1, 255, 190, 2**32 - 1, 2, -900000000, 1800000000, 12345.5, 1.0)
    assert (out.get_srcSystem(), out.get_srcComponent()) == (42, 1)


def test_a_corrupted_threat_packet_is_not_decoded():
    msg = mod.MAVLink_threat_message(1, 0, 0, 7, 1, 360000000, 1270000000, 1000.0, 0.5)
    buf = bytearray(msg.pack(mod.MAVLink(None, 1, 1)))
    buf[12] ^= 0x40  # a payload bit flipped: the CRC (with THREAT's CRC_EXTRA) no longer matches
    rx = mod.MAVLink(None)
    rx.robust_parsing = True
    out = rx.parse_buffer(bytes(buf))
    assert [m.get_type() for m in out] == ["BAD_DATA"]


def test_common_messages_are_wire_compatible_with_pymavlink_common():
    ours = mod.MAVLink(None, 1, 1)
    theirs = common.MAVLink(None, 1, 1)
    item = mod.MAVLink_mission_item_int_message(
        1, 1, 3, 6, 16, 0, 1, 0.0, 50.0, 0.0, 0.0, 361234567, 1271234567, 1000.0, 0
    )
    decoded = common.MAVLink(None).parse_buffer(item.pack(ours))
    assert decoded[0].get_type() == "MISSION_ITEM_INT"
    assert (decoded[0].seq, decoded[0].x, decoded[0].y, decoded[0].z, decoded[0].param2) == (
        3,
        361234567,
        1271234567,
        1000.0,
        50.0,
    )
    hb = common.MAVLink_heartbeat_message(1, 3, 0, 0, 4, 3)
    back = mod.MAVLink(None).parse_buffer(hb.pack(theirs))
    assert back[0].get_type() == "HEARTBEAT" and back[0].autopilot == 3


def test_threat_over_loopback_udp_with_mavutil(udp_pair):
    rx, sender, _ = udp_pair
    tx = sender(source_system=42, source_component=1)
    tx.mav.threat_send(
        1_700_000_000_000_000, 0, 0, 7, mod.MAVPLAN_THREAT_ACTION_ADD, 361000000, 1271000000, 12000.0, 0.75
    )
    tx.mav.heartbeat_send(6, 8, 0, 0, 4)
    msg = rx.recv_match(type="THREAT", blocking=True, timeout=5)
    assert msg is not None
    assert (msg.threat_id, msg.action, msg.lat, msg.lon, msg.sigma, msg.pk_max, msg.time_usec) == (
        7,
        1,
        361000000,
        1271000000,
        12000.0,
        0.75,
        1_700_000_000_000_000,
    )
    assert (msg.get_srcSystem(), msg.get_srcComponent()) == (42, 1)
    hb = rx.recv_match(type="HEARTBEAT", blocking=True, timeout=5)
    assert hb is not None and hb.type == 6
    # receiving MAVLink 2 did not make mavutil swap the dialect object back
    assert dialect.is_attached(rx) and rx.WIRE_PROTOCOL_VERSION == "2.0"
    assert rx.sysid_state[42].messages["THREAT"].threat_id == 7  # mavutil's per-system store has it


def test_a_plain_mavutil_peer_skips_threat_and_keeps_parsing(udp_pair):
    _, _, _ = udp_pair
    plain = mavutil.mavlink_connection("udpin:127.0.0.1:0")
    try:
        port = plain.port.getsockname()[1]
        tx = dialect.connect(f"udpout:127.0.0.1:{port}", source_system=42, source_component=1)
        try:
            tx.mav.threat_send(0, 0, 0, 7, 1, 361000000, 1271000000, 12000.0, 0.75)
            tx.mav.heartbeat_send(6, 8, 0, 0, 4)
            first = plain.recv_match(blocking=True, timeout=5)
            second = plain.recv_match(blocking=True, timeout=5)
        finally:
            tx.close()
        assert first.get_type() == "UNKNOWN_25000"
        assert second.get_type() == "HEARTBEAT"
    finally:
        plain.close()


def test_attach_keeps_the_connection_identity_and_refuses_after_signing():
    conn = mavutil.mavlink_connection("udpin:127.0.0.1:0", source_system=17, source_component=191)
    try:
        conn.mav.seq = 9
        dialect.attach(conn)
        assert (conn.mav.srcSystem, conn.mav.srcComponent, conn.mav.seq) == (17, 191, 9)
        assert conn.mav.robust_parsing
        assert dialect.attach(conn) is conn  # idempotent
    finally:
        conn.close()
    conn = mavutil.mavlink_connection("udpin:127.0.0.1:0")
    try:
        conn.setup_signing(bytes(range(1, 33)))
        with pytest.raises(dialect.DialectError, match="before setting up signing"):
            dialect.attach(conn)
    finally:
        conn.close()


def test_connect_refuses_a_dialect_argument():
    with pytest.raises(TypeError):
        dialect.connect("udpin:127.0.0.1:0", dialect="common")


def test_the_cached_code_is_what_mavgen_makes_of_the_xml_now():
    files = dialect.source_files()
    assert [n for n, _ in files][:2] == ["mavplan.xml", "common.xml"]
    assert {"standard.xml", "minimal.xml"} <= {n for n, _ in files}
    fresh = dialect.generate(files)
    assert Path(mod.__file__).read_text(encoding="utf-8") == fresh
    assert "MAVLINK_MSG_ID_THREAT = 25000" in fresh


def test_cache_key_follows_the_sources(tmp_path, monkeypatch):
    files = dialect.source_files()
    h = dialect.source_hash(files)
    changed = [(files[0][0], files[0][1].replace(b"Threat id", b"Threat number"))] + files[1:]
    assert dialect.source_hash(changed) != h
    assert dialect.source_hash(list(files)) == h
    monkeypatch.setenv(dialect.CACHE_ENV, str(tmp_path / "cache"))
    path = dialect._ensure_cached(files)
    assert path == tmp_path / "cache" / f"mavplan_v20_{h}.py"
    assert path.read_text(encoding="utf-8") == Path(mod.__file__).read_text(encoding="utf-8")
    assert dialect._ensure_cached(files) == path  # found, not regenerated


def test_load_works_without_a_writable_cache(tmp_path, monkeypatch):
    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    monkeypatch.setenv(dialect.CACHE_ENV, str(blocker / "cache"))
    monkeypatch.setattr(dialect, "_module", None)
    monkeypatch.setitem(__import__("sys").modules, dialect.MODULE_NAME, mod)
    fresh = dialect.load()
    assert fresh is not mod and fresh.MAVLINK_MSG_ID_THREAT == 25000
    assert not (blocker.parent / "cache").exists()
    _, out = roundtrip(fresh.MAVLink_threat_message(0, 0, 0, 1, 4, 0, 0, 0.0, 0.0))
    assert out.action == 4


def test_a_missing_include_is_a_clear_error(tmp_path, monkeypatch):
    monkeypatch.setattr(dialect, "include_search_path", lambda: [tmp_path])
    with pytest.raises(dialect.DialectError, match=r"common\.xml.*" + re.escape(str(tmp_path))):
        dialect.source_files()


def test_module_entry_point_prints_the_cache_path(capsys):
    assert dialect.main([]) == 0
    assert capsys.readouterr().out.strip() == str(Path(mod.__file__))
