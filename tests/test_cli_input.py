"""Bad input through the command line, as a new user gives it: every output checked before any
work, figures in the format their suffix names, numbers the wire cannot carry refused when the
file is read, no fence cleared or dropped without being asked, connection hosts that cannot be
reached refused, and a last-resort handler for the unexpected. Exit 2 naming the field or
option and the value; exit 1 at run time; never a traceback."""

from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path

import pytest
from support import small_scenario_toml

from mavplan.cli import main
from mavplan.missionfiles import read_mission_file
from mavplan.sim.vehicle import SimVehicle

ROOT = Path(__file__).resolve().parent.parent
MISSIONS = ROOT / "missions"
WAYPOINTS = MISSIONS / "paper-30km.waypoints"
PLAN_400 = MISSIONS / "paper-400km.plan"
SCENARIO = MISSIONS / "paper-30km.toml"
NO_THREATS = small_scenario_toml("none", threat=False)


def run(*argv) -> int:
    return main([str(a) for a in argv])


def err_of(capsys) -> str:
    err = capsys.readouterr().err
    assert "Traceback" not in err
    return err


# -- outputs ---------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "argv, option, words",
    [
        (["plan", SCENARIO, "-o", "nodir/x.plan"], "--output", "does not exist"),
        (["plan", SCENARIO, "-o", "a.geojson", "-o", "b.kml"], "--output", "'.kml'"),
        (["plan", SCENARIO, "--plot", "nodir/x.png"], "--plot", "does not exist"),
        (["plan", SCENARIO, "--plot", "x.gif"], "--plot", ".png, .pdf, .svg"),
        (["plan", SCENARIO, "-o", "adir.plan"], "--output", "is a folder"),
        (["plan", SCENARIO, "-o", "/proc/x.plan"], "--output", "not writable"),
        (["convert", WAYPOINTS, "nodir/x.plan"], "OUT", "does not exist"),
        (["convert", WAYPOINTS, "adir.plan"], "OUT", "is a folder"),
        (["fly", SCENARIO, "--plot", "nodir/p.png"], "--plot", "does not exist"),
        (["fly", SCENARIO, "--events", "nodir/e.jsonl"], "--events", "does not exist"),
        (["fly", SCENARIO, "--events", "e.txt"], "--events", ".jsonl"),
        (["download", "-o", "nodir/x.plan"], "--output", "does not exist"),
        (["download", "-o", "adir.plan"], "--output", "is a folder"),
        (["download", "--type", "rally", "-o", "r.geojson"], "--output", ".plan"),
    ],
)
@pytest.mark.timeout(20)
def test_outputs_are_checked_before_any_work(tmp_path, monkeypatch, capsys, argv, option, words):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "adir.plan").mkdir()
    # download's --connect reaches nothing: were the output not checked first, it would wait 10 s and exit 1
    assert run(*argv) == 2
    err = err_of(capsys)
    assert f"{option}:" in err and words in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["adir.plan"]  # nothing written, not even the first -o


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into a read-only folder")
@pytest.mark.timeout(20)
def test_an_unwritable_folder_is_refused(tmp_path, capsys):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    assert run("plan", SCENARIO, "-o", ro / "x.plan") == 2
    assert "not writable" in err_of(capsys)


@pytest.mark.parametrize("suffix, magic", [(".png", b"\x89PNG"), (".pdf", b"%PDF"), (".jpg", b"\xff\xd8\xff")])
@pytest.mark.timeout(30)
def test_a_figure_is_written_in_the_format_its_suffix_names(tmp_path, capsys, suffix, magic):
    fig = tmp_path / f"m{suffix}"
    assert run("plan", SCENARIO, "--plot", fig) == 0
    assert fig.read_bytes()[: len(magic)] == magic
    svg = tmp_path / "m.svg"
    assert run("plan", SCENARIO, "--plot", svg) == 0
    assert b"<svg" in svg.read_bytes()[:1000]
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []  # no temporary left


# -- numbers the wire cannot carry -------------------------------------------------------------
def _waypoints_with(tmp_path, column: int, value: str) -> Path:
    lines = WAYPOINTS.read_text().splitlines()
    cols = lines[2].split("\t")
    cols[column] = value
    lines[2] = "\t".join(cols)
    p = tmp_path / "w.waypoints"
    p.write_text("\n".join(lines) + "\n")
    return p


@pytest.mark.parametrize("column, name", [(4, "param1"), (7, "param4"), (10, "z (altitude)")])
@pytest.mark.timeout(20)
def test_a_waypoints_value_beyond_float32_is_refused_when_read(tmp_path, capsys, column, name):
    p = _waypoints_with(tmp_path, column, "1e39")
    for argv in (["show", p], ["upload", p, "--connect", "udpout:127.0.0.1:9"], ["convert", p, tmp_path / "o.plan"]):
        assert run(*argv) == 2
        err = err_of(capsys)
        assert "line 3" in err and name in err and "float32" in err and "1e+39" in err
    assert not (tmp_path / "o.plan").exists()


@pytest.mark.timeout(20)
def test_nan_params_stay_allowed_and_float32_max_fits(tmp_path, capsys):
    assert run("show", _waypoints_with(tmp_path, 4, "nan")) == 0
    mf = read_mission_file(_waypoints_with(tmp_path, 4, "3.4028234e38"))
    assert math.isfinite(mf.mission[1].param1)
    assert math.isnan(read_mission_file(_waypoints_with(tmp_path, 5, "nan")).mission[1].param2)


@pytest.mark.timeout(20)
def test_plan_and_geojson_values_beyond_float32_are_refused(tmp_path, capsys):
    import json

    plan = json.loads(PLAN_400.read_text())
    plan["mission"]["items"][0]["params"][0] = 1e39
    plan["geoFence"]["circles"][3]["circle"]["radius"] = 1e39
    p = tmp_path / "m.plan"
    p.write_text(json.dumps(plan))
    assert run("show", p) == 2
    assert "mission.items[0].params[0]" in err_of(capsys)
    assert run("convert", PLAN_400, tmp_path / "m.geojson") == 0
    g = tmp_path / "m.geojson"
    g.write_text(g.read_text().replace('"param2": 50.0', '"param2": -2e39', 1))
    assert run("show", g) == 2
    assert ".properties.param2" in err_of(capsys)


@pytest.mark.timeout(20)
def test_threat_sigma_beyond_float32_is_exit_2(capsys):
    assert run("threat", "--connect", "udpout:127.0.0.1:9", "--wait", "0", "add", "--id", "1",
               "--lat", "36", "--lon", "127", "--sigma-m", "1e39") == 2  # fmt: skip
    assert "--sigma-m" in err_of(capsys)


# -- fences not cleared or dropped unasked ---------------------------------------------------
@pytest.fixture
def vehicle():
    v = SimVehicle("udpin:127.0.0.1:0", upload_timeout_s=1.0, request_retry_s=0.1, readiness=False)
    v.start()
    yield v
    v.stop()


@pytest.mark.timeout(30)
def test_upload_scenario_fence_without_threats_is_refused_and_the_fence_kept(vehicle, tmp_path, capsys):
    assert run("upload", PLAN_400, "--fence", "--connect", vehicle.connect_string, "-q") == 0
    fence = read_mission_file(PLAN_400).fence_mission()
    assert vehicle.holds(fence) and len(fence) == 100
    s = tmp_path / "none.toml"
    s.write_text(NO_THREATS)
    capsys.readouterr()
    assert run("upload", s, "--fence", "--connect", vehicle.connect_string, "-q") == 2
    err = err_of(capsys)
    assert "--fence:" in err and "no fence" in err
    assert vehicle.holds(fence)  # not wiped


@pytest.mark.timeout(20)
def test_convert_refuses_to_drop_a_fence_or_rally_points_unless_told(tmp_path, capsys):
    out = tmp_path / "o.waypoints"
    assert run("convert", PLAN_400, out) == 2
    err = err_of(capsys)
    assert "OUT:" in err and "cannot hold the fence" in err and "100 fence circles" in err and "--drop-fence" in err
    assert not out.exists()
    assert run("convert", PLAN_400, out, "--drop-fence") == 0
    said = capsys.readouterr().out
    assert "left out (.waypoints cannot hold them): 100 fence circles" in said
    assert read_mission_file(out).mission == read_mission_file(PLAN_400).mission
    # rally points: a .plan holds them, a .geojson does not
    import json

    plan = json.loads(PLAN_400.read_text())
    plan["rallyPoints"]["points"] = [[36.1, 127.1, 50.0]]
    rp = tmp_path / "r.plan"
    rp.write_text(json.dumps(plan))
    assert run("convert", rp, tmp_path / "r.geojson") == 2
    assert "--drop-rally" in err_of(capsys)
    assert run("convert", rp, tmp_path / "r.geojson", "--drop-rally") == 0
    assert "100 fence circles; left out (.geojson cannot hold them): 1 rally points" in capsys.readouterr().out
    assert run("convert", rp, tmp_path / "again.plan") == 0
    assert read_mission_file(tmp_path / "again.plan").rally == ((36.1, 127.1, 50.0),)


# -- connection hosts ------------------------------------------------------------------------
@pytest.mark.parametrize(
    "connect, words",
    [
        ("udpout:256.0.0.1:14550", "256.0.0.1 is not a valid IPv4 address"),
        ("udpout:example.invalid:14550", "example.invalid does not resolve"),
        ("tcp:vehicle.invalid.:5760", "does not resolve"),
        ("udpin:bad_host:14550", "not a valid host name"),
    ],
)
@pytest.mark.timeout(10)
def test_hosts_that_cannot_be_reached_are_input_errors(capsys, connect, words):
    for argv in (["upload", WAYPOINTS], ["clear"], ["threat", "clear"], ["fly", SCENARIO]):
        argv = [*argv[:1], "--connect", connect, *argv[1:]] if argv[0] == "threat" else [*argv, "--connect", connect]
        assert run(*argv) == 2, argv
        err = err_of(capsys)
        assert "--connect:" in err and words in err
    assert run("fly", SCENARIO, "--threats", connect) == 2
    assert "--threats:" in err_of(capsys)


# -- the last resort -------------------------------------------------------------------------
@pytest.mark.timeout(20)
def test_an_unexpected_error_is_one_line_exit_1_and_the_traceback_only_with_v(monkeypatch, capsys):
    from mavplan.cli import show_cmd

    def broken(mission):
        raise RuntimeError("a bug")

    monkeypatch.setattr(show_cmd, "format_table", broken)
    assert run("show", WAYPOINTS) == 1
    err = capsys.readouterr().err
    assert err.strip().splitlines()[-1] == (
        "mavplan show: error: unexpected RuntimeError: a bug (run with -v for the traceback)"
    )
    assert "Traceback" not in err
    assert run("show", WAYPOINTS, "-v") == 1
    err = capsys.readouterr().err
    assert "Traceback" in err and "mavplan show: error: unexpected RuntimeError: a bug" in err


@pytest.mark.timeout(30)
def test_a_closed_stdout_pipe_is_no_traceback(tmp_path):
    lines = WAYPOINTS.read_text().splitlines()
    item = lines[-2].split("\t")
    body = ["\t".join([str(i), *item[1:]]) for i in range(1, 6000)]
    big = tmp_path / "big.waypoints"
    big.write_text("\n".join([lines[0], lines[1], *body]) + "\n")
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.Popen([sys.executable, "-m", "mavplan", "show", str(big)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, env=env)  # fmt: skip
    try:
        proc.stdout.readline()
        proc.stdout.close()  # `| head -1`
        err = proc.stderr.read().decode()
        proc.wait(20)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 1 and "Traceback" not in err and "BrokenPipe" not in err, err
