"""Batch planning on Dask (issue 14's targets): the batch machinery's per-job overhead against
the plan itself, the speed-up of 2 workers over 1, and a model of larger runs.

    python tools/bench_batch.py                    # 2,000 jobs, 100 samples each (about 4 minutes here)
    python tools/bench_batch.py --jobs 200         # a smoke run
    python tools/bench_batch.py --out docs/benchmarks.md   # writes its section of the file

Jobs: random start/goal pairs (seeded) in missions/paper-400km-uncertain.toml (400 km, 100
threats, every site known to 8 km and pk_max to 0.1), each planned (the default plan) and judged
over 100 sampled threat fields. Measured in one run, each a median of ``--runs``:
- ``loop``: the same jobs planned and judged one after the other in this process (the plan
  itself: :func:`mavplan.batch.work.run_job` without Dask);
- ``batch, 1 worker`` / ``2 workers``: :func:`mavplan.batch.cluster.run_batch` on a LocalCluster
  of that many processes, the rows streamed to Parquet parts and merged, as ``mavplan batch``
  does; the cluster's start-up (a constant per run) is timed apart.
Overhead per job = (batch wall, 1 worker - loop) / jobs, against the loop's time per job.
"""

from __future__ import annotations

import argparse
import csv
import os
import platform
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tools"))

from doc_section import replace_section  # noqa: E402

from mavplan.batch import cluster, results  # noqa: E402
from mavplan.batch.jobs import table_jobs  # noqa: E402
from mavplan.batch.work import BatchConfig, run_chunk, warm  # noqa: E402
from mavplan.planning.scenario import load_scenario  # noqa: E402

BASE = ROOT / "missions" / "paper-400km-uncertain.toml"


def write_jobs(path: Path, n: int, seed: int = 14) -> None:
    rng = np.random.default_rng(seed)
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["job", "start_x_km", "start_y_km", "goal_x_km", "goal_y_km"])
        for i in range(n):
            a, b = rng.uniform(5, 120, 2), rng.uniform(280, 395, 2)
            w.writerow([f"j{i}", *np.round(a, 3), *np.round(b, 3)])


def time_loop(jobs, base, config) -> float:
    t = time.perf_counter()
    run_chunk(jobs, base, config)  # the base's threats parsed once, as a worker does per chunk
    return time.perf_counter() - t


def time_batch(jobs, base, config, workers: int, tmp: Path) -> tuple[float, float, int]:
    """(start-up s, wall s of the run and the merge, chunk size)."""
    t0 = time.perf_counter()
    client, local = cluster.open_client(None, workers)
    client.run(warm)
    t1 = time.perf_counter()
    out = tmp / f"r{workers}.parquet"
    try:
        stats = cluster.run_batch(iter(jobs), len(jobs), base, config, out, client, progress=False)
        results.merge([out])
    finally:
        client.close()
        local.close()
    wall = time.perf_counter() - t1
    out.unlink()
    return t1 - t0, wall, stats.chunk_size


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--jobs", type=int, default=2000)
    ap.add_argument("--samples", type=int, default=100)
    ap.add_argument("--runs", type=int, default=3, help="runs of each (median), default 3")
    ap.add_argument("--out", type=Path, help="write the tables into this markdown file's bench_batch section")
    args = ap.parse_args(argv)
    tmp = Path(tempfile.mkdtemp(prefix="bench_batch."))
    try:
        write_jobs(tmp / "jobs.csv", args.jobs)
        jobs = list(table_jobs(tmp / "jobs.csv"))
        base = load_scenario(BASE).to_dict()
        config = BatchConfig(samples=args.samples, seed=0)
        warm()
        load = os.getloadavg()[0]
        loops, b1, b2 = [], [], []
        for _ in range(args.runs):
            loops.append(time_loop(jobs, base, config))
            b1.append(time_batch(jobs, base, config, 1, tmp))
            b2.append(time_batch(jobs, base, config, 2, tmp))
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    loop = statistics.median(loops)
    w1 = statistics.median(b[1] for b in b1)
    w2 = statistics.median(b[1] for b in b2)
    start = statistics.median(b[0] for b in b1 + b2)
    per_job = loop / args.jobs
    overhead = (w1 - loop) / args.jobs
    speedup = w1 / w2
    n_model, workers_model = 1_000_000, 64
    model_s = start + n_model * (per_job + max(overhead, 0.0)) / workers_model
    rows = [
        "| target | measured | met |",
        "|---|---|---|",
        f"| per-job overhead of the batch machinery <= 10% of the plan itself | {overhead * 1e3:+.2f} ms on "
        f"{per_job * 1e3:.1f} ms ({overhead / per_job * 100:+.1f}%) | {'yes' if overhead <= 0.1 * per_job else 'no'} |",
        f"| 2 workers >= 1.7x one worker | {speedup:.2f}x | {'yes' if speedup >= 1.7 else 'no'} |",
    ]
    detail = [
        "| run | median s | per job ms | runs |",
        "|---|---|---|---|",
        f"| loop in one process (plan + judge) | {loop:.2f} | {per_job * 1e3:.2f} "
        f"| {', '.join(f'{x:.2f}' for x in loops)} |",
        f"| batch, 1 worker (chunks of {b1[0][2]}) | {w1:.2f} | {w1 / args.jobs * 1e3:.2f} "
        f"| {', '.join(f'{b[1]:.2f}' for b in b1)} |",
        f"| batch, 2 workers (chunks of {b2[0][2]}) | {w2:.2f} | {w2 / args.jobs * 1e3:.2f} "
        f"| {', '.join(f'{b[1]:.2f}' for b in b2)} |",
        f"| LocalCluster start-up and kernel load (once per run) | {start:.2f} | - | - |",
    ]
    text = "\n\n".join(
        [
            "### (g) Batch planning on Dask",
            f"Machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, load {load:.1f} at the "
            f"start; Python {platform.python_version()}. `python tools/bench_batch.py --jobs {args.jobs} --samples "
            f"{args.samples} --runs {args.runs}`: {args.jobs} jobs (random start/goal pairs in "
            f"paper-400km-uncertain), each planned and judged over {args.samples} sampled fields; medians of "
            f"{args.runs} runs, all in one run of the tool.",
            "\n".join(rows),
            "\n".join(detail),
            f"A model of larger runs: {n_model:,} such jobs on a {workers_model}-worker cluster of cores like these "
            f"take about start-up + jobs x (per-job time + overhead) / workers = {start:.0f} s + {n_model:,} x "
            f"({per_job * 1e3:.1f} + {max(overhead, 0) * 1e3:.2f}) ms / {workers_model} = {model_s / 60:.0f} min, "
            "assuming: the workers' cores as fast as these and not shared; the scheduler keeps up (chunks of 200 "
            "give 5,000 tasks, far below what one Dask scheduler dispatches per second); the jobs read as a "
            "Parquet table in batches and the results streamed to parts (memory flat in the jobs, an index of "
            "some 100 bytes a job aside); the base scenario scattered once; no worker lost (a lost worker's "
            "chunks are redone, costing their time again).",
        ]
    )
    print(text)
    if args.out:
        replace_section(args.out, "bench_batch", text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
