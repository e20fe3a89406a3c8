"""What a vehicle holds of the mission protocol: its stored missions, one per mission type
(:class:`MissionStore`), the state of its open transfers (:class:`Upload`, :class:`Download`)
and the counters of its side of the protocol (:class:`ServerStats`)."""

from __future__ import annotations

import threading
from dataclasses import dataclass, field, replace

from ..mission.items import Mission, MissionItem
from ..mission.wire import MISSION_TYPES


class MissionStore:
    """The stored missions of a vehicle, one per mission type; thread-safe. ``version(t)``
    counts the changes of type ``t``: each commit of a whole mission, and each item written or
    truncation of a vehicle that writes item by item (ArduPilot, :meth:`write`, :meth:`truncate`)."""

    def __init__(self):
        self._lock = threading.Lock()
        self._missions = {t: Mission((), t) for t in MISSION_TYPES}
        self._versions = dict.fromkeys(MISSION_TYPES, 0)

    def get(self, mission_type: int) -> Mission:
        with self._lock:
            return self._missions[mission_type]

    def version(self, mission_type: int) -> int:
        with self._lock:
            return self._versions[mission_type]

    def set(self, mission: Mission) -> int:
        """Replace the mission of ``mission.mission_type`` as a whole; returns the new version."""
        with self._lock:
            self._missions[mission.mission_type] = mission
            self._versions[mission.mission_type] += 1
            return self._versions[mission.mission_type]

    def truncate(self, mission_type: int, count: int) -> bool:
        """Keep at most ``count`` items of ``mission_type`` (ArduPilot's ``AP_Mission::truncate``,
        which only shrinks); True when something was cut."""
        with self._lock:
            m = self._missions[mission_type]
            if len(m) <= count:
                return False
            self._missions[mission_type] = Mission(m.items[:count], mission_type)
            self._versions[mission_type] += 1
            return True

    def write(self, item: MissionItem) -> bool:
        """Write one item in place: replace the item at ``item.seq``, or append it when its seq
        is the count (ArduPilot's ``replace_cmd`` / ``add_cmd``); False (nothing written) for a
        seq beyond the end."""
        mt = item.mission_type
        with self._lock:
            items = list(self._missions[mt].items)
            if item.seq < len(items):
                items[item.seq] = item
            elif item.seq == len(items):
                items.append(item)
            else:
                return False
            self._missions[mt] = Mission(tuple(items), mt)
            self._versions[mt] += 1
            return True


@dataclass
class ServerStats:
    """Counters for tests and benchmarks."""

    uploads_started: int = 0
    commits: int = 0
    rejected: int = 0
    cancelled_by_sender: int = 0
    timed_out: int = 0
    requests_sent: int = 0
    downloads: int = 0
    denied: int = 0  # requests refused because a transfer was open


@dataclass
class Upload:
    """An upload in progress at the vehicle (times in the server's clock seconds)."""

    mission_type: int
    count: int
    sender: tuple[int, int]
    last_rx: float
    last_request: float = 0.0
    expected: int = 0
    last: int = 0  # the last seq to ask for
    items: list = field(default_factory=list)  # an atomic upload's buffer
    stalled: bool = False  # a fault mode: ask for nothing more
    current: int | None = None  # PX4: the last item flagged current
    legacy: bool = False


@dataclass
class Download:
    """A download in progress (PX4), or the fault modes' flags of one (ArduPilot)."""

    mission: Mission
    last_rx: float
    sender: tuple[int, int] = (0, 0)
    seq: int = 0  # PX4: the next item expected to be requested
    flags: set = field(default_factory=set)


def same_items(a: Mission, b: Mission) -> bool:
    """Whether two missions hold the same items, ``current`` aside (PX4's CRC leaves it out)."""
    return len(a) == len(b) and all(replace(x, current=0) == replace(y, current=0) for x, y in zip(a.items, b.items))
