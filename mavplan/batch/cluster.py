"""Running the jobs on Dask: ``dask.distributed``'s LocalCluster on this machine by default
(worker processes, one thread each, one per core, on 127.0.0.1, no dashboard), or an existing
cluster's scheduler (``tcp://HOST:8786``). The base scenario is scattered to every worker once;
jobs go in chunks of contiguous jobs (one Dask task each, so that the per-task overhead stays
small against a plan of some 10 ms); at most a few chunks per worker are in flight, each
written as a part the moment it is done (:mod:`mavplan.batch.results`). A chunk whose task
fails (its worker lost more often than Dask's retries allow) gives ``failed`` rows, redone on
``--resume``; every job ends with a row.
"""

from __future__ import annotations

import logging
import os
import sys
import time
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field

from ..errors import InputError
from .jobs import Job
from .results import parts_dir, write_part
from .work import BatchConfig, empty_row, run_chunk, warm

#: Chunks in flight per worker: enough to keep each busy while a result is written.
IN_FLIGHT_PER_WORKER = 3


def check_scheduler(address: str) -> str:
    """``tcp://HOST:PORT`` (InputError naming ``--scheduler`` otherwise)."""
    host, _, port = address.removeprefix("tcp://").rpartition(":")
    if not address.startswith("tcp://") or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise InputError("--scheduler", address, "must be tcp://HOST:PORT, a Dask scheduler's address")
    return address


def open_client(scheduler: str | None = None, workers: int | None = None):
    """(client, cluster or None): a client of ``scheduler``, or of a new LocalCluster of
    ``workers`` processes (default: one per core)."""
    from dask.distributed import Client, LocalCluster

    if scheduler:
        try:
            return Client(check_scheduler(scheduler), timeout="15s"), None
        except OSError as e:
            from ..errors import MavplanError

            raise MavplanError(f"no Dask scheduler at {scheduler}: {e}") from None
    import dask

    n = workers or os.cpu_count() or 1
    # no dashboard, so the workers' statistical profiler (a thread sampling the running task's
    # stack every 10 ms) is seen by no one: off, its share of each plan with it
    with dask.config.set({"distributed.worker.profile.enabled": False}):
        cluster = LocalCluster(
            n_workers=n,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            dashboard_address=None,
            silence_logs=logging.ERROR,
        )
    return Client(cluster), cluster


def chunks(jobs: Iterable[Job], size: int) -> Iterator[list[Job]]:
    """Contiguous runs of jobs (consecutive indices), at most ``size`` each."""
    chunk: list[Job] = []
    for j in jobs:
        if chunk and (len(chunk) >= size or j.index != chunk[-1].index + 1):
            yield chunk
            chunk = []
        chunk.append(j)
    if chunk:
        yield chunk


def auto_chunk_size(n_jobs: int, n_workers: int) -> int:
    """About four chunks per worker, 1 to 200 jobs each."""
    return max(1, min(200, n_jobs // max(1, 4 * n_workers)))


@dataclass
class BatchStats:
    """What a run did: rows by status, the ok jobs' S and lengths, their own time (s), wall (s)."""

    status: dict = field(default_factory=dict)
    survivability: list = field(default_factory=list)
    length_km: list = field(default_factory=list)
    job_s: float = 0.0
    wall_s: float = 0.0
    workers: int = 0
    chunk_size: int = 0

    def add(self, rows: list[dict]) -> None:
        for r in rows:
            self.status[r["status"]] = self.status.get(r["status"], 0) + 1
            if r["status"] == "ok":
                self.survivability.append(r["survivability"])
                self.length_km.append(r["length_km"])
                self.job_s += r["plan_s"] or 0.0


def run_batch(
    jobs: Iterable[Job],
    n_jobs: int,
    base: dict | None,
    config: BatchConfig,
    out,
    client,
    *,
    chunk_size: int | None = None,
    progress: bool = True,
) -> BatchStats:
    """Run ``jobs`` (``n_jobs`` of them) on ``client``'s workers, each chunk's rows written as a
    part beside ``out`` as it comes. Returns the run's :class:`BatchStats`."""
    from dask.distributed import as_completed
    from tqdm import tqdm

    t0 = time.perf_counter()
    n_workers = max(1, len(client.scheduler_info()["workers"]))
    stats = BatchStats(workers=n_workers, chunk_size=chunk_size or auto_chunk_size(n_jobs, n_workers))
    client.run(warm)  # each worker loads the compiled kernels once, before its first task
    base_f = client.scatter(base, broadcast=True) if base is not None else None
    parts = parts_dir(out)
    pending = {}
    done_q = as_completed()
    bar = tqdm(total=n_jobs, unit="job", file=sys.stderr, disable=not progress, smoothing=0.1)

    def collect(fut) -> None:
        chunk = pending.pop(fut)
        try:
            rows = fut.result()
        except Exception as e:  # the task itself failed (a worker lost too often): rows, not a lost job
            rows = [empty_row(j, "failed", f"{type(e).__name__}: {e}") for j in chunk]
        write_part(parts, rows)
        stats.add(rows)
        bar.update(len(rows))
        fut.release()

    try:
        for chunk in chunks(jobs, stats.chunk_size):
            fut = client.submit(run_chunk, chunk, base_f, config, pure=False)
            pending[fut] = chunk
            done_q.add(fut)
            while len(pending) >= IN_FLIGHT_PER_WORKER * n_workers:
                collect(next(done_q))
        for fut in done_q:
            collect(fut)
    finally:
        bar.close()
        for fut in pending:
            fut.cancel()
    stats.wall_s = time.perf_counter() - t0
    return stats
