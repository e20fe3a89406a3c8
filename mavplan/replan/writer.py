"""How the replanner changes the mission a vehicle flies, as its autopilot allows it.

PX4 commits an upload atomically (two storage slots, ``mavlink_mission.cpp``): the vehicle flies
the old mission until the new one is whole. A replan is uploaded whole, with the item the
vehicle is to fly to flagged ``current`` (PX4 makes the flagged item current at commit; with
none flagged it keeps its index).

ArduPilot does not (``MissionItemProtocol.cpp``): MISSION_COUNT truncates the mission the vehicle
flies, each item is written as it arrives, and an upload that fails leaves what was written.
A replan is therefore written in place from the item the vehicle flies to (``first``) with
MISSION_WRITE_PARTIAL_LIST: the items before it are the vehicle's own and are not touched, the
first item written is the one it flies to (it turns to the new route at once), and it cannot
reach an index beyond what has been written before the write ends unless it flies through a
whole new leg first. A mission shorter than the vehicle's is padded with copies of its last item
(the final action), since a partial write cannot shorten it; a longer one is first grown with
such copies at its end (beyond the final action, where the vehicle cannot go) and then written
over in one pass from ``first``.

The vehicle's mission is *inconsistent* from the first item of such a write until the write is
acknowledged and read back: part new, part old. That time is measured (``inconsistent_s``). A
write that fails leaves it inconsistent; the replanner then writes again at once, the whole
mission (MISSION_COUNT), and the time until that succeeds is counted too.
"""

from __future__ import annotations

from dataclasses import replace

from ..mavlink.results import MissionTransferError, TransferResult
from ..mission.items import Mission


def flag_current(mission: Mission, seq: int) -> Mission:
    """``mission`` with item ``seq`` flagged ``current`` and no other."""
    return Mission(tuple(replace(it, current=int(it.seq == seq)) for it in mission.items), mission.mission_type)


def padded(mission: Mission, length: int) -> Mission:
    """``mission`` made ``length`` items long with copies of its last item (no shorter than it is)."""
    extra = max(0, length - len(mission))
    if not extra:
        return mission
    last = mission.items[-1]
    tail = [replace(last, seq=len(mission) + i, current=0) for i in range(extra)]
    return Mission(tuple(mission.items) + tuple(tail), mission.mission_type)


class MissionWriter:
    """Writes missions to the vehicle of ``client`` (a MissionClient), see the module doc.
    ``held``: the mission the vehicle holds as last read back (None when unknown, after a
    failed write); ``inconsistent_since``: when its mission became a mix, or None."""

    def __init__(self, client, clock):
        self.client = client
        self.profile = client.link.profile
        self.clock = clock
        self.held: Mission | None = None
        self.inconsistent_since: float | None = None
        self.inconsistent_total_s = 0.0
        self.inconsistent_max_s = 0.0
        self.partial_ok = self.profile.partial_write  # until the vehicle ignores a partial write

    def upload(self, mission: Mission, *, ready_wait_s: float = 0.0, flying: bool = True) -> dict:
        """The whole mission, verified (``flying``: the vehicle may be flying the mission it
        holds, so a non-atomic upload makes it inconsistent). Returns what it took (see
        :meth:`replace`)."""
        t0 = self.clock()
        self._mark(t0, atomic=self.profile.atomic_mission_upload or not flying)
        try:
            self.client.upload(mission, verify=True, ready_wait_s=ready_wait_s)
        except BaseException:
            self.held = None
            raise
        return self._done(mission, "upload", t0)

    def replace(self, mission: Mission, first: int) -> dict:
        """Make ``mission`` (the vehicle's own items before ``first``, new ones from ``first``)
        the vehicle's mission, with item ``first`` current. Returns ``{"method", "upload_s",
        "inconsistent_s", "mission"}``: "write_partial" or "upload", the time the write took, how
        long the vehicle's mission was a mix (0 for an atomic upload), and the mission written
        (padded, flagged)."""
        mission = flag_current(mission, first)
        held = self.held
        if not (self.partial_ok and held is not None and 0 < first <= len(held)
                and held.items[:first] == self.profile.stored_mission(mission).items[:first]):  # fmt: skip
            return self.upload(mission)
        mission = padded(mission, len(held))
        t0 = self.clock()
        self._mark(t0, atomic=False)
        try:
            if len(mission) > len(held):
                # grow the vehicle's mission first with copies of its final action (past it, no
                # index is reachable), then write the new items over it in one pass
                grown = padded(Mission(held.items, held.mission_type), len(mission))
                self.client.write_partial(grown, len(held), len(held))
            self.client.write_partial(mission, first, len(mission), verify=True)
        except MissionTransferError as e:
            if e.result is TransferResult.TIMEOUT and e.detail.startswith("no MISSION_REQUEST for item"):
                # the vehicle ignored the partial list: nothing was written; write it whole
                self.partial_ok = False
                self.inconsistent_since = None
                return self.upload(mission)
            self.held = None  # a mix of the old and the new mission, of a length we do not know
            raise
        except BaseException:
            self.held = None
            raise
        return self._done(mission, "write_partial", t0)

    def _mark(self, t0: float, atomic: bool) -> None:
        if not atomic and self.inconsistent_since is None:
            self.inconsistent_since = t0

    def _done(self, mission: Mission, method: str, t0: float) -> dict:
        now = self.clock()
        self.held = self.profile.stored_mission(mission)
        inconsistent = 0.0
        if self.inconsistent_since is not None:
            inconsistent = now - self.inconsistent_since
            self.inconsistent_since = None
            self.inconsistent_total_s += inconsistent
            self.inconsistent_max_s = max(self.inconsistent_max_s, inconsistent)
        return {"method": method, "upload_s": now - t0, "inconsistent_s": inconsistent, "mission": mission}
