"""`mavplan batch` on Dask (issue 14): a LocalCluster, and a real `dask scheduler` and
`dask worker` started here on 127.0.0.1 (ended by PID); bad rows and bad scenarios as error
rows; a run killed mid-way resumed; a worker killed mid-run; results equal to planning each job
in this process, row for row."""

from __future__ import annotations

import csv
import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pq = pytest.importorskip("pyarrow.parquet")
pytest.importorskip("distributed")

from mavplan.batch.jobs import Job  # noqa: E402
from mavplan.batch.work import scenario_of  # noqa: E402
from mavplan.cli import main  # noqa: E402
from mavplan.planning.pipeline import plan  # noqa: E402
from mavplan.planning.scenario import load_scenario  # noqa: E402
from mavplan.planning.uncertainty import judge  # noqa: E402

MISSIONS = Path(__file__).resolve().parent.parent / "missions"
BASE = MISSIONS / "paper-400km-uncertain.toml"
BIN = Path(sys.executable).parent


def write_jobs(path: Path, n: int = 12, bad: bool = True) -> Path:
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["job", "start_x_km", "start_y_km", "goal_x_km", "goal_y_km", "max_length_km"])
        for i in range(n):
            w.writerow([f"j{i}", 10 + 7 * i, 20 + 3 * i, 390 - 5 * i, 380 - 2 * i, 560 if i % 4 == 3 else ""])
        if bad:
            w.writerow(["outside", 500, 10, 380, 380, ""])
            w.writerow(["short", 20, 20, 380, 380, 100])
            w.writerow(["cell", "x", 20, 380, 380, ""])
    return path


def rows(path: Path) -> list[dict]:
    return pq.read_table(path).to_pylist()


def same_results(a: list[dict], b: list[dict]) -> None:
    assert [r["job"] for r in a] == [r["job"] for r in b]
    for x, y in zip(a, b):
        for k in ("status", "error", "survivability", "survivability_p5", "survivability_p50", "length_km", "route_km"):
            assert x[k] == y[k], (x["job"], k, x[k], y[k])


@pytest.mark.timeout(120)
def test_a_table_on_a_local_cluster_gives_a_row_per_job_equal_to_planning_here(tmp_path, capsys):
    jobs = write_jobs(tmp_path / "jobs.csv")
    out, out_csv, fig = tmp_path / "r.parquet", tmp_path / "r.csv", tmp_path / "r.png"
    argv = ["batch", str(jobs), "--scenario", str(BASE), "-o", str(out), "-o", str(out_csv), "--workers", "2"]
    assert main([*argv, "--plot", str(fig), "--no-progress", "--chunk-size", "4"]) == 0
    text = capsys.readouterr().out
    assert "jobs 15: 15 run (error 3, ok 12)" in text and fig.read_bytes()[:4] == b"\x89PNG"
    got = rows(out)
    assert [r["index"] for r in got] == list(range(15))
    with open(out_csv, newline="") as f:
        assert [r["job"] for r in csv.DictReader(f)] == [r["job"] for r in got]
    by = {r["job"]: r for r in got}
    assert "route.start_km" in by["outside"]["error"] and by["outside"]["status"] == "error"
    assert "route.max_length_km" in by["short"]["error"] and "509.117 km" in by["short"]["error"]
    assert "start_x_km" in by["cell"]["error"] and "line 16" in by["cell"]["error"]  # the header is line 1
    base = load_scenario(BASE).to_dict()
    for i in (0, 3, 7):  # planned here, in this process: the same numbers
        r = by[f"j{i}"]
        job = Job(i, f"j{i}", row={k: float(v) for k, v in _row(jobs, i).items() if v and k != "job"})
        s = scenario_of(job, base)
        p = plan(s)
        u = judge(s, p.optimized.waypoints_km)
        assert r["survivability"] == p.optimized.survivability and r["length_km"] == p.optimized.length_km
        assert (r["survivability_p5"], r["samples"], r["seed"]) == (u["p5"], 200, 1)
        assert json.loads(r["route_km"]) == p.optimized.waypoints_km.round(6).tolist()
        if i % 4 == 3:
            assert r["length_limit_km"] == 560 and r["length_km"] <= 560
    # the same again with --resume: nothing left to run, every row kept
    assert main([*argv, "--resume", "--no-progress"]) == 0
    again = capsys.readouterr().out
    assert "15: 0 run" in again and "15 kept from an earlier run" in again
    same_results(rows(out), got)


def _row(jobs: Path, i: int) -> dict:
    with open(jobs, newline="") as f:
        return list(csv.DictReader(f))[i]


@pytest.mark.timeout(120)
def test_a_folder_of_scenarios_with_a_broken_one(tmp_path, capsys):
    folder = tmp_path / "jobs"
    folder.mkdir()
    for name in ("paper-30km", "sitl-2km"):
        (folder / f"{name}.toml").write_text((MISSIONS / f"{name}.toml").read_text())
    (folder / "broken.toml").write_text("[origin]\nlat_deg = 'north'\n")
    missions = tmp_path / "m"
    missions.mkdir()
    out = tmp_path / "r.parquet"
    assert (
        main(["batch", str(folder), "-o", str(out), "--workers", "1", "--missions", str(missions), "--no-progress"])
        == 0
    )
    got = {r["job"]: r for r in rows(out)}
    assert got["broken"]["status"] == "error" and "broken.toml" in got["broken"]["error"]
    assert (
        got["paper-30km"]["survivability"] == plan(load_scenario(MISSIONS / "paper-30km.toml")).optimized.survivability
    )
    assert got["paper-30km"]["samples"] is None  # no threat errors, no [uncertainty]: not judged
    assert Path(got["sitl-2km"]["mission_file"]).read_text().startswith("QGC WPL 110")


def test_bad_input_is_exit_2_before_any_work(tmp_path, capsys):
    jobs = write_jobs(tmp_path / "jobs.csv", 2, bad=False)
    out = str(tmp_path / "r.parquet")
    cases = [
        (["batch", str(jobs), "-o", out], "--scenario"),
        (["batch", str(jobs), "--scenario", str(BASE), "-o", str(tmp_path / "r.txt")], "--output"),
        (["batch", str(jobs), "--scenario", str(BASE), "-o", out, "--scheduler", "http://x"], "--scheduler"),
        (["batch", str(tmp_path / "none.csv"), "-o", out], "JOBS"),
        (["batch", str(jobs), "--scenario", str(BASE), "-o", out, "--samples", "0"], "--samples"),
    ]
    bad_cols = tmp_path / "cols.csv"
    bad_cols.write_text("start_x_km,start_y_km,goal_x_km,goal_y_km,colour\n1,1,2,2,red\n")
    cases.append((["batch", str(bad_cols), "--scenario", str(BASE), "-o", out], "'colour'"))
    for argv, named in cases:
        assert main(argv) == 2, argv
        assert named in capsys.readouterr().err, argv
    (tmp_path / "r.parquet.parts").mkdir()  # an unfinished run's parts: not overwritten
    assert main(["batch", str(jobs), "--scenario", str(BASE), "-o", out]) == 2
    assert "--resume" in capsys.readouterr().err


class Cluster:
    """A real `dask scheduler` and `dask worker`s on 127.0.0.1, each in its own process group,
    ended by PID."""

    def __init__(self, tmp: Path, workers: int):
        self.file = tmp / "scheduler.json"
        self.procs = []
        dask = str(BIN / "dask")
        common = ["--no-dashboard"]
        sched = [dask, "scheduler", "--host", "127.0.0.1", "--port", "0", "--scheduler-file", str(self.file)]
        self.procs.append(self._start([*sched, *common], tmp / "scheduler.log"))
        deadline = time.monotonic() + 30
        while not self.file.exists() or not self.file.read_text().strip():
            assert time.monotonic() < deadline, "the scheduler did not start"
            time.sleep(0.1)
        self.address = json.loads(self.file.read_text())["address"]
        self.workers = [
            self._start(
                [
                    dask,
                    "worker",
                    self.address,
                    "--nworkers",
                    "1",
                    "--nthreads",
                    "1",
                    "--host",
                    "127.0.0.1",
                    "--name",
                    f"w{i}",
                    *common,
                ],
                tmp / f"worker{i}.log",
            )  # fmt: skip
            for i in range(workers)
        ]
        self.procs += self.workers
        from distributed import Client

        with Client(self.address, timeout="20s") as c:
            c.wait_for_workers(workers, timeout=40)

    @staticmethod
    def _start(argv, log: Path):
        return subprocess.Popen(argv, stdout=open(log, "w"), stderr=subprocess.STDOUT, start_new_session=True)

    def kill(self, p) -> None:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
        p.wait(timeout=10)

    def close(self) -> None:
        for p in reversed(self.procs):
            self.kill(p)


@pytest.fixture
def cluster(tmp_path):
    made = []

    def make(workers=2):
        made.append(Cluster(tmp_path, workers))
        return made[-1]

    yield make
    for c in made:
        c.close()


@pytest.mark.timeout(180)
def test_the_same_batch_on_a_real_scheduler_and_workers_equals_the_local_run(tmp_path, cluster, capsys):
    jobs = write_jobs(tmp_path / "jobs.csv", 10)
    local, remote = tmp_path / "local.parquet", tmp_path / "remote.parquet"
    common = ["--scenario", str(BASE), "--no-progress", "--chunk-size", "3"]
    assert main(["batch", str(jobs), "-o", str(local), "--workers", "2", *common]) == 0
    c = cluster(2)
    assert main(["batch", str(jobs), "-o", str(remote), "--scheduler", c.address, *common]) == 0
    got = rows(remote)
    same_results(rows(local), got)
    assert len({r["worker"] for r in got if r["worker"]}) == 2  # both workers took jobs


@pytest.mark.timeout(240)
def test_a_run_killed_mid_way_resumes_and_a_killed_worker_loses_no_job(tmp_path, cluster):
    jobs = write_jobs(tmp_path / "jobs.csv", 24, bad=False)
    out = tmp_path / "r.parquet"
    parts = tmp_path / "r.parquet.parts"
    argv = [str(BIN / "mavplan"), "batch", str(jobs), "--scenario", str(BASE), "-o", str(out), "--chunk-size", "2",
            "--no-progress", "--samples", "400"]  # fmt: skip
    c = cluster(2)
    # a worker killed while the batch runs: Dask gives its chunks to the other, no job is lost
    p = subprocess.Popen([*argv, "--scheduler", c.address], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 60
        while len(list(parts.glob("part-*.parquet"))) < 2:
            assert time.monotonic() < deadline and p.poll() is None, p.stderr.read() if p.poll() is not None else ""
            time.sleep(0.02)
        c.kill(c.workers[0])
        assert p.wait(timeout=120) == 0, p.stderr.read()
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()
    got = rows(out)
    assert [r["index"] for r in got] == list(range(24))
    assert {r["status"] for r in got} <= {"ok", "failed"}
    assert main(["batch", str(jobs), "--scenario", str(BASE), "-o", str(out), "--resume", "--no-progress",
                 "--samples", "400", "--scheduler", c.address]) == 0  # fmt: skip
    assert {r["status"] for r in rows(out)} == {"ok"}

    # the driver itself killed (SIGKILL) mid-way: the parts stay, --resume runs only what is left
    out.unlink()
    p = subprocess.Popen([*argv, "--scheduler", c.address], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 60
    while len(list(parts.glob("part-*.parquet"))) < 3:
        assert time.monotonic() < deadline and p.poll() is None
        time.sleep(0.02)
    p.kill()
    p.wait(timeout=10)
    kept = {r["index"]: r for part in sorted(parts.glob("part-*.parquet")) for r in pq.read_table(part).to_pylist()}
    assert 0 < len(kept) < 24 and not out.exists()
    r = subprocess.run([*argv, "--scheduler", c.address, "--resume"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert f"{24 - len(kept)} run" in r.stdout and f"{len(kept)} kept" in r.stdout
    got = rows(out)
    assert [x["index"] for x in got] == list(range(24)) and {x["status"] for x in got} == {"ok"}
    for i, old in kept.items():  # the rows of before the kill, as they were
        assert got[i]["plan_s"] == old["plan_s"] and got[i]["worker"] == old["worker"]
    assert not parts.exists()
    assert math.isfinite(sum(x["survivability"] for x in got))


@pytest.mark.timeout(120)
def test_a_parquet_table_of_jobs_in_degrees_with_overrides(tmp_path, capsys):
    """Jobs as a Parquet table with WGS84 start/goal columns and per-row overrides; a null cell
    is no override."""
    import pyarrow as pa

    from mavplan.geo import enu_km_to_geodetic

    s = load_scenario(BASE)
    rows_in = []
    for i, (a, b) in enumerate((((20, 20), (380, 380)), ((40, 10), (350, 390)), ((15, 60), (390, 300)))):
        (la, oa), (lb, ob) = (enu_km_to_geodetic(*a, s.origin), enu_km_to_geodetic(*b, s.origin))
        rows_in.append({"job": f"p{i}", "start_lat_deg": float(la), "start_lon_deg": float(oa),
                        "goal_lat_deg": float(lb), "goal_lon_deg": float(ob),
                        "speed_m_s": [50.0, None, 200.0][i], "length_weight": [None, 0.01, None][i]})  # fmt: skip
    jobs = tmp_path / "jobs.parquet"
    pq.write_table(pa.Table.from_pylist(rows_in), jobs)
    out = tmp_path / "r.parquet"
    argv = ["batch", str(jobs), "--scenario", str(BASE), "-o", str(out), "--workers", "1", "--no-progress"]
    assert main([*argv, "--samples", "20", "--seed", "3"]) == 0
    got = rows(out)
    assert [r["job"] for r in got] == ["p0", "p1", "p2"] and {r["status"] for r in got} == {"ok"}
    assert got[0]["flight_time_s"] == pytest.approx(got[0]["length_km"] * 1000 / 50.0)
    assert got[1]["flight_time_s"] == pytest.approx(got[1]["length_km"] * 1000 / s.route.speed_m_s)
    assert got[1]["length_weight"] == 0.01 and got[0]["length_weight"] == 0.0
    assert (got[2]["samples"], got[2]["seed"]) == (20, 3)
    start = json.loads(got[0]["route_km"])[0]
    assert start == pytest.approx([20.0, 20.0], abs=1e-6)  # degrees back to the base scenario's km
