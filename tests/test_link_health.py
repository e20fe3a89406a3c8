"""`mavplan fly` when a link's thread dies anyway (issue 11): no message ends one
(tests/test_fuzz.py), so the death is injected here into mavplan's own code, outside the
message handlers. The threats link's death is logged (``link_failed``, a line on stderr, the
summary's ``link_failed``) and the flight goes on; the embedded vehicle's ends the flight, exit 1
naming the link and the error instead of a timeout."""

from __future__ import annotations

import json

import pytest
from support import small_scenario_toml

from mavplan.cli import main
from mavplan.replan.threat_link import ThreatLink
from mavplan.sim.testkit import free_udp_port
from mavplan.sim.vehicle import SimVehicle

SCENARIO_TOML = small_scenario_toml("link-health", threat=False)


def _fly(tmp_path, *extra) -> tuple[int, list[dict]]:
    scenario = tmp_path / "s.toml"
    scenario.write_text(SCENARIO_TOML)
    events = tmp_path / "events.jsonl"
    rc = main(["fly", str(scenario), "--events", str(events), "--speedup", "300", "--timeout", "30", *extra])
    return rc, [json.loads(s) for s in events.read_text().splitlines()]


@pytest.mark.timeout(40)
def test_the_threats_link_dying_is_logged_and_the_flight_goes_on(tmp_path, capsys, monkeypatch):
    def dies(self):
        raise RuntimeError("injected into the threats link's loop")

    monkeypatch.setattr(ThreatLink, "_signing_rejections", dies)  # called each turn, outside any handler
    rc, lines = _fly(tmp_path, "--threats", f"udpin:127.0.0.1:{free_udp_port()}")
    err = capsys.readouterr().err
    assert rc == 0  # the vehicle flew on and reached the goal
    failed = [e for e in lines if e["event"] == "link_failed"]
    assert [(e["link"], e["reason"], e["fatal"]) for e in failed] == [
        ("threats", "RuntimeError: injected into the threats link's loop", False)
    ]
    assert "the threats link failed (RuntimeError: injected into the threats link's loop)" in err
    summary = lines[-1]
    assert summary["event"] == "summary" and summary["goal_reached"]
    assert [f["link"] for f in summary["link_failed"]] == ["threats"]


@pytest.mark.timeout(40)
def test_the_embedded_vehicle_dying_ends_the_flight_naming_it(tmp_path, capsys, monkeypatch):
    send_position = SimVehicle.send_position

    def dies_in_flight(self):
        if self.flight.started:
            raise RuntimeError("injected into the vehicle's streams")
        send_position(self)

    monkeypatch.setattr(SimVehicle, "send_position", dies_in_flight)  # a stream, outside any handler
    rc, lines = _fly(tmp_path)
    err = capsys.readouterr().err
    assert rc == 1
    assert "the vehicle link failed (RuntimeError: injected into the vehicle's streams); the flight ends" in err
    assert "did not reach the goal (the vehicle link failed: RuntimeError: injected" in err
    done = [e for e in lines if e["event"] == "mission_complete"]
    assert done and done[0]["reason"] == "link failed" and not done[0]["goal_reached"]
    assert [f["link"] for f in lines[-1]["link_failed"]] == ["vehicle"]
