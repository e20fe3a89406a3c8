"""Where a batch's rows go, streamed so that memory stays flat in the number of jobs: each
finished chunk is written at once, atomically, as one Parquet part in ``OUT.parts/``
(``part-<first index>.parquet``); at the end the parts are merged in input order into each
output (``.parquet``: pyarrow, one row group per part; ``.csv``: a header and a line per row),
each written atomically. The parts stay until every output is written, so a run killed at any
point loses at most the chunks in flight, and ``--resume`` reads the parts (and a finished
output) to skip the jobs that have a row already: ``ok`` and ``error`` rows are kept, ``failed``
rows (the machinery's fault: a worker lost) are done again.
"""

from __future__ import annotations

import csv
import io
import os
import shutil
import tempfile
from pathlib import Path

from .work import SCHEMA


def arrow_schema():
    import pyarrow as pa

    return pa.schema([(name, getattr(pa, "large_string" if t == "string" else t)()) for name, t in SCHEMA])


def parts_dir(out: str | Path) -> Path:
    """The folder of parts beside the first output: ``OUT.parts``."""
    p = Path(out)
    return p.with_name(p.name + ".parts")


def _tmp(path: Path) -> tuple[int, str]:
    return tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")


def write_part(parts: Path, rows: list[dict]) -> Path:
    """One chunk's rows as a Parquet part (atomic: a temporary file, then a rename)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    parts.mkdir(parents=True, exist_ok=True)
    path = parts / f"part-{min(r['index'] for r in rows):012d}.parquet"
    fd, tmp = _tmp(path)
    os.close(fd)
    try:
        pq.write_table(pa.Table.from_pylist(rows, schema=arrow_schema()), tmp)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def _tables(paths):
    import pyarrow.parquet as pq

    for p in paths:
        yield pq.read_table(p, schema=arrow_schema())


def done_rows(out: str | Path) -> dict[int, str]:
    """{index: status} of the rows a previous run left (its parts, else its finished Parquet
    output), ``failed`` rows left out (they are redone)."""
    parts = sorted(parts_dir(out).glob("part-*.parquet"))
    sources = parts or ([Path(out)] if Path(out).suffix.lower() == ".parquet" and Path(out).exists() else [])
    done: dict[int, str] = {}
    for t in _tables(sources):
        for i, s in zip(t.column("index").to_pylist(), t.column("status").to_pylist()):
            if s != "failed":
                done[int(i)] = s
    return done


def adopt_output(out: str | Path) -> None:
    """Before a resumed run with no parts left: the finished Parquet output becomes a part, so
    that the merge at the end holds its rows too."""
    parts, p = parts_dir(out), Path(out)
    if not any(parts.glob("part-*.parquet")) and p.suffix.lower() == ".parquet" and p.exists():
        import pyarrow.parquet as pq

        t = pq.read_table(p, schema=arrow_schema())
        keep = [r for r in t.to_pylist() if r["status"] != "failed"]
        if keep:
            write_part(parts, keep)


def merge(outs: list[Path]) -> int:
    """Merge the parts of ``outs[0]`` into every output, in input order (parts cover disjoint
    ranges of jobs, named by their first), one row per job (a job redone after a ``failed`` row
    keeps its new row); then remove the parts. Returns the number of rows. Memory: one part at a
    time, and an index of the rows (some 100 bytes a job)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    parts = sorted(parts_dir(outs[0]).glob("part-*.parquet"))
    best: dict[int, tuple[bool, int]] = {}  # index -> (not failed, part number): the row kept
    for k, p in enumerate(parts):
        t = pq.read_table(p, columns=["index", "status"])
        for i, s in zip(t.column("index").to_pylist(), t.column("status").to_pylist()):
            cand = (s != "failed", k)
            if i not in best or cand > best[i]:
                best[i] = cand
    tmps = []
    for out in outs:
        fd, tmp = _tmp(out)
        os.close(fd)
        tmps.append(tmp)
    n = 0
    sinks = []
    try:
        for out, tmp in zip(outs, tmps):
            if out.suffix.lower() == ".parquet":
                sinks.append(pq.ParquetWriter(tmp, arrow_schema()))
            else:
                f = open(tmp, "w", newline="")
                csv.writer(f).writerow([name for name, _ in SCHEMA])
                sinks.append(f)
        for k, p in enumerate(parts):
            rows = [r for r in pq.read_table(p, schema=arrow_schema()).to_pylist() if best[r["index"]][1] == k]
            rows.sort(key=lambda r: r["index"])
            n += len(rows)
            table = pa.Table.from_pylist(rows, schema=arrow_schema())
            for s in sinks:
                if isinstance(s, pq.ParquetWriter):
                    s.write_table(table)
                else:
                    _write_csv(s, rows)
        for s in sinks:
            s.close()
        for out, tmp in zip(outs, tmps):
            os.replace(tmp, out)
    except BaseException:
        for s in sinks:
            s.close()
        for tmp in tmps:
            Path(tmp).unlink(missing_ok=True)
        raise
    shutil.rmtree(parts_dir(outs[0]), ignore_errors=True)
    return n


def _write_csv(f: io.TextIOBase, rows: list[dict]) -> None:
    w = csv.writer(f)
    for r in rows:
        w.writerow(["" if r[name] is None else r[name] for name, _ in SCHEMA])
