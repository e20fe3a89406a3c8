"""What a vehicle holds of the mission protocol: its committed missions, one per mission type
(:class:`MissionStore`), and the counters of its side of the protocol (:class:`ServerStats`)."""

from __future__ import annotations

import threading
from dataclasses import dataclass

from ..mission.items import Mission
from ..mission.wire import MISSION_TYPES


class MissionStore:
    """The committed missions of a vehicle, one per mission type; thread-safe. ``version(t)``
    counts the commits of type ``t``."""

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
