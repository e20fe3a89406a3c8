"""`mavplan plan` for an aircraft with a range: --max-length-km and the scenario's limit, --pareto,
--starts, the JSON report's length and flight time, and the leg-by-leg table whose totals are
its legs' (issue 12)."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import pytest

from mavplan.cli import main

MISSIONS = Path(__file__).resolve().parent.parent / "missions"
P400 = str(MISSIONS / "paper-400km.toml")
DIRECT_400 = math.dist((20.0, 20.0), (380.0, 380.0))  # paper-400km's start and goal, km
SPEED_400 = 100.0  # its route.speed_m_s


def run_json(capsys, *argv):
    assert main(["plan", *argv, "--json"]) == 0
    return json.loads(capsys.readouterr().out)


@pytest.mark.timeout(120)
def test_a_range_limit_is_met_and_reported(capsys):
    free = run_json(capsys, P400)
    assert free["length_limit_km"] is None and free["length_weight"] == 0.0
    limit = 1.1 * DIRECT_400
    assert free["length_km"] > limit  # the free route is over it
    d = run_json(capsys, P400, "--max-length-km", str(limit))
    assert d["length_km"] <= limit and d["length_limit_km"] == pytest.approx(limit)
    assert d["length_weight"] > 0 and d["refined"] > 1  # the plans of the search
    assert d["flight_time_s"] == pytest.approx(d["length_km"] * 1000 / SPEED_400)
    assert 0 < d["optimized"]["survivability"] < free["optimized"]["survivability"]
    # the legs add up to the route
    assert sum(g["length_km"] for g in d["legs"]) == pytest.approx(d["length_km"])
    assert sum(g["time_s"] for g in d["legs"]) == pytest.approx(d["flight_time_s"])
    assert d["legs"][-1]["cumulative_survivability"] == pytest.approx(d["optimized"]["survivability"])
    assert math.prod(g["survivability"] for g in d["legs"]) == pytest.approx(d["optimized"]["survivability"])


def test_a_limit_below_the_straight_line_is_exit_2_naming_both_numbers(capsys):
    assert main(["plan", P400, "--max-length-km", "400"]) == 2
    err = capsys.readouterr().err
    assert "--max-length-km" in err and "400" in err and f"{DIRECT_400:.3f} km" in err
    for argv in (
        ["--max-length-km", "nan"],
        ["--max-length-km", "-5"],
        ["--pareto", "1"],
        ["--starts", "0"],
        ["--hops", "-1"],
    ):
        assert main(["plan", P400, *argv]) == 2
        assert argv[0] in capsys.readouterr().err
    assert main(["plan", P400, "--pareto", "4", "-o", "x.plan"]) == 2
    assert "--pareto" in capsys.readouterr().err


def test_the_table_totals_are_the_sum_and_product_of_its_legs(capsys):
    assert main(["plan", P400]) == 0
    out = capsys.readouterr().out
    legs = [line for line in out.splitlines() if re.match(r"^\s+\d+\s+\(", line)]
    assert len(legs) >= 2
    lengths = [float(line.split(")")[2].split()[0]) for line in legs]
    s_legs = [float(line.split()[-2]) for line in legs]
    total_line = next(line for line in out.splitlines() if line.startswith("length km"))
    planned_km = float(total_line.split()[2])
    assert sum(lengths) == pytest.approx(planned_km, abs=0.01 * len(legs))
    s_total = float(next(line for line in out.splitlines() if line.startswith("S ")).split()[1])
    assert math.prod(s_legs) == pytest.approx(s_total, rel=1e-3 * len(legs))
    assert float(legs[-1].split()[-1]) == pytest.approx(s_total, abs=1e-4)
    h, m, s = (int(v) for v in next(x for x in out.splitlines() if x.startswith("time ")).split()[1].split(":"))
    assert 3600 * h + 60 * m + s == pytest.approx(planned_km * 1000 / SPEED_400, abs=1.0)  # at its 100 m/s


@pytest.mark.timeout(120)
def test_pareto_lists_routes_shorter_and_less_survivable_in_turn(tmp_path, capsys):
    png = tmp_path / "front.png"
    d = run_json(capsys, P400, "--pareto", "6", "--plot", str(png))
    front = d["pareto"]
    assert 2 <= len(front) <= 6
    L = [r["length_km"] for r in front]
    S = [r["optimized"]["survivability"] for r in front]
    assert all(a > b for a, b in zip(L, L[1:])) and all(a >= b for a, b in zip(S, S[1:]))
    assert L[-1] <= 1.02 * DIRECT_400 + 1e-6
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert main(["plan", P400, "--pareto", "4", "--max-length-km", "600"]) == 0
    out = capsys.readouterr().out
    assert "within" in out and "over" in out and "Weight/km" in out


@pytest.mark.timeout(120)
def test_more_starts_are_never_worse_and_are_reported(capsys):
    one = run_json(capsys, P400)
    four = run_json(capsys, P400, "--starts", "4")
    # (and --paper's plan, one more start in each)
    assert four["refined"] == 5 and one["refined"] <= 3 and four["starts"] >= 5
    assert -math.log(four["optimized"]["survivability"]) <= -math.log(one["optimized"]["survivability"]) + 1e-9


def test_hops_are_reported_and_zero_hops_is_never_better(capsys):
    five = run_json(capsys, P400)
    none = run_json(capsys, P400, "--hops", "0")
    assert none["hops"] == 0 and 0 <= five["hops"] <= 5
    assert -math.log(five["optimized"]["survivability"]) <= -math.log(none["optimized"]["survivability"]) + 1e-12
