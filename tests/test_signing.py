"""MAVLink 2 signing: keys, and the incoming check over real loopback UDP."""

from __future__ import annotations

import hashlib
import os
import stat
import warnings

import pytest
from pymavlink import mavutil
from pymavlink.dialects.v10 import common as common_v1

from mavplan.mavlink import dialect, signing

mod = dialect.load()
KEY = bytes.fromhex("8f0c9a7be15d2c4410aa3e6b7d92c05f1e3b4a6c8d0f2e1a9b7c5d3e1f0a2b4c")
OTHER_KEY = hashlib.sha256(b"not the key").digest()


# --------------------------------------------------------------------------- keys


def test_key_from_hex_file_raw_file_and_environment(tmp_path):
    hex_file = tmp_path / "key.hex"
    hex_file.write_text(KEY.hex().upper() + "\n")
    raw_file = tmp_path / "key.bin"
    raw_file.write_bytes(KEY)
    for p in (hex_file, raw_file):
        p.chmod(0o600)
        assert signing.load_key(p, env={}) == KEY
    assert signing.load_key(env={signing.ENV_VAR: KEY.hex()}) == KEY
    # the file given wins over the environment; nothing set means no signing
    assert signing.load_key(raw_file, env={signing.ENV_VAR: OTHER_KEY.hex()}) == KEY
    assert signing.load_key(env={}) is None
    assert signing.load_key(env={signing.ENV_VAR: "  "}) is None


@pytest.mark.parametrize(
    "content, problem",
    [
        (b"abcd", "64 hexadecimal digits or exactly 32 raw bytes"),
        (b"\x01" * 31, "64 hexadecimal digits or exactly 32 raw bytes"),
        (b"\x00" * 32, "all-zero"),
        (b"0" * 64 + b"\n", "all-zero"),
        (b"g" * 64, "64 hexadecimal digits or exactly 32 raw bytes"),
    ],
)
def test_bad_key_files_are_refused_without_showing_the_key(tmp_path, content, problem):
    p = tmp_path / "key"
    p.write_bytes(content)
    p.chmod(0o600)
    with pytest.raises(signing.SigningKeyError, match=problem) as e:
        signing.load_key(p, env={})
    assert str(p) in str(e.value)
    secret = content.strip().decode("latin-1")
    if len(secret) >= 8:  # long enough to be a key: never echoed
        assert secret not in str(e.value)
    assert e.value.exit_code == 2


def test_bad_environment_key_and_missing_file(tmp_path):
    with pytest.raises(signing.SigningKeyError, match=signing.ENV_VAR) as e:
        signing.load_key(env={signing.ENV_VAR: KEY.hex()[:-2]})
    assert KEY.hex()[:-2] not in str(e.value)
    with pytest.raises(signing.SigningKeyError, match="cannot read"):
        signing.load_key(tmp_path / "absent", env={})


def test_readable_key_file_warns(tmp_path):
    p = tmp_path / "key"
    p.write_text(KEY.hex())
    p.chmod(0o644)
    with pytest.warns(UserWarning, match="chmod 600"):
        assert signing.load_key(p, env={}) == KEY
    p.chmod(0o600)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        signing.load_key(p, env={})
    assert stat.S_IMODE(os.stat(p).st_mode) == 0o600


def test_passphrase_key_is_sha256_as_mavproxy_derives_it(monkeypatch, capsys):
    assert signing.key_from_passphrase("correct horse") == hashlib.sha256(b"correct horse").digest()
    with pytest.raises(signing.SigningKeyError):
        signing.key_from_passphrase("")
    import io

    monkeypatch.setattr("sys.stdin", io.StringIO("correct horse\n"))
    assert signing.main([]) == 0
    assert capsys.readouterr().out.strip() == hashlib.sha256(b"correct horse").hexdigest()


# --------------------------------------------------------------------------- on the link


@pytest.fixture
def link():
    """A signed receiver on 127.0.0.1 and a factory of senders to it (all closed afterwards)."""
    opened = []
    rx = dialect.connect("udpin:127.0.0.1:0", source_system=255, source_component=190)
    opened.append(rx)
    port = rx.port.getsockname()[1]

    def sender(key=None, sysid=42, compid=1, **kw):
        c = dialect.connect(f"udpout:127.0.0.1:{port}", source_system=sysid, source_component=compid)
        opened.append(c)
        if key is not None:
            signing.setup_signing(c, key, **kw)
        return c

    yield rx, sender
    for c in opened:
        c.close()


def send_threat(conn, threat_id):
    """Send a THREAT; returns the exact bytes that went on the wire."""
    msg = conn.mav.threat_encode(0, 0, 0, threat_id, mod.MAVPLAN_THREAT_ACTION_ADD, 361000000, 1271000000, 5000.0, 0.5)
    conn.mav.send(msg)
    return bytes(msg.get_msgbuf())


def received(rx, until_id, timeout=5.0):
    """Messages received up to and including the THREAT with ``until_id`` (a signed marker)."""
    out = []
    while True:
        m = rx.recv_match(blocking=True, timeout=timeout)
        assert m is not None, f"timed out; got {out}"
        out.append(m)
        if m.get_type() == "THREAT" and m.threat_id == until_id:
            return out


def threat_ids(msgs):
    return [m.threat_id for m in msgs if m.get_type() == "THREAT"]


def test_signed_accepted_unsigned_wrong_key_and_replay_rejected_and_counted(link):
    rx, sender = link
    guard = signing.setup_signing(rx, KEY)
    good = sender(KEY, sysid=42)
    plain = sender(None, sysid=43)
    forged = sender(OTHER_KEY, sysid=44)

    raw = send_threat(good, 1)
    send_threat(plain, 2)
    send_threat(forged, 3)
    good.write(raw)  # the same signed packet again: a replay
    send_threat(good, 4)
    msgs = received(rx, until_id=4)

    assert threat_ids(msgs) == [1, 4]
    bad = [m for m in msgs if m.get_type() == "BAD_DATA"]
    assert len(bad) == 3 and all(m.reason == "Invalid signature" for m in bad)
    assert guard.counters.as_dict() == {
        "signed_accepted": 2,
        "unsigned_allowed": 0,
        "unsigned_rejected": 1,
        "bad_signature_rejected": 1,
        "replay_rejected": 1,
        "rejected": 3,
    }
    assert [(r.reason, r.msg_id, r.src_system) for r in guard.recent] == [
        ("unsigned", 25000, None),
        ("bad_signature", 25000, 44),
        ("replay", 25000, 42),
    ]
    assert signing.guard_of(rx) is guard and signing.guard_of(plain) is None


def test_a_forged_future_timestamp_does_not_lock_out_the_genuine_sender(link):
    rx, sender = link
    guard = signing.setup_signing(rx, KEY)
    good = sender(KEY, sysid=42, link_id=3)
    send_threat(good, 1)
    assert threat_ids(received(rx, until_id=1)) == [1]
    # same stream (link id, system, component), wrong key, timestamp far ahead
    forger = sender(OTHER_KEY, sysid=42, link_id=3, initial_timestamp=good.mav.signing.timestamp + 10**9)
    send_threat(forger, 2)
    send_threat(good, 3)
    msgs = received(rx, until_id=3)
    assert threat_ids(msgs) == [3] and [m.get_type() for m in msgs] == ["BAD_DATA", "THREAT"]
    assert guard.counters.bad_signature_rejected == 1 and guard.counters.signed_accepted == 2


def test_an_old_recording_is_refused_as_a_new_stream(link):
    rx, sender = link
    guard = signing.setup_signing(rx, KEY)
    now_ts = rx.mav.signing.timestamp
    old = sender(KEY, sysid=50, link_id=1, initial_timestamp=now_ts - 2 * signing.NEW_STREAM_MAX_AGE)
    send_threat(old, 1)
    fresh = sender(KEY, sysid=51, link_id=1)
    send_threat(fresh, 2)
    assert threat_ids(received(rx, until_id=2)) == [2]
    assert guard.counters.replay_rejected == 1


def test_the_signed_link_signs_what_it_sends(link):
    rx, sender = link
    vehicle_side = sender(KEY, sysid=1, compid=1)
    # the receiver checks with the key: only a correctly signed heartbeat gets through
    guard = signing.setup_signing(rx, KEY)
    vehicle_side.mav.heartbeat_send(1, 3, 0, 0, 4)
    send_threat(vehicle_side, 9)
    msgs = received(rx, until_id=9)
    hb = [m for m in msgs if m.get_type() == "HEARTBEAT"]
    assert len(hb) == 1 and hb[0].get_signed() and hb[0].get_link_id() == vehicle_side.mav.signing.link_id
    assert guard.counters.signed_accepted == 2 and guard.counters.rejected == 0


def test_allowed_unsigned_types_pass_and_others_do_not(link):
    rx, sender = link
    guard = signing.setup_signing(rx, KEY, allow_unsigned=["RADIO_STATUS"])
    assert guard.allow_unsigned_ids == {mod.MAVLINK_MSG_ID_RADIO_STATUS}
    radio = sender(None, sysid=ord("3"), compid=ord("D"))
    radio.mav.radio_status_send(200, 190, 100, 90, 80, 0, 0)
    send_threat(radio, 5)  # unsigned THREAT: refused
    radio.mav.heartbeat_send(6, 8, 0, 0, 4, force_mavlink1=True)  # MAVLink 1 cannot be signed: refused
    good = sender(KEY)
    send_threat(good, 6)
    msgs = received(rx, until_id=6)
    assert [m.get_type() for m in msgs] == ["RADIO_STATUS", "BAD_DATA", "BAD_DATA", "THREAT"]
    assert guard.counters.unsigned_allowed == 1 and guard.counters.unsigned_rejected == 2
    assert [r.msg_id for r in guard.recent] == [25000, 0]


def test_unknown_allowed_name_and_double_setup_are_errors(link):
    rx, _ = link
    with pytest.raises(signing.InputError, match="NO_SUCH_MESSAGE"):
        signing.setup_signing(rx, KEY, allow_unsigned=["NO_SUCH_MESSAGE"])
    signing.setup_signing(rx, KEY)
    with pytest.raises(RuntimeError, match="already"):
        signing.setup_signing(rx, KEY)


def test_signing_refuses_a_mavlink1_connection():
    conn = mavutil.mavlink_connection("udpin:127.0.0.1:0")
    try:
        conn.mav = common_v1.MAVLink(conn, srcSystem=255, srcComponent=0)
        conn.WIRE_PROTOCOL_VERSION = "1.0"
        with pytest.raises(RuntimeError, match="MAVLink 2"):
            signing.setup_signing(conn, KEY)
    finally:
        conn.close()


def test_rejections_keep_bounded_memory(link):
    rx, sender = link
    guard = signing.setup_signing(rx, KEY)
    plain = sender(None)
    for i in range(200):
        send_threat(plain, i)
    good = sender(KEY)
    send_threat(good, 10_000)
    msgs = received(rx, until_id=10_000)
    n_bad = sum(m.get_type() == "BAD_DATA" for m in msgs)
    assert guard.counters.unsigned_rejected == n_bad > 0  # loopback may drop some under load
    assert len(guard.recent) == min(n_bad, 32)
