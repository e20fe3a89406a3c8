"""The paper's start (issue 12: a plan never worse than ``--paper``): ``PlanOptions(paper_start=
True)`` and ``mavplan plan --paper-start`` plan the paper's step 1 route too, on a second core,
and keep it when it ends lower; the result is the same on one core, a failure in it reaches the
caller, and it is off wherever a plan makes no moves."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from mavplan.cli import main
from mavplan.planning import beside as beside_mod
from mavplan.planning.beside import beside
from mavplan.planning.options import DEFAULT_PRUNE_TOL, PlanOptions
from mavplan.planning.pipeline import plan_route
from mavplan.planning.survivability import ThreatField, path_cost

LO, HI, A, B = (0, 0), (400, 400), (10, 10), (390, 390)
P400 = str(Path(__file__).resolve().parent.parent / "missions" / "paper-400km.toml")


def trap_field(seed: int = 654) -> ThreatField:
    """A 400 km / 100-threat field (sigma U[5, 20] km, pk_max 1; seed 654, of the fields the
    paper start's constants were chosen on, none of the benchmarks' held-out seeds) where the
    default plan ends 0.49 above ``--paper``."""
    rng = np.random.default_rng(seed)
    return ThreatField.from_arrays(rng.uniform(0, 400, (100, 2)), rng.uniform(5, 20, 100), np.ones(100))


@pytest.mark.timeout(120)
def test_the_paper_start_finds_the_basin_the_default_misses():
    f = trap_field()
    default = plan_route(f, LO, HI, A, B)
    paper = plan_route(f, LO, HI, A, B, options=PlanOptions(paper=True))
    assert default.optimized.cost > paper.optimized.cost + 0.3  # the default's miss
    r = plan_route(f, LO, HI, A, B, options=PlanOptions(paper_start=True))
    assert r.optimized.cost <= paper.optimized.cost + DEFAULT_PRUNE_TOL
    assert r.optimized.cost < default.optimized.cost - 0.3
    assert r.optimized.cost == pytest.approx(path_cost(r.optimized.waypoints_km, f), rel=1e-9)
    assert r.starts == default.starts + 1 and r.refined == default.refined + 1
    # its initial route is the paper's (the roadmap's shortest), and it is made again exactly
    assert np.array_equal(r.initial.waypoints_km, paper.initial.waypoints_km)
    again = plan_route(f, LO, HI, A, B, options=PlanOptions(paper_start=True))
    assert np.array_equal(again.optimized.waypoints_km, r.optimized.waypoints_km)


_ONE_CORE = """
import json, os, sys
import numpy as np
os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
sys.path.insert(0, sys.argv[1])
from test_paper_start import trap_field, LO, HI, A, B
from mavplan.planning.beside import cores
from mavplan.planning.options import PlanOptions
from mavplan.planning.pipeline import plan_route
assert cores() == 1
r = plan_route(trap_field(), LO, HI, A, B, options=PlanOptions(paper_start=True))
print(json.dumps(r.optimized.waypoints_km.tolist()))
"""


@pytest.mark.timeout(180)
def test_the_paper_start_plans_the_same_route_on_one_core():
    if beside_mod.cores() < 2:
        pytest.skip("this machine has one core: the test compares one core with two")
    two = plan_route(trap_field(), LO, HI, A, B, options=PlanOptions(paper_start=True)).optimized.waypoints_km
    out = subprocess.run(
        [sys.executable, "-c", _ONE_CORE, str(Path(__file__).parent)], capture_output=True, text=True, timeout=150
    )
    assert out.returncode == 0, out.stderr
    assert np.array_equal(np.array(json.loads(out.stdout)), two)


def test_beside_gives_the_value_or_raises_the_error(monkeypatch):
    def fail():
        raise ValueError("no route")

    for n_cores in (1, 2):
        monkeypatch.setattr(beside_mod, "cores", lambda n=n_cores: n)
        assert beside(sum, [1, 2, 3]).result() == 6
        assert beside(divmod, 7, 2).result() == (3, 1)
        with pytest.raises(ValueError, match="no route"):
            beside(fail).result()


def test_the_paper_start_is_off_where_a_plan_makes_no_moves():
    for opts in (
        PlanOptions(paper_start=True, paper=True),
        PlanOptions(paper_start=True, prune=False),
        PlanOptions(paper_start=True, method="simultaneous"),
        PlanOptions(paper_start=True, rescan=False),
        PlanOptions(paper_start=True, edge_cost="length"),  # (its Dijkstra route is the paper's)
    ):
        assert opts.resolved().paper_start is False, opts
    assert PlanOptions().resolved().paper_start is False  # off by default
    assert PlanOptions(paper_start=True).resolved().paper_start is True


@pytest.mark.timeout(120)
def test_plan_paper_start_on_the_command_line(capsys):
    assert main(["plan", P400, "--json"]) == 0
    default = json.loads(capsys.readouterr().out)
    assert main(["plan", P400, "--paper-start", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["starts"] == default["starts"] + 1
    assert d["optimized"]["survivability"] >= default["optimized"]["survivability"]
