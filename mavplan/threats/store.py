"""The live threat set: the scenario's threats plus what the link added, updated or removed.

:class:`ThreatSet` holds :class:`mavplan.planning.scenario.Threat` s under keys -- the threat id for
threats that have one (scenario threats with ``id``, THREAT messages), ``("scenario", i)`` for
scenario threats without an id, ``("fence", seq)`` for circles of the last FENCE upload -- and
gives them back as a tuple in a stable order (first insertion first; an update keeps its
place), so the same set always plans the same route.

Semantics (``docs/threats.md``):

* ``add`` and ``update`` both set threat ``id`` to the given values (an ``update`` of an unknown
  id adds it, since its ``add`` may have been lost; an ``add`` of a known id replaces it).
  Values equal to the stored ones are ``unchanged``.
* ``remove`` of an unknown id is ``unchanged`` (a repeated remove); ``clear`` removes every
  threat, the scenario's and the fence's included.
* Ordering: a message with a non-zero ``time_usec`` older than the last one applied for that
  id *from the same sender*, or than that sender's last ``clear``, is ``stale`` and changes
  nothing, so reordered datagrams cannot resurrect a removed threat or roll one back. The last
  timestamp of removed ids is remembered (up to ``max_tombstones`` ids). Messages without a
  timestamp, and messages from different senders, apply in arrival order.
* A FENCE upload replaces every fence threat (an upload is the whole fence). A circle that is
  the exported circle of a threat already held (centre and radius within 1 m + 0.1 %) is
  ``matched`` and not added twice: a ground station sending back a ``.plan`` exported by
  mavplan does not double its threats.
* At most ``max_threats`` threats besides the fence's, and at most ``max_fence`` fence threats:
  more are refused as ``full``. The two budgets are apart, so a large FENCE upload can never
  leave THREAT messages without room (nor THREAT messages a fence). Memory is bounded by
  ``max_threats``, ``max_fence``, ``max_tombstones`` and ``max_sources``.

Pure data structure: no I/O, no clock, not thread-safe (one loop owns it).
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Hashable, Iterable
from dataclasses import dataclass

import numpy as np

from ..enums import TextEnum
from ..planning.scenario import Threat
from ..planning.threat_model import DEFAULT_FENCE_PK, exclusion_radius_km
from .intake import FenceThreat, ThreatUpdate


class Kind(TextEnum):
    """What applying a report did to the set; ADDED ... CLEARED change it (:data:`CHANGING`)."""

    ADDED = "added"
    REPLACED = "replaced"
    REMOVED = "removed"
    CLEARED = "cleared"
    UNCHANGED = "unchanged"
    STALE = "stale"
    FULL = "full"
    MATCHED = "matched"


#: The kinds that change the set.
CHANGING = frozenset({Kind.ADDED, Kind.REPLACED, Kind.REMOVED, Kind.CLEARED})
OUTCOMES = tuple(Kind)


@dataclass(frozen=True)
class Outcome:
    """What applying one report did: ``kind`` (one of :data:`OUTCOMES`), the ``key`` it touched,
    the threat before and after, and for ``cleared`` how many threats went (``count``)."""

    kind: Kind
    key: Hashable = None
    before: Threat | None = None
    after: Threat | None = None
    count: int = 0

    @property
    def changed(self) -> bool:
        return self.kind in CHANGING


@dataclass(frozen=True)
class FenceOutcome:
    """What a FENCE upload did: one :class:`Outcome` per circle (``added``, ``unchanged``,
    ``matched`` or ``full``) and the fence threats it removed."""

    circles: tuple[Outcome, ...]
    removed: tuple[Outcome, ...]

    @property
    def changed(self) -> bool:
        return bool(self.removed) or any(o.changed for o in self.circles)


class ThreatSet:
    """The threats the planner plans against, keyed, bounded, ordered (module docstring)."""

    def __init__(
        self,
        threats: Iterable[Threat] = (),
        max_threats: int | None = None,
        max_tombstones: int = 4096,
        max_sources: int = 256,
        fence_level: float = DEFAULT_FENCE_PK,
        max_fence: int = 1000,
    ):
        self._threats: dict[Hashable, Threat] = {}
        for i, t in enumerate(threats):
            key = t.id if t.id is not None and t.id not in self._threats else ("scenario", i)
            self._threats[key] = t  # a repeated id keeps both threats; the first owns the id
        self.max_threats = len(self._threats) + 1000 if max_threats is None else int(max_threats)
        self.max_fence = int(max_fence)
        self._n_fence = 0
        self.max_tombstones = int(max_tombstones)
        self.max_sources = int(max_sources)
        self.fence_level = float(fence_level)
        #: id -> (source, time_usec) of the last applied message, live or removed ids
        self._last: dict[Hashable, tuple[tuple[int, int], int]] = {}
        self._tombstones: OrderedDict[Hashable, None] = OrderedDict()
        self._cleared: OrderedDict[tuple[int, int], int] = OrderedDict()
        self.revision = 0

    # ------------------------------------------------------------------ reading

    def __len__(self) -> int:
        return len(self._threats)

    def __contains__(self, key) -> bool:
        return key in self._threats

    def get(self, key) -> Threat | None:
        return self._threats.get(key)

    def keys(self) -> list:
        return list(self._threats)

    def threats(self) -> tuple[Threat, ...]:
        """The threats, in stable order (see the module docstring)."""
        return tuple(self._threats.values())

    @property
    def memory_items(self) -> int:
        """Entries held in all internal tables (bounded; for tests and monitoring)."""
        return len(self._threats) + len(self._last) + len(self._tombstones) + len(self._cleared)

    # ------------------------------------------------------------------ ordering

    def _is_stale(self, key, source, time_usec: int) -> bool:
        if not time_usec or source is None:
            return False
        cleared = self._cleared.get(source)
        if cleared is not None and time_usec < cleared:
            return True
        last = self._last.get(key)
        return last is not None and last[0] == source and time_usec < last[1]

    def _stamp(self, key, source, time_usec: int) -> None:
        if source is None:
            return
        self._last[key] = (source, int(time_usec))

    def _tombstone(self, key) -> None:
        if key not in self._last:
            return
        self._tombstones[key] = None
        self._tombstones.move_to_end(key)
        while len(self._tombstones) > self.max_tombstones:
            old, _ = self._tombstones.popitem(last=False)
            self._last.pop(old, None)

    def _untombstone(self, key) -> None:
        self._tombstones.pop(key, None)

    # ------------------------------------------------------------------ changes

    def set_threat(self, key, threat: Threat, source: tuple[int, int] | None = None, time_usec: int = 0) -> Outcome:
        """Add or replace the threat under ``key`` (``add`` and ``update``)."""
        if self._is_stale(key, source, time_usec):
            return Outcome(Kind.STALE, key, self._threats.get(key), None)
        before = self._threats.get(key)
        fence = _is_fence(key)
        if before is None and (
            self._n_fence >= self.max_fence if fence else len(self._threats) - self._n_fence >= self.max_threats
        ):
            return Outcome(Kind.FULL, key, None, threat)
        self._untombstone(key)
        self._stamp(key, source, time_usec)
        if before == threat:
            return Outcome(Kind.UNCHANGED, key, before, threat)
        self._threats[key] = threat
        self._n_fence += fence and before is None
        self.revision += 1
        return Outcome(Kind.ADDED if before is None else Kind.REPLACED, key, before, threat)

    def remove(self, key, source: tuple[int, int] | None = None, time_usec: int = 0) -> Outcome:
        """Remove the threat under ``key``; ``unchanged`` if there is none."""
        if self._is_stale(key, source, time_usec):
            return Outcome(Kind.STALE, key, self._threats.get(key), None)
        self._stamp(key, source, time_usec)
        before = self._pop(key)
        self._tombstone(key)
        if before is None:
            return Outcome(Kind.UNCHANGED, key)
        self.revision += 1
        return Outcome(Kind.REMOVED, key, before, None)

    def clear(self, source: tuple[int, int] | None = None, time_usec: int = 0) -> Outcome:
        """Remove every threat; later messages of ``source`` older than ``time_usec`` are stale."""
        if source is not None and time_usec:
            last = self._cleared.get(source)
            if last is not None and time_usec < last:
                return Outcome(Kind.STALE)
            self._cleared[source] = int(time_usec)
            self._cleared.move_to_end(source)
            while len(self._cleared) > self.max_sources:
                self._cleared.popitem(last=False)
        n = len(self._threats)
        self._threats.clear()
        self._n_fence = 0
        self._last.clear()
        self._tombstones.clear()
        if n == 0:
            return Outcome(Kind.UNCHANGED, count=0)
        self.revision += 1
        return Outcome(Kind.CLEARED, count=n)

    def _pop(self, key) -> Threat | None:
        before = self._threats.pop(key, None)
        self._n_fence -= before is not None and _is_fence(key)
        return before

    def apply(self, update: ThreatUpdate) -> Outcome:
        """Apply one checked THREAT message (:class:`mavplan.threats.intake.ThreatUpdate`)."""
        if update.action == "clear":
            return self.clear(update.source, update.time_usec)
        if update.action == "remove":
            return self.remove(update.threat_id, update.source, update.time_usec)
        if update.action in ("add", "update"):
            return self.set_threat(update.threat_id, update.threat, update.source, update.time_usec)
        raise ValueError(f"unknown action {update.action!r}")

    def set_fence(self, circles: Iterable[FenceThreat]) -> FenceOutcome:
        """Replace the fence threats by ``circles`` (the whole new fence)."""
        circles = list(circles)
        old_keys = [k for k in self._threats if _is_fence(k)]
        new_keys = {("fence", c.seq) for c in circles}
        others = [(k, t) for k, t in self._threats.items() if not _is_fence(k)]
        if others:
            oxy = np.array([(t.x_km, t.y_km) for _, t in others], dtype=float)
            orad = exclusion_radius_km(
                np.array([t.sigma_km for _, t in others]), np.array([t.pk_max for _, t in others]), self.fence_level
            )
        removed = []
        for k in old_keys:
            if k not in new_keys:
                removed.append(Outcome(Kind.REMOVED, k, self._pop(k), None))
        if removed:
            self.revision += 1
        results = []
        for c in circles:
            key = ("fence", c.seq)
            if others:
                tol = 0.001 + 1e-3 * c.radius_km
                hit = np.nonzero(
                    (np.hypot(oxy[:, 0] - c.threat.x_km, oxy[:, 1] - c.threat.y_km) <= tol)
                    & (np.abs(orad - c.radius_km) <= tol)
                )[0]
                if len(hit):
                    if key in self._threats:
                        removed.append(Outcome(Kind.REMOVED, key, self._pop(key), None))
                        self.revision += 1
                    results.append(Outcome(Kind.MATCHED, others[int(hit[0])][0], others[int(hit[0])][1], c.threat))
                    continue
            results.append(self.set_threat(key, c.threat))
        return FenceOutcome(tuple(results), tuple(removed))


def _is_fence(key) -> bool:
    return isinstance(key, tuple) and key[0] == "fence"
