"""Failure modes of the simulated vehicle's mission protocol, after QGroundControl's MockLink
(``MockLinkMissionItemHandler::FailureMode_t``), selectable by name (``mavplan sitl --fail MODE``).

Each applies to every transfer of every mission type while it is set, on top of the rules of
the autopilot the vehicle imitates: a PX4 vehicle commits a mission only when it has received
every item, so it ends with the whole new mission or its old one, never a mix; an ArduPilot
vehicle writes MISSION and RALLY items as they arrive (MissionItemProtocol.cpp), so a fault
that stops an upload leaves the items written so far over the old ones, and ``error-final-ack``
leaves the whole new mission stored. An error ACK carries ``fail_result`` (MAV_MISSION_ERROR
unless the vehicle is given another).

Upload (the vehicle's side of a ground station's upload):

=====================  ==========================================  =====================================
mode                   the vehicle ...                             MockLink
=====================  ==========================================  =====================================
count-no-response      never answers MISSION_COUNT                 FailWriteMissionCountNoResponse
count-first-ignored    ignores the first MISSION_COUNT of each     FailWriteMissionCountFirstResponse
                       upload, answers the next
no-request-0           takes the COUNT but never requests item 0;  (FailWriteMissionCountNoResponse,
                       gives up after its upload timeout and sends  vehicle side open)
                       MISSION_ACK OPERATION_CANCELLED
no-request-1           takes item 0, never requests item 1         FailWriteRequest1NoResponse
wrong-seq-0            first asks for item 1 instead of 0          FailWriteRequest0IncorrectSequence
wrong-seq-1            first asks for item 2 instead of 1          FailWriteRequest1IncorrectSequence
error-ack-0            sends an error ACK instead of requesting 0  FailWriteRequest0ErrorAck
error-ack-1            sends an error ACK instead of requesting 1  FailWriteRequest1ErrorAck
no-final-ack           commits the mission but sends no final ACK  FailWriteFinalAckNoResponse
error-final-ack        receives every item, sends an error as the  FailWriteFinalAckErrorAck
                       final ACK (PX4: keeps its old mission)
early-accept           sends ACCEPTED after 3 items, before the    FailWriteFinalAckMissingRequests
                       rest were requested (PX4: keeps its old one)
=====================  ==========================================  =====================================

The wrong-sequence modes affect the first request for that item only (MockLink sends each
request once); when the vehicle asks again it asks right, so a client that answers what is
asked recovers. Download (the vehicle's side of a ground station's download):

=========================  =======================================  ==================================
list-no-response           never answers MISSION_REQUEST_LIST       FailReadRequestListNoResponse
list-first-ignored         ignores the first REQUEST_LIST of each   FailReadRequestListFirstResponse
                           download
read-no-item-1             never answers the request for item 1     FailReadRequest1NoResponse
read-item-1-first-ignored  ignores the first request for item 1     FailReadRequest1FirstResponse
read-wrong-seq-1           answers the request for item 1 with 2    FailReadRequest1IncorrectSequence
read-error-ack-1           answers the request for item 1 with an   FailReadRequest1ErrorAck
                           error ACK
=========================  =======================================  ==================================
"""

from __future__ import annotations

import enum

from pymavlink.dialects.v20 import common as mavlink

from ..errors import InputError
from ..mavlink.server_rules import Deviations


class FaultMode(enum.Enum):
    NONE = "none"
    COUNT_NO_RESPONSE = "count-no-response"
    COUNT_FIRST_IGNORED = "count-first-ignored"
    NO_REQUEST_0 = "no-request-0"
    NO_REQUEST_1 = "no-request-1"
    WRONG_SEQ_0 = "wrong-seq-0"
    WRONG_SEQ_1 = "wrong-seq-1"
    ERROR_ACK_0 = "error-ack-0"
    ERROR_ACK_1 = "error-ack-1"
    NO_FINAL_ACK = "no-final-ack"
    ERROR_FINAL_ACK = "error-final-ack"
    EARLY_ACCEPT = "early-accept"
    LIST_NO_RESPONSE = "list-no-response"
    LIST_FIRST_IGNORED = "list-first-ignored"
    READ_NO_ITEM_1 = "read-no-item-1"
    READ_ITEM_1_FIRST_IGNORED = "read-item-1-first-ignored"
    READ_WRONG_SEQ_1 = "read-wrong-seq-1"
    READ_ERROR_ACK_1 = "read-error-ack-1"

    @property
    def description(self) -> str:
        return DESCRIPTIONS[self]

    @property
    def mocklink_name(self) -> str | None:
        """The MockLinkMissionItemHandler::FailureMode_t this mode follows (None for NONE)."""
        return MOCKLINK_NAMES.get(self)

    @property
    def is_upload_fault(self) -> bool:
        return self in UPLOAD_FAULTS


UPLOAD_FAULTS = frozenset(
    {
        FaultMode.COUNT_NO_RESPONSE,
        FaultMode.COUNT_FIRST_IGNORED,
        FaultMode.NO_REQUEST_0,
        FaultMode.NO_REQUEST_1,
        FaultMode.WRONG_SEQ_0,
        FaultMode.WRONG_SEQ_1,
        FaultMode.ERROR_ACK_0,
        FaultMode.ERROR_ACK_1,
        FaultMode.NO_FINAL_ACK,
        FaultMode.ERROR_FINAL_ACK,
        FaultMode.EARLY_ACCEPT,
    }
)
DOWNLOAD_FAULTS = frozenset(set(FaultMode) - UPLOAD_FAULTS - {FaultMode.NONE})

#: Items the vehicle takes before an early ACCEPTED (MockLink: 3).
EARLY_ACCEPT_AFTER = 3

DESCRIPTIONS = {
    FaultMode.NONE: "no fault",
    FaultMode.COUNT_NO_RESPONSE: "never answers MISSION_COUNT",
    FaultMode.COUNT_FIRST_IGNORED: "ignores the first MISSION_COUNT of each upload, answers the next",
    FaultMode.NO_REQUEST_0: "takes MISSION_COUNT but never requests item 0 (gives up after its timeout)",
    FaultMode.NO_REQUEST_1: "takes item 0 but never requests item 1",
    FaultMode.WRONG_SEQ_0: "first asks for item 1 instead of item 0",
    FaultMode.WRONG_SEQ_1: "first asks for item 2 instead of item 1",
    FaultMode.ERROR_ACK_0: "sends an error MISSION_ACK instead of requesting item 0",
    FaultMode.ERROR_ACK_1: "sends an error MISSION_ACK instead of requesting item 1",
    FaultMode.NO_FINAL_ACK: "commits the mission but never sends the final MISSION_ACK",
    FaultMode.ERROR_FINAL_ACK: "keeps its old mission and sends an error as the final MISSION_ACK",
    FaultMode.EARLY_ACCEPT: f"sends ACCEPTED after {EARLY_ACCEPT_AFTER} items, before all were sent; "
    "keeps its old mission",
    FaultMode.LIST_NO_RESPONSE: "never answers MISSION_REQUEST_LIST",
    FaultMode.LIST_FIRST_IGNORED: "ignores the first MISSION_REQUEST_LIST of each download",
    FaultMode.READ_NO_ITEM_1: "never answers the request for item 1 on download",
    FaultMode.READ_ITEM_1_FIRST_IGNORED: "ignores the first request for item 1 on download",
    FaultMode.READ_WRONG_SEQ_1: "answers the request for item 1 with item 2",
    FaultMode.READ_ERROR_ACK_1: "answers the request for item 1 with an error MISSION_ACK",
}

MOCKLINK_NAMES = {
    FaultMode.COUNT_NO_RESPONSE: "FailWriteMissionCountNoResponse",
    FaultMode.COUNT_FIRST_IGNORED: "FailWriteMissionCountFirstResponse",
    FaultMode.NO_REQUEST_0: "FailWriteMissionCountNoResponse",
    FaultMode.NO_REQUEST_1: "FailWriteRequest1NoResponse",
    FaultMode.WRONG_SEQ_0: "FailWriteRequest0IncorrectSequence",
    FaultMode.WRONG_SEQ_1: "FailWriteRequest1IncorrectSequence",
    FaultMode.ERROR_ACK_0: "FailWriteRequest0ErrorAck",
    FaultMode.ERROR_ACK_1: "FailWriteRequest1ErrorAck",
    FaultMode.NO_FINAL_ACK: "FailWriteFinalAckNoResponse",
    FaultMode.ERROR_FINAL_ACK: "FailWriteFinalAckErrorAck",
    FaultMode.EARLY_ACCEPT: "FailWriteFinalAckMissingRequests",
    FaultMode.LIST_NO_RESPONSE: "FailReadRequestListNoResponse",
    FaultMode.LIST_FIRST_IGNORED: "FailReadRequestListFirstResponse",
    FaultMode.READ_NO_ITEM_1: "FailReadRequest1NoResponse",
    FaultMode.READ_ITEM_1_FIRST_IGNORED: "FailReadRequest1FirstResponse",
    FaultMode.READ_WRONG_SEQ_1: "FailReadRequest1IncorrectSequence",
    FaultMode.READ_ERROR_ACK_1: "FailReadRequest1ErrorAck",
}


def fault_names() -> list[str]:
    return [m.value for m in FaultMode]


def parse_fault(name: str | FaultMode | None, field_name: str = "fail") -> FaultMode:
    """The FaultMode named ``name`` (``"no-final-ack"``; underscores and case are accepted);
    None gives NONE. An unknown name raises InputError listing the names."""
    if name is None:
        return FaultMode.NONE
    if isinstance(name, FaultMode):
        return name
    key = str(name).strip().lower().replace("_", "-")
    for m in FaultMode:
        if m.value == key:
            return m
    raise InputError(field_name, name, "unknown failure mode; one of " + ", ".join(fault_names()))


class FaultDeviations(Deviations):
    """The mission server's :class:`~mavplan.mavlink.server_rules.Deviations` for ``mode``;
    error ACKs carry ``fail_result``. The "first ignored" modes keep, per mission type, whether
    the next COUNT or REQUEST_LIST is to be ignored."""

    def __init__(self, mode: FaultMode = FaultMode.NONE, fail_result: int = mavlink.MAV_MISSION_ERROR):
        self.mode = mode
        self.fail_result = int(fail_result)
        self._ignore_next_count: dict[int, bool] = {}
        self._ignore_next_list: dict[int, bool] = {}

    @staticmethod
    def _alternate(state: dict, mission_type: int) -> bool:
        """True (take it) every other call per mission type, starting with False."""
        ignore = state.get(mission_type, True)
        state[mission_type] = not ignore
        return not ignore

    def take_count(self, mission_type: int) -> bool:
        if self.mode is FaultMode.COUNT_NO_RESPONSE:
            return False
        if self.mode is FaultMode.COUNT_FIRST_IGNORED:
            return self._alternate(self._ignore_next_count, mission_type)
        return True

    def stall_at(self, seq: int) -> bool:
        return (self.mode is FaultMode.NO_REQUEST_0 and seq == 0) or (self.mode is FaultMode.NO_REQUEST_1 and seq == 1)

    def error_at(self, seq: int) -> bool:
        return (self.mode is FaultMode.ERROR_ACK_0 and seq == 0) or (self.mode is FaultMode.ERROR_ACK_1 and seq == 1)

    def ask_first(self, seq: int) -> int:
        wrong = (self.mode is FaultMode.WRONG_SEQ_0 and seq == 0) or (self.mode is FaultMode.WRONG_SEQ_1 and seq == 1)
        return seq + 1 if wrong else seq

    def accept_early(self, received: int) -> bool:
        return self.mode is FaultMode.EARLY_ACCEPT and received == EARLY_ACCEPT_AFTER

    def final_ack(self) -> str:
        return {FaultMode.ERROR_FINAL_ACK: "error", FaultMode.NO_FINAL_ACK: "silent"}.get(self.mode, "accept")

    def take_list(self, mission_type: int) -> bool:
        if self.mode is FaultMode.LIST_NO_RESPONSE:
            return False
        if self.mode is FaultMode.LIST_FIRST_IGNORED:
            return self._alternate(self._ignore_next_list, mission_type)
        return True

    def read(self, seq: int, download) -> str | int:
        if seq != 1:
            return "answer"
        if self.mode is FaultMode.READ_NO_ITEM_1:
            return "ignore"
        if self.mode is FaultMode.READ_ITEM_1_FIRST_IGNORED and "item1_ignored" not in download.flags:
            download.flags.add("item1_ignored")
            return "ignore"
        if self.mode is FaultMode.READ_ERROR_ACK_1:
            return "error"
        if self.mode is FaultMode.READ_WRONG_SEQ_1:
            return seq + 1
        return "answer"
