"""``mavplan threat`` against a signing planner (the threats link of ``mavplan fly``, on
127.0.0.1): the right key sends; a wrong key says the HEARTBEATs failed the signature check;
no key is refused before anything is sent, since the planner would refuse an unsigned THREAT.
And ``mavplan fly``'s header names the threats link as the user gave it and where a sender
connects."""

from __future__ import annotations

import time

import pytest
from support import wait_until

from mavplan.cli import main
from mavplan.replan.threat_link import ThreatLink

KEY_HEX = "5a" * 32
SCENARIO_TOML = """
name = "header"
[origin]
lat_deg = 36.0
lon_deg = 127.0
[area]
x_km = [0.0, 10.0]
y_km = [0.0, 10.0]
[route]
start_km = [1.0, 5.0]
goal_km = [9.0, 5.0]
altitude_m = 300.0
speed_m_s = 30.0
"""


@pytest.fixture
def signed_planner():
    with ThreatLink("udpin:127.0.0.1:0", signing_key=bytes.fromhex(KEY_HEX)) as link:
        yield link


def _key_file(tmp_path, hex_digits: str):
    p = tmp_path / "k.hex"
    p.write_text(hex_digits + "\n")
    p.chmod(0o600)
    return str(p)


def _threats(link):
    return [e for e in link.take() if e[0] == "threat"]


ADD = ["add", "--id", "7", "--lat", "36.0", "--lon", "127.0", "--sigma-m", "500"]


@pytest.mark.timeout(20)
def test_the_right_key_sends(signed_planner, tmp_path, capsys, monkeypatch):
    monkeypatch.delenv("MAVPLAN_SIGNING_KEY", raising=False)
    key = _key_file(tmp_path, KEY_HEX)
    assert main(["threat", "--connect", signed_planner.connect_string, "--signing-key", key, *ADD]) == 0
    assert "(signed)" in capsys.readouterr().out
    got = wait_until(lambda: _threats(signed_planner), 5.0, what="the THREAT")
    assert got[0][2].threat_id == 7


@pytest.mark.timeout(20)
def test_a_wrong_key_says_the_heartbeats_failed_the_signature_check(signed_planner, tmp_path, capsys, monkeypatch):
    monkeypatch.delenv("MAVPLAN_SIGNING_KEY", raising=False)
    key = _key_file(tmp_path, "a7" * 32)
    assert main(["threat", "--connect", signed_planner.connect_string, "--signing-key", key, "--wait", "2", *ADD]) == 1
    err = capsys.readouterr().err
    assert "failed the signature check" in err and "another key" in err and "no HEARTBEAT" not in err


@pytest.mark.timeout(20)
def test_no_key_against_a_signing_planner_is_refused_and_nothing_sent(signed_planner, capsys, monkeypatch):
    monkeypatch.delenv("MAVPLAN_SIGNING_KEY", raising=False)
    assert main(["threat", "--connect", signed_planner.connect_string, "--wait", "2", *ADD]) == 1
    err = capsys.readouterr().err
    assert "signs its messages" in err and "--signing-key" in err and "nothing sent" in err
    time.sleep(0.3)
    assert _threats(signed_planner) == []


@pytest.mark.timeout(20)
def test_a_key_against_a_planner_that_does_not_sign_says_so(tmp_path, capsys, monkeypatch):
    monkeypatch.delenv("MAVPLAN_SIGNING_KEY", raising=False)
    with ThreatLink("udpin:127.0.0.1:0") as plain:
        key = _key_file(tmp_path, KEY_HEX)
        assert main(["threat", "--connect", plain.connect_string, "--signing-key", key, "--wait", "2", *ADD]) == 1
    assert "unsigned" in capsys.readouterr().err


@pytest.mark.timeout(60)
def test_fly_header_names_the_threats_link_as_given_and_where_senders_connect(tmp_path, capsys):
    s = tmp_path / "header.toml"
    s.write_text(SCENARIO_TOML)
    assert main(["fly", str(s), "--speedup", "1000", "--threats", "udpin:127.0.0.1:0"]) == 0
    header = next(line for line in capsys.readouterr().err.splitlines() if line.startswith("mavplan fly:"))
    assert "threats link udpin:127.0.0.1:0 (senders connect to udpout:127.0.0.1:" in header
