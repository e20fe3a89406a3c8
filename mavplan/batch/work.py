"""What a worker does with a chunk of jobs: build each job's scenario, plan it, judge it over the
sampled threat fields, and return one result row per job, an error row when the job itself is
bad (its message names the field). Runs in the Dask worker processes (and in tests in-process);
pure but for the optional mission file it writes.

A row's columns (:data:`SCHEMA` gives the types): ``index``, ``job``, ``status`` (``ok``,
``error``: the job's own fault, kept on ``--resume``; ``failed``: the machinery's, redone on
``--resume``), ``error``, ``survivability`` (nominal), ``ln_survivability``,
``survivability_mean``, ``survivability_p5``, ``survivability_p50``, ``survivability_p95``
(over the samples; null with none), ``samples``, ``seed``, ``length_km``, ``flight_time_s``,
``length_limit_km``, ``length_weight``, ``starts``, ``waypoints``, ``route_km`` (JSON
[[x, y], ...] in the scenario's ENU km), ``plan_s`` (plan and judge, in the worker), ``worker``
(host:pid), ``mission_file``.
"""

from __future__ import annotations

import json
import math
import os
import socket
import time
from dataclasses import dataclass
from pathlib import Path

from ..errors import MavplanError
from .jobs import OPTION_OVERRIDES, POSITION_DEG, ROUTE_OVERRIDES, Job

SCHEMA = (
    ("index", "int64"),
    ("job", "string"),
    ("status", "string"),
    ("error", "string"),
    ("survivability", "float64"),
    ("ln_survivability", "float64"),
    ("survivability_mean", "float64"),
    ("survivability_p5", "float64"),
    ("survivability_p50", "float64"),
    ("survivability_p95", "float64"),
    ("samples", "int64"),
    ("seed", "int64"),
    ("length_km", "float64"),
    ("flight_time_s", "float64"),
    ("length_limit_km", "float64"),
    ("length_weight", "float64"),
    ("starts", "int64"),
    ("waypoints", "int64"),
    ("route_km", "string"),
    ("plan_s", "float64"),
    ("worker", "string"),
    ("mission_file", "string"),
)
COLUMNS = tuple(name for name, _ in SCHEMA)


@dataclass(frozen=True)
class BatchConfig:
    """How every job is planned and judged: ``samples``/``seed`` (None: the scenario's
    ``[uncertainty]``, else 100 and 0 when its threats carry errors, else no judging);
    ``robust`` (plan in the expected-Pk field); ``length_weight`` (1/km); ``missions_dir``
    (write each ok job's mission there as ``<job>.waypoints``)."""

    samples: int | None = None
    seed: int | None = None
    robust: bool = False
    length_weight: float = 0.0
    missions_dir: str | None = None


_warm = False


def warm() -> str:
    """Load the compiled kernels once per worker process (numba's on-disk cache, not a compile
    per task); returns host:pid."""
    global _warm
    if not _warm:
        from ..planning.pipeline import warm_up

        warm_up()
        _warm = True
    return f"{socket.gethostname()}:{os.getpid()}"


def empty_row(job: Job, status: str, error: str | None) -> dict:
    row = dict.fromkeys(COLUMNS)
    row.update(index=job.index, job=job.name, status=status, error=error)
    return row


def scenario_of(job: Job, base: dict | None, base_threats=None):
    """The job's scenario: its file, or the base scenario with the row's start, goal and
    route overrides (ScenarioError / InputError naming the field on a bad value).
    ``base_threats``: the base scenario's threats, parsed once per chunk (the route is checked
    per job, the threats once)."""
    from ..planning.scenario import load_scenario, scenario_from_dict

    if job.path is not None:
        return load_scenario(job.path)
    d = {k: v for k, v in base.items() if k != "threats"}
    route = dict(d["route"])
    r = job.row
    if all(k in r for k in POSITION_DEG):
        from ..geo import geodetic_to_enu_km
        from ..planning.scenario import Origin

        o = d["origin"]
        origin = Origin(o["lat_deg"], o["lon_deg"], o.get("alt_m", 0.0))
        for end in ("start", "goal"):
            e, n = geodetic_to_enu_km(r[f"{end}_lat_deg"], r[f"{end}_lon_deg"], origin)
            route[f"{end}_km"] = [float(e), float(n)]
    else:
        route["start_km"] = [r.get("start_x_km"), r.get("start_y_km")]
        route["goal_km"] = [r.get("goal_x_km"), r.get("goal_y_km")]
    for key in ROUTE_OVERRIDES:
        if key in r:
            route[key] = r[key]
    d["route"] = route
    s = scenario_from_dict(d, name=job.name)
    if base_threats is None:
        base_threats = scenario_from_dict(base).threats
    return s.with_threats(base_threats)


def run_job(job: Job, base: dict | None, config: BatchConfig, base_threats=None) -> dict:
    """One job's result row; an error row (status ``error``) for a bad job."""
    if job.error:
        return empty_row(job, "error", job.error)
    worker = warm()
    t0 = time.perf_counter()
    try:
        row = _plan_and_judge(scenario_of(job, base, base_threats), job, config)
    except MavplanError as e:
        return empty_row(job, "error", f"{Path(job.path).name}: {e}" if job.path else str(e))
    except Exception as e:  # not the job's fault as far as we know: failed, redone on --resume
        return empty_row(job, "failed", f"{type(e).__name__}: {e}")
    row.update(plan_s=time.perf_counter() - t0, worker=worker)
    return row


def _plan_and_judge(s, job: Job, config: BatchConfig) -> dict:
    from ..planning.options import PlanOptions
    from ..planning.pipeline import plan
    from ..planning.report import flight_time_s
    from ..planning.uncertainty import has_uncertainty, judge, plan_robust, threat_arrays

    w = float(job.row.get(OPTION_OVERRIDES[0], config.length_weight))
    options = PlanOptions(length_weight=w)
    errors = has_uncertainty(*threat_arrays(s)[3:])
    if config.robust and errors:
        r, _ = plan_robust(s, options)
    else:
        r = plan(s, options)
    route = r.optimized.waypoints_km
    S = r.optimized.survivability
    row = empty_row(job, "ok", None)
    row.update(
        survivability=S,
        ln_survivability=math.log(S) if S > 0 else -math.inf,
        length_km=r.optimized.length_km,
        flight_time_s=flight_time_s(r.optimized.length_km, s.route.speed_m_s),
        length_limit_km=r.length_limit_km,
        length_weight=r.length_weight,
        starts=r.starts,
        waypoints=len(route),
        route_km=json.dumps(route.round(6).tolist()),
    )
    if config.samples is not None or s.uncertainty is not None or errors:
        u = judge(s, route, config.samples, config.seed)
        row.update(
            survivability_mean=u["mean"],
            survivability_p5=u["p5"],
            survivability_p50=u["p50"],
            survivability_p95=u["p95"],
            samples=u["samples"],
            seed=u["seed"],
        )
    if config.missions_dir:
        from ..missionfiles import export_route

        path = Path(config.missions_dir) / f"{job.name}.waypoints"
        export_route(path, s, route)
        row["mission_file"] = str(path)
    return row


def run_chunk(jobs: list[Job], base: dict | None, config: BatchConfig) -> list[dict]:
    """The rows of a chunk of jobs, in order (the base scenario's threats parsed once)."""
    threats = None
    if base is not None:
        from ..planning.scenario import scenario_from_dict

        threats = scenario_from_dict(base).threats
    return [run_job(j, base, config, threats) for j in jobs]
