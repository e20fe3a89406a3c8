"""Scenario files and `mavplan plan` as a user runs it: errors name the field, exit code 2."""

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from mavplan.cli import main
from mavplan.errors import ScenarioError
from mavplan.planning.scenario import load_scenario, scenario_from_dict

MISSIONS = Path(__file__).resolve().parent.parent / "missions"

GOOD = """
[origin]
lat_deg = 36.0
lon_deg = 127.0
[area]
x_km = [0.0, 30.0]
y_km = [0.0, 30.0]
[route]
start_km = [1.0, 1.0]
goal_km = [29.0, 29.0]
altitude_m = 500.0
[[threats]]
x_km = 15.0
y_km = 15.0
sigma_km = 2.0
pk_max = 0.9
"""


def write(tmp_path, text, name="s.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_good_scenario_loads_with_defaults(tmp_path):
    s = load_scenario(write(tmp_path, GOOD))
    assert s.name == "s" and s.aggregation == "independent"
    assert s.threats[0].pk_max == 0.9 and s.route.speed_m_s is None


def test_json_with_the_same_keys(tmp_path):
    s = load_scenario(MISSIONS / "paper-30km.toml")
    p = tmp_path / "x.json"
    p.write_text(json.dumps(s.to_dict()))
    assert load_scenario(p) == s


@pytest.mark.parametrize(
    "old,new,field",
    [
        ("sigma_km = 2.0", "sigma_km = -1.0", "threats[0].sigma_km"),
        ("sigma_km = 2.0", "sigma_km = 0.0", "threats[0].sigma_km"),
        ("sigma_km = 2.0", "sigma_km = nan", "threats[0].sigma_km"),
        ("pk_max = 0.9", "pk_max = 1.5", "threats[0].pk_max"),
        ("pk_max = 0.9", "pk_max = 0.0", "threats[0].pk_max"),
        ("start_km = [1.0, 1.0]", "start_km = [-1.0, 1.0]", "route.start_km"),
        ("goal_km = [29.0, 29.0]", "goal_km = [29.0, 31.0]", "route.goal_km"),
        ("altitude_m = 500.0", "altitude_m = 500.0\nspeeed_m_s = 3", "route.speeed_m_s"),
        ("lat_deg = 36.0", "lat_deg = 96.0", "origin.lat_deg"),
        ("x_km = 15.0", 'x_km = "15"', "threats[0].x_km"),
    ],
)
def test_bad_field_named_with_exit_code_2(tmp_path, capsys, old, new, field):
    p = write(tmp_path, GOOD.replace(old, new))
    with pytest.raises(ScenarioError) as e:
        load_scenario(p)
    assert e.value.field == field
    assert main(["plan", str(p)]) == 2
    err = capsys.readouterr().err
    assert field in err and "Traceback" not in err


def test_malformed_and_missing_files(tmp_path, capsys):
    assert main(["plan", str(write(tmp_path, "[origin\nlat_deg = 1"))]) == 2
    assert "malformed TOML" in capsys.readouterr().err
    assert main(["plan", str(write(tmp_path, "{", name="s.json"))]) == 2
    assert "malformed JSON" in capsys.readouterr().err
    assert main(["plan", str(tmp_path / "none.toml")]) == 2
    assert "cannot read" in capsys.readouterr().err


def test_unknown_top_level_key():
    with pytest.raises(ScenarioError) as e:
        scenario_from_dict({"origin": {}, "area": {}, "route": {}, "threatz": []})
    assert e.value.field == "threatz"


def test_plan_json_has_the_documented_keys(capsys):
    assert main(["plan", str(MISSIONS / "paper-30km.toml"), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out) >= {"scenario", "method", "paper", "initial", "optimized", "sweeps", "pruned", "timing_s"}
    assert out["scenario"] == "paper-30km" and out["method"] == "vvco" and out["paper"] is False
    for k in ("initial", "optimized"):
        r = out[k]
        assert len(r["segments"]) == len(r["waypoints_km"]) - 1
        assert r["waypoints_km"][0] == [2.0, 2.0] and r["waypoints_km"][-1] == [28.0, 28.0]
    assert out["optimized"]["survivability"] >= out["initial"]["survivability"]
    assert set(out["timing_s"]) == {"roadmap", "optimize", "total"}


def test_plan_table_and_plot(tmp_path, capsys):
    png = tmp_path / "p.png"
    assert main(["plan", str(MISSIONS / "paper-30km.toml"), "--method", "simultaneous", "--plot", str(png)]) == 0
    out = capsys.readouterr().out
    assert "Totals" in out and "S leg" in out and "\n   1  " in out
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_console_script_usage_error_exit_2():
    r = subprocess.run([sys.executable, "-m", "mavplan", "plan"], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "usage" in r.stderr


def test_plan_search_flag_chooses_the_waypoint_step(capsys):
    # on paper-400km the paper's nearest-minimum rule ends in a worse basin than the global scan
    def J(*extra):
        assert main(["plan", str(MISSIONS / "paper-400km.toml"), "--paper", "--json", *extra]) == 0
        return -math.log(json.loads(capsys.readouterr().out)["optimized"]["survivability"])

    assert J() < J("--search", "nearest") - 0.5
    assert main(["plan", str(MISSIONS / "paper-400km.toml"), "--paper", "--search", "nearest"]) == 0
    assert "(nearest search), paper procedure" in capsys.readouterr().out
    with pytest.raises(SystemExit) as e:
        main(["plan", str(MISSIONS / "paper-400km.toml"), "--search", "everywhere"])
    assert e.value.code == 2
    assert "--search" in capsys.readouterr().err


def test_the_cli_builds_its_parser_without_loading_the_planning_kernels():
    # `mavplan upload`, `sitl`, `show` ... start without numba and scipy (0.2 s instead of 0.55)
    code = (
        "import sys; from mavplan.cli import build_parser; build_parser(); "
        "print(sorted(m for m in ('numba', 'scipy') if m in sys.modules))"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "[]"


def test_plan_table_shows_small_survivabilities_so_they_can_be_compared(tmp_path, capsys):
    """A route through a field of sure kills: S far below 0.0001 is printed with 4 significant
    digits (9.000e-37), not as 0.0000."""
    grid = "".join(
        f"[[threats]]\nx_km = {x}\ny_km = {y}\nsigma_km = 4.0\npk_max = 0.95\n"
        for x in range(0, 31, 5)
        for y in range(0, 31, 5)
    )
    p = write(tmp_path, GOOD.split("[[threats]]")[0] + grid)
    assert main(["plan", str(p), "--json"]) == 0
    s = json.loads(capsys.readouterr().out)["optimized"]["survivability"]
    assert 0.0 < s < 1e-4
    assert main(["plan", str(p)]) == 0
    total = next(line for line in capsys.readouterr().out.splitlines() if line.startswith("S "))
    after, before = (float(v) for v in total.split()[1:])
    assert "0.0000" not in total and after == pytest.approx(s, rel=1e-3) and before > 0
