"""The paper's start (issue 12: a plan never worse than ``--paper``): every plan with moves
makes ``--paper``'s own plan too (``PlanOptions(paper_start=False)`` and ``mavplan plan
--no-paper-start`` leave it out), in the helper process when one runs, and keeps it when it
ends lower, so that its J is never above ``--paper``'s; the result is the same in the helper,
at once, and on one core; the helper gives values and errors as a call made at once does, drops
answers left uncollected, is not used once it has died, and ends with its caller."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mavplan.cli import main
from mavplan.planning.beside import Helper, beside
from mavplan.planning.options import PlanOptions
from mavplan.planning.pipeline import plan_route
from mavplan.planning.survivability import ThreatField, path_cost

LO, HI, A, B = (0, 0), (400, 400), (10, 10), (390, 390)
P400 = str(Path(__file__).resolve().parent.parent / "missions" / "paper-400km.toml")
NO_PAPER_START = PlanOptions(paper_start=False)


def trap_field(seed: int = 654) -> ThreatField:
    """A 400 km / 100-threat field (sigma U[5, 20] km, pk_max 1; seed 654, of the fields the
    paper start's constants were chosen on, none of the benchmarks' held-out seeds) where the
    plan without the paper start ends 0.49 above ``--paper``."""
    rng = np.random.default_rng(seed)
    return ThreatField.from_arrays(rng.uniform(0, 400, (100, 2)), rng.uniform(5, 20, 100), np.ones(100))


def gone(pid: int) -> bool:
    """Whether process ``pid`` has ended (or is a zombie nobody has reaped yet)."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] == "Z"
    except FileNotFoundError:
        return True


@pytest.fixture
def helper():
    h = Helper()
    assert h.start(60.0), "the helper did not come up in 60 s"
    yield h
    pid = h.pid
    h.stop()
    if pid is not None and not gone(pid):
        os.kill(pid, signal.SIGKILL)


@pytest.mark.timeout(120)
def test_the_paper_start_finds_the_basin_the_plan_without_it_misses():
    f = trap_field()
    without = plan_route(f, LO, HI, A, B, options=NO_PAPER_START)
    paper = plan_route(f, LO, HI, A, B, options=PlanOptions(paper=True))
    assert without.optimized.cost > paper.optimized.cost + 0.3  # the miss
    r = plan_route(f, LO, HI, A, B)  # (the default)
    assert r.optimized.cost <= paper.optimized.cost  # never worse, not even by the pruning tolerance
    assert r.optimized.cost < without.optimized.cost - 0.3
    assert r.optimized.cost == pytest.approx(path_cost(r.optimized.waypoints_km, f), rel=1e-9)
    assert r.starts == without.starts + 1 and r.refined == without.refined + 1
    # its initial route is the paper's (the roadmap's shortest), and it is made again exactly
    assert np.array_equal(r.initial.waypoints_km, paper.initial.waypoints_km)
    again = plan_route(f, LO, HI, A, B)
    assert np.array_equal(again.optimized.waypoints_km, r.optimized.waypoints_km)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    seed=st.integers(0, 2**32 - 1),
    m=st.integers(3, 40),
    worst=st.booleans(),
    lam=st.sampled_from([0.0, 0.004]),
    search=st.sampled_from(["global", "nearest"]),
)
def test_the_default_is_never_worse_than_paper(seed, m, worst, lam, search):
    rng = np.random.default_rng(seed)
    f = ThreatField.from_arrays(rng.uniform(0, 200, (m, 2)), rng.uniform(3, 15, m), rng.uniform(0.3, 1.0, m))
    a, b = rng.uniform(0, 200, 2), rng.uniform(0, 200, 2)
    kw = dict(length_weight=lam, search=search)
    paper = plan_route(f, LO, (200, 200), a, b, worst=worst, options=PlanOptions(paper=True, **kw))
    r = plan_route(f, LO, (200, 200), a, b, worst=worst, options=PlanOptions(**kw))
    assert r.optimized.cost <= paper.optimized.cost


_PLAN = """
import json, os, sys
sys.path.insert(0, sys.argv[1])
from test_paper_start import trap_field, LO, HI, A, B
from mavplan.planning.beside import beside, cores, helper_pid
from mavplan.planning.pipeline import plan_route, warm_up
if sys.argv[2] == "one core":
    os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    assert cores() == 1
    assert warm_up(helper=True) is False and helper_pid() is None  # (no helper on one core)
else:
    assert warm_up(helper=True, wait_s=60.0) is True
    assert beside(os.getpid).result() == helper_pid() != os.getpid()  # (calls go to the helper)
r = plan_route(trap_field(), LO, HI, A, B)
print(json.dumps(r.optimized.waypoints_km.tolist()))
"""


@pytest.mark.timeout(200)
def test_the_paper_start_plans_the_same_route_in_the_helper_at_once_and_on_one_core():
    at_once = plan_route(trap_field(), LO, HI, A, B).optimized.waypoints_km
    modes = ["helper"] + (["one core"] if len(os.sched_getaffinity(0)) > 1 else [])
    for mode in modes:
        out = subprocess.run(
            [sys.executable, "-c", _PLAN, str(Path(__file__).parent), mode], capture_output=True, text=True, timeout=90
        )
        assert out.returncode == 0, (mode, out.stderr)
        assert np.array_equal(np.array(json.loads(out.stdout)), at_once), mode


@pytest.mark.timeout(120)
def test_the_helper_gives_the_value_or_raises_the_error(helper):
    assert helper.pid is not None and helper.pid != os.getpid()
    assert helper.submit(os.getpid, (), {}).result() == helper.pid
    assert helper.submit(divmod, (7, 2), {}).result() == (3, 1)
    with pytest.raises(ValueError, match="invalid literal"):
        helper.submit(int, ("x",), {}).result()
    # ... as a call made at once does
    assert beside(divmod, 7, 2).result() == (3, 1)
    with pytest.raises(ValueError, match="invalid literal"):
        beside(int, "x").result()


@pytest.mark.timeout(120)
def test_an_answer_left_uncollected_is_dropped_and_a_busy_helper_leaves_the_call_to_be_made_at_once(helper):
    left = helper.submit(abs, (-1,), {})
    deadline = time.monotonic() + 30.0
    while not helper._conn.poll(0.05):  # (its answer has come)
        assert time.monotonic() < deadline
    nxt = helper.submit(abs, (-2,), {})
    assert nxt is not None and nxt.result() == 2  # not the answer left before it
    assert left.result() == 1  # made at once
    slow = helper.submit(time.sleep, (1.0,), {})
    assert slow is not None
    assert helper.submit(abs, (-3,), {}) is None  # busy: the caller makes it at once
    assert slow.result() is None
    assert helper.submit(abs, (-4,), {}).result() == 4


@pytest.mark.timeout(120)
def test_a_helper_that_dies_is_not_used_again(helper):
    pid = helper.pid
    call = helper.submit(time.sleep, (3.0,), {})
    os.kill(pid, signal.SIGKILL)
    t = time.monotonic()
    assert call.result() is None
    assert time.monotonic() - t >= 2.9  # (the sleep was made here, at once)
    assert helper.pid is None and gone(pid)
    assert helper.submit(abs, (-5,), {}) is None and helper.start(1.0) is False


_CALLER = """
import os, signal, sys, time
from mavplan.planning.beside import helper_pid, start_helper
assert start_helper(60.0)
print(helper_pid(), flush=True)
sys.stdin.readline()
os.kill(os.getpid(), signal.SIGKILL if sys.argv[1] == "killed" else signal.SIGTERM)
"""


@pytest.mark.timeout(120)
@pytest.mark.parametrize("how", ["killed", "terminated"])
def test_the_helper_ends_with_its_caller(how):
    caller = subprocess.Popen(
        [sys.executable, "-c", _CALLER, how], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True
    )
    pid = None
    try:
        pid = int(caller.stdout.readline())
        os.kill(pid, signal.SIGINT)  # Ctrl-C reaches the whole process group: the helper leaves it to its caller
        time.sleep(0.3)
        assert not gone(pid)
        caller.stdin.write("\n")
        caller.stdin.flush()
        caller.wait(30)
        deadline = time.monotonic() + 10.0
        while not gone(pid):
            assert time.monotonic() < deadline, "the helper outlived its caller by 10 s"
            time.sleep(0.05)
    finally:
        if caller.poll() is None:
            caller.kill()
            caller.wait(10)
        if pid is not None and not gone(pid):
            os.kill(pid, signal.SIGKILL)


def test_the_paper_start_is_on_by_default_and_off_where_a_plan_makes_no_moves():
    for opts in (
        PlanOptions(paper=True),
        PlanOptions(prune=False),
        PlanOptions(method="simultaneous"),
        PlanOptions(rescan=False),
        PlanOptions(edge_cost="length"),  # (its Dijkstra route is the paper's)
        PlanOptions(max_length_km=500.0),  # (a range limit's search makes its own plans)
        NO_PAPER_START,
    ):
        assert opts.resolved().paper_start is False, opts
    assert PlanOptions().resolved().paper_start is True


@pytest.mark.timeout(120)
def test_plan_no_paper_start_on_the_command_line(capsys):
    assert main(["plan", P400, "--json"]) == 0
    default = json.loads(capsys.readouterr().out)
    assert main(["plan", P400, "--no-paper-start", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert default["starts"] == d["starts"] + 1
    assert default["optimized"]["survivability"] >= d["optimized"]["survivability"]
    assert main(["plan", P400, "--paper-start", "--json"]) == 0  # (the default, said)
    assert json.loads(capsys.readouterr().out)["optimized"] == default["optimized"]
