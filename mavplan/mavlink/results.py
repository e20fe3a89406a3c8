"""Outcomes of a mission transfer, MAVSDK style, and the error that carries them.

Every MAV_MISSION_RESULT a vehicle can put in a MISSION_ACK has a :class:`TransferResult`
member of the same name (``MAV_MISSION_NO_SPACE`` -> ``TransferResult.NO_SPACE``); the client
adds its own outcomes: TIMEOUT (no answer within the retries or the deadline), PROTOCOL_ERROR
(the vehicle broke the protocol: a request out of range, an ACCEPTED before every item was
sent, an item it was not asked for), VERIFY_FAILED (the read-back differs from what was sent)
and LINK_ERROR (the socket failed).

A failed transfer raises :class:`MissionTransferError` (a MavplanError: exit code 1) with
``.result`` (the member), ``.result.name`` (``"NO_SPACE"``), ``.mission_type`` and a message.
"""

from __future__ import annotations

import enum

from pymavlink.dialects.v20 import common as mavlink

from ..errors import MavplanError
from ..mission.items import MISSION_TYPE_NAMES


class TransferResult(enum.Enum):
    """The outcome of a transfer. Members that mirror MAV_MISSION_RESULT have its number as
    ``mav_result``; the client-side ones have None."""

    SUCCESS = "success"
    ERROR = "MAV_MISSION_ERROR"
    UNSUPPORTED_FRAME = "MAV_MISSION_UNSUPPORTED_FRAME"
    UNSUPPORTED = "MAV_MISSION_UNSUPPORTED"
    NO_SPACE = "MAV_MISSION_NO_SPACE"
    INVALID = "MAV_MISSION_INVALID"
    INVALID_PARAM1 = "MAV_MISSION_INVALID_PARAM1"
    INVALID_PARAM2 = "MAV_MISSION_INVALID_PARAM2"
    INVALID_PARAM3 = "MAV_MISSION_INVALID_PARAM3"
    INVALID_PARAM4 = "MAV_MISSION_INVALID_PARAM4"
    INVALID_PARAM5_X = "MAV_MISSION_INVALID_PARAM5_X"
    INVALID_PARAM6_Y = "MAV_MISSION_INVALID_PARAM6_Y"
    INVALID_PARAM7 = "MAV_MISSION_INVALID_PARAM7"
    INVALID_SEQUENCE = "MAV_MISSION_INVALID_SEQUENCE"
    DENIED = "MAV_MISSION_DENIED"
    OPERATION_CANCELLED = "MAV_MISSION_OPERATION_CANCELLED"
    TIMEOUT = "timeout"
    PROTOCOL_ERROR = "protocol_error"
    VERIFY_FAILED = "verify_failed"
    LINK_ERROR = "link_error"

    @property
    def mav_result(self) -> int | None:
        """The MAV_MISSION_RESULT number, or None for the client-side outcomes."""
        if self is TransferResult.SUCCESS:
            return mavlink.MAV_MISSION_ACCEPTED
        return getattr(mavlink, self.value, None) if self.value.startswith("MAV_") else None

    @property
    def description(self) -> str:
        if self.mav_result is not None and self is not TransferResult.SUCCESS:
            return mavlink.enums["MAV_MISSION_RESULT"][self.mav_result].description.rstrip(".")
        return _LOCAL_DESCRIPTIONS[self]

    @classmethod
    def from_mav(cls, result: int) -> TransferResult:
        """The member for a MAV_MISSION_RESULT number (MAV_MISSION_ACCEPTED -> SUCCESS); an
        unknown number maps to ERROR."""
        if result == mavlink.MAV_MISSION_ACCEPTED:
            return cls.SUCCESS
        return _BY_MAV.get(result, cls.ERROR)


_LOCAL_DESCRIPTIONS = {
    TransferResult.SUCCESS: "transfer complete",
    TransferResult.TIMEOUT: "no answer from the vehicle within the retries",
    TransferResult.PROTOCOL_ERROR: "the vehicle broke the mission protocol",
    TransferResult.VERIFY_FAILED: "the read-back differs from the mission sent",
    TransferResult.LINK_ERROR: "the link failed",
}
_BY_MAV = {m.mav_result: m for m in TransferResult if m.mav_result is not None and m is not TransferResult.SUCCESS}


class MissionTransferError(MavplanError):
    """A mission transfer that did not complete. ``result`` is a :class:`TransferResult`."""

    def __init__(self, result: TransferResult, mission_type: int, detail: str):
        self.result = result
        self.mission_type = mission_type
        self.detail = detail
        kind = MISSION_TYPE_NAMES.get(mission_type, str(mission_type))
        super().__init__(f"{kind} transfer failed: {result.name}: {detail}")
