"""How a vehicle's side of the mission protocol may bend the rules: :class:`Deviations`, the
points where :class:`~.mission_server.MissionServer` asks what to do. The default answers as
the protocol says; the simulated vehicle's failure modes (:mod:`mavplan.sim.faults`) answer
otherwise.
"""

from __future__ import annotations

from pymavlink.dialects.v20 import common as mavlink

from ..mission.items import FENCE, GLOBAL_FRAMES, RALLY, MissionItem

FENCE_COMMANDS = frozenset(
    {
        mavlink.MAV_CMD_NAV_FENCE_RETURN_POINT,
        mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION,
        mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION,
        mavlink.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION,
        mavlink.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION,
    }
)
RALLY_COMMANDS = frozenset({mavlink.MAV_CMD_NAV_RALLY_POINT})


class Deviations:
    """Where a vehicle departs from the protocol: the server asks at each named point, and this
    default answers as the protocol says. The simulated vehicle's failure modes subclass it
    (:mod:`mavplan.sim.faults`). ``fail_result`` is the MAV_MISSION_RESULT of an error ACK."""

    fail_result: int = mavlink.MAV_MISSION_ERROR

    def take_count(self, mission_type: int) -> bool:
        """Whether to act on a MISSION_COUNT (False: ignore it)."""
        return True

    def stall_at(self, seq: int) -> bool:
        """Whether to stop requesting before item ``seq`` (the upload then times out)."""
        return False

    def error_at(self, seq: int) -> bool:
        """Whether to answer with an error ACK instead of requesting item ``seq``."""
        return False

    def ask_first(self, seq: int) -> int:
        """The item to ask for when item ``seq`` is due the first time."""
        return seq

    def accept_early(self, received: int) -> bool:
        """Whether to send ACCEPTED after ``received`` items, before the rest (no commit)."""
        return False

    def final_ack(self) -> str:
        """ "accept" (commit, ACCEPTED), "error" (no commit, error ACK) or "silent" (commit, no ACK)."""
        return "accept"

    def take_list(self, mission_type: int) -> bool:
        """Whether to answer a MISSION_REQUEST_LIST."""
        return True

    def read(self, seq: int, download) -> str | int:
        """How to answer a download's request for item ``seq``: "answer", "ignore", "error", or
        the seq of another item to send instead. ``download.flags`` keeps per-download state."""
        return "answer"


NO_DEVIATIONS = Deviations()


def check_item(it: MissionItem) -> int:
    """MAV_MISSION_ACCEPTED, or the result that rejects the item."""
    if it.mission_type == FENCE and it.command not in FENCE_COMMANDS:
        return mavlink.MAV_MISSION_UNSUPPORTED
    if it.mission_type == RALLY and it.command not in RALLY_COMMANDS:
        return mavlink.MAV_MISSION_UNSUPPORTED
    if it.command not in mavlink.enums["MAV_CMD"]:
        return mavlink.MAV_MISSION_UNSUPPORTED
    if it.frame not in mavlink.enums["MAV_FRAME"] or it.frame == mavlink.MAV_FRAME_ENUM_END:
        return mavlink.MAV_MISSION_UNSUPPORTED_FRAME
    if it.frame in GLOBAL_FRAMES:
        if abs(it.x) > 900_000_000:
            return mavlink.MAV_MISSION_INVALID_PARAM5_X
        if abs(it.y) > 1_800_000_000:
            return mavlink.MAV_MISSION_INVALID_PARAM6_Y
    return mavlink.MAV_MISSION_ACCEPTED
