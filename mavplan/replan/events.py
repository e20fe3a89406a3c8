"""The event log of a flight: one JSON object a line (``--events FILE.jsonl``), and listeners.

Every event has ``event`` (its kind) and ``t_s`` (seconds since the flight started, monotonic
clock); the other keys depend on the kind and are listed in ``docs/fly.md``. The file is
opened (truncated) when the flight starts and each event is appended as one line and flushed
at once, so a reader (``tail -f``) sees events as they happen and a crash loses at most the
line being written. It is a log, not a whole file written atomically.

Listeners (``EventLog.listen(fn)``) are called with each event dict after it is written: the
operator's status lines and the tests use them.
"""

from __future__ import annotations

import json
import math
import time
from collections import Counter
from collections.abc import Callable
from pathlib import Path

from ..errors import InputError

Listener = Callable[[dict], None]


def _clean(v):
    """JSON-ready values: numpy scalars and arrays to Python, non-finite floats to None."""
    if isinstance(v, dict):
        return {str(k): _clean(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_clean(x) for x in v]
    if hasattr(v, "tolist"):
        return _clean(v.tolist())
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


class EventLog:
    """Writes events to ``path`` (None: no file) and passes them to listeners.

    ``keep``: how many recent events to keep in :attr:`recent` (for tests; bounded).
    ``counts``: events written, by kind.
    """

    def __init__(self, path: str | Path | None = None, *, clock=time.monotonic, keep: int = 10_000):
        self.clock = clock
        self.t0 = clock()
        self.path = Path(path) if path is not None else None
        self._file = None
        if self.path is not None:
            try:
                self._file = open(self.path, "w", encoding="utf-8")
            except OSError as e:
                raise InputError("--events", str(path), f"cannot write: {e.strerror or e}") from None
        self._listeners: list[Listener] = []
        self.counts: Counter = Counter()
        self.recent: list[dict] = []
        self._keep = int(keep)

    def listen(self, fn: Listener) -> None:
        self._listeners.append(fn)

    def t_s(self, now: float | None = None) -> float:
        return (self.clock() if now is None else now) - self.t0

    def emit(self, event: str, **fields) -> dict:
        d = {"event": event, "t_s": round(self.t_s(), 4)}
        d.update(_clean(fields))
        return self.write(d)

    def write(self, d: dict) -> dict:
        """Write an already built event dict (``event`` key set; ``t_s`` added if missing)."""
        d.setdefault("t_s", round(self.t_s(), 4))
        d = _clean(d)
        if self._file is not None:
            self._file.write(json.dumps(d, separators=(",", ":")) + "\n")
            self._file.flush()
        self.counts[d["event"]] += 1
        self.recent.append(d)
        if len(self.recent) > self._keep:
            del self.recent[: len(self.recent) - self._keep]
        for fn in self._listeners:
            fn(d)
        return d

    def of(self, kind: str) -> list[dict]:
        """The kept events of one kind."""
        return [e for e in self.recent if e["event"] == kind]

    def close(self) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None

    def __enter__(self) -> EventLog:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def status_line(e: dict) -> str | None:
    """A short line for the operator about event ``e``, or None for events not worth a line."""
    k = e["event"]
    t = f"[{e['t_s']:7.2f} s]"
    if k == "mission_uploaded":
        return (
            f"{t} mission uploaded ({e['reason']}): {e['items']} items, {e['waypoints']} waypoints, "
            f"S = {e['survivability']:.4g}, {e['elapsed_s'] * 1000:.0f} ms"
        )
    if k == "home":
        where = f"{e['lat_deg']:.6f}, {e['lon_deg']:.6f}"
        return f"{t} vehicle home {where}, {e['from_start_m']:.0f} m from the route's start"
    if k == "home_unknown":
        return f"{t} the vehicle reported no home; flying on"
    if k == "mission_started":
        return f"{t} mission started ({', '.join(e.get('steps') or ())})"
    if k == "fence_received":
        parts = [f"{n} {o}" for o, n in (e.get("outcomes") or {}).items()]
        parts += [f"{n} refused ({r})" for r, n in (e.get("refused") or {}).items()]
        return f"{t} fence of {e['items']} items received: {', '.join(parts) or 'nothing taken'} (threats link)"
    if k == "threat_accepted" and e.get("action") != "fence" and e.get("outcome") not in ("unchanged", "matched"):
        return f"{t} threat {e.get('key', e.get('threat_id'))} {e.get('outcome')} ({e.get('link')} link)"
    if k == "threat_rejected":
        what = "a THREAT" if e.get("threat_id") is None else f"threat {e['threat_id']}"
        return (
            f"{t} {what} rejected: {e.get('reason')}"
            + (f" ({e['detail']})" if e.get("detail") else "")
            + f" ({e.get('link')} link)"
        )
    if k == "threats_rate_limited":
        return f"{t} {e['count']} threat messages shed by the rate limit"
    if k == "replan":
        s = (
            f"{t} replan #{e['n']} ({e['trigger']}): "
            f"S {e['survivability_before']:.4g} -> {e['survivability_after']:.4g}"
        )
        if e["uploaded"]:
            how = "written in place" if e.get("method") == "write_partial" else "uploaded"
            s += f", {how}, {e['items']} items, latency {e['latency_s'] * 1000:.0f} ms"
            if e.get("in_mission") is False:
                s += f" (vehicle in {e.get('vehicle_mode')}: it flies the new route when AUTO is chosen again)"
            return s
        return s + f", no upload ({e['skipped']})"
    if k == "upload_failed":
        kept = "its mission may be part old, part new" if e.get("inconsistent") else "the vehicle keeps its mission"
        return f"{t} upload failed ({e['error']}); retry in {e['retry_in_s']:.2f} s, {kept}"
    if k == "link_lost":
        return f"{t} no message from the vehicle for {e['silent_s']:.1f} s"
    if k == "link_restored":
        return f"{t} the vehicle is heard again"
    if k == "link_failed":
        then = "the flight ends" if e.get("fatal") else "the flight goes on without it"
        return f"{t} the {e['link']} link failed ({e['reason']}); {then}"
    if k == "mission_complete":
        return f"{t} goal reached" if e.get("goal_reached") else f"{t} flight ended: {e.get('reason')}"
    if k == "summary":
        lat = e.get("latency_s") or {}
        s = (
            f"{t} summary: flown track S = {e['flown_survivability']:.4g} against the final threats "
            f"({e['threats_final']} threats); first plan would give {e['initial_route_survivability']:.4g}; "
            f"{e['replans_uploaded']} replans uploaded of {e['replans']}"
        )
        if lat.get("median") is not None:
            s += f", latency median {lat['median'] * 1000:.0f} ms, p95 {lat['p95'] * 1000:.0f} ms"
        return s
    return None
