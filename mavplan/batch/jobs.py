"""The jobs of ``mavplan batch JOBS``: a folder of scenario files (one job each), or a table
(``.csv`` or ``.parquet``) of start/goal pairs with optional per-row overrides, against one
base scenario (``--scenario``: its area, threats, origin and route defaults).

A table's columns (units in the names): ``start_x_km``, ``start_y_km``, ``goal_x_km``,
``goal_y_km`` (ENU km of the base scenario), or ``start_lat_deg``, ``start_lon_deg``,
``goal_lat_deg``, ``goal_lon_deg`` (WGS84); optional ``job`` (the row's name; default
``row-<n>``, n from 1), and overrides of the route: ``max_length_km``, ``endurance_s``,
``speed_m_s``, ``altitude_m``, ``length_weight`` (a plan option). An unknown column is an input
error naming it; an empty cell is no override.

Jobs are read lazily, a chunk at a time, so that a table of a million rows is never held whole:
each :class:`Job` carries only its overrides (a table row) or its file's path (a folder).
"""

from __future__ import annotations

import csv
import math
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import InputError

POSITION_KM = ("start_x_km", "start_y_km", "goal_x_km", "goal_y_km")
POSITION_DEG = ("start_lat_deg", "start_lon_deg", "goal_lat_deg", "goal_lon_deg")
ROUTE_OVERRIDES = ("max_length_km", "endurance_s", "speed_m_s", "altitude_m")
OPTION_OVERRIDES = ("length_weight",)
COLUMNS = ("job", *POSITION_KM, *POSITION_DEG, *ROUTE_OVERRIDES, *OPTION_OVERRIDES)
SCENARIO_SUFFIXES = (".toml", ".json")
TABLE_SUFFIXES = (".csv", ".parquet")


@dataclass(frozen=True)
class Job:
    """One job: its ``index`` (0-based, input order), its name, and either ``path`` (a scenario
    file) or ``row`` (the table's non-empty cells, numbers as floats); ``error``: what is wrong
    with it already (a cell that is not a number)."""

    index: int
    name: str
    path: str | None = None
    row: dict = field(default_factory=dict)
    error: str | None = None


def kind_of(jobs_path: str | Path) -> str:
    """``"folder"`` or ``"table"``; InputError naming JOBS for anything else."""
    p = Path(jobs_path)
    if p.is_dir():
        return "folder"
    if p.suffix.lower() in TABLE_SUFFIXES and p.is_file():
        return "table"
    if not p.exists():
        raise InputError("JOBS", str(p), "does not exist")
    raise InputError("JOBS", str(p), "must be a folder of scenarios or a table (.csv, .parquet)")


def folder_jobs(folder: str | Path) -> Iterator[Job]:
    """A job per scenario file (``*.toml``, ``*.json``) of ``folder``, by file name."""
    files = sorted(p for p in Path(folder).iterdir() if p.suffix.lower() in SCENARIO_SUFFIXES and p.is_file())
    for i, p in enumerate(files):
        yield Job(i, p.stem, path=str(p))


def _cells(raw: dict, line: str) -> tuple[dict, str | None]:
    out, error = {}, None
    for key, v in raw.items():
        if v is None or (isinstance(v, str) and not v.strip()) or (isinstance(v, float) and math.isnan(v)):
            continue
        if key == "job":
            out[key] = str(v).strip()
            continue
        try:
            out[key] = float(v)
        except (TypeError, ValueError):
            error = error or f"{line}: {key}: must be a number (got {v!r})"
    return out, error


def check_columns(names, where: str) -> None:
    """Every column known, and one full set of start/goal positions (InputError naming them)."""
    unknown = [c for c in names if c not in COLUMNS]
    if unknown:
        raise InputError(f"{where}: column {unknown[0]!r}", None, f"is not one of {', '.join(COLUMNS)}")
    if not (set(POSITION_KM) <= set(names) or set(POSITION_DEG) <= set(names)):
        raise InputError(where, None, f"needs the columns {', '.join(POSITION_KM)} (or {', '.join(POSITION_DEG)})")


def table_jobs(path: str | Path) -> Iterator[Job]:
    """A job per row of a ``.csv`` (header row first) or ``.parquet`` table, read in batches."""
    p = Path(path)
    if p.suffix.lower() == ".csv":
        with open(p, newline="") as f:
            reader = csv.DictReader(f)
            check_columns(reader.fieldnames or [], str(p))
            for i, raw in enumerate(reader):
                yield _job(i, raw, f"{p.name} line {i + 2}")
        return
    import pyarrow.parquet as pq

    try:
        pf = pq.ParquetFile(p)
    except Exception as e:  # pyarrow's errors are of several types; all mean: not a table we can read
        raise InputError("JOBS", str(p), f"is not a readable Parquet file ({e})") from None
    check_columns(pf.schema_arrow.names, str(p))
    i = 0
    for batch in pf.iter_batches(batch_size=10_000):
        for raw in batch.to_pylist():
            yield _job(i, raw, f"{p.name} row {i + 1}")
            i += 1


def _job(i: int, raw: dict, line: str) -> Job:
    row, error = _cells(raw, line)
    return Job(i, row.pop("job", None) or f"row-{i + 1}", row=row, error=error)


def iter_jobs(jobs_path: str | Path) -> Iterator[Job]:
    """The jobs of ``jobs_path`` in input order (:func:`folder_jobs` or :func:`table_jobs`)."""
    return folder_jobs(jobs_path) if kind_of(jobs_path) == "folder" else table_jobs(jobs_path)


def count_jobs(jobs_path: str | Path) -> int:
    """How many jobs there are, without holding them (a Parquet file's metadata; a scan else)."""
    p = Path(jobs_path)
    if kind_of(p) == "table" and p.suffix.lower() == ".parquet":
        import pyarrow.parquet as pq

        return int(pq.ParquetFile(p).metadata.num_rows)
    return sum(1 for _ in iter_jobs(p))
