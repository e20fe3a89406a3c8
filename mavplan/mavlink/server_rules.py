"""The rules of a vehicle's side of the mission protocol: :class:`ProtocolRules`, what each
autopilot does (ArduPilot's and PX4's, from their source and measured on their SITL), the
answer to a mission type it does not know (:func:`known_mission_type`,
:func:`unknown_type_answer`), the item checks
(:func:`check_item`, :func:`check_legacy_xy`), and :class:`Deviations`, the points where
:class:`~.mission_server.MissionServer` asks whether to bend them. The default bends none; the
simulated vehicle's failure modes (:mod:`mavplan.sim.faults`) do.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

from pymavlink.dialects.v20 import common as mavlink

from ..mission.items import FENCE, GLOBAL_FRAMES, MISSION, RALLY, MissionItem
from ..mission.wire import MISSION_TYPES, item_from_message, legacy_xy_scale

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
_POLYGONS = (mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION)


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

#: Mission messages that ArduPilot leaves unanswered when their ``mission_type`` is none it
#: knows (``GCS_Common.cpp``: ``handle_mission_request_int`` / ``handle_mission_request`` return
#: when ``get_prot_for_mission_type`` finds no protocol; MISSION_ACK is not used).
_UNKNOWN_TYPE_IGNORED = frozenset({"MISSION_REQUEST", "MISSION_REQUEST_INT", "MISSION_ACK"})


def known_mission_type(msg_type: str, mission_type: int) -> bool:
    """Whether ``mission_type`` is MISSION, FENCE or RALLY (or MAV_MISSION_TYPE_ALL in a
    MISSION_CLEAR_ALL): the types the protocol takes."""
    if msg_type == "MISSION_CLEAR_ALL" and mission_type == mavlink.MAV_MISSION_TYPE_ALL:
        return True
    return mission_type in MISSION_TYPES


def unknown_type_answer(msg_type: str) -> int | None:
    """The MISSION_ACK result for a mission message ``msg_type`` whose mission type is not
    :func:`known_mission_type`, or None when it is ignored. As ArduPilot (``GCS_Common.cpp``,
    ``get_prot_for_mission_type`` returns nullptr): MISSION_COUNT, MISSION_REQUEST_LIST,
    MISSION_CLEAR_ALL, MISSION_WRITE_PARTIAL_LIST and MISSION_ITEM(_INT) are answered
    MAV_MISSION_UNSUPPORTED; a request for an item and MISSION_ACK are ignored."""
    return None if msg_type in _UNKNOWN_TYPE_IGNORED else mavlink.MAV_MISSION_UNSUPPORTED


def check_legacy_xy(m) -> int:
    """MAV_MISSION_ACCEPTED when the float x/y of a legacy MISSION_ITEM ``m`` convert to
    MISSION_ITEM_INT's int32 (:func:`~mavplan.mission.wire.legacy_xy_scale`), else the result
    that rejects it: as ArduPilot's ``convert_MISSION_ITEM_to_MISSION_ITEM_INT`` (before anything
    else is looked at), a latitude outside [-90, 90] (NaN too) is INVALID_PARAM5_X, a longitude
    outside [-180, 180] INVALID_PARAM6_Y; in the other frames x/y must be finite and fit int32."""
    scale = legacy_xy_scale(m.frame)
    limits = (90.0, 180.0) if scale == 1e7 else ((2**31 - 1) / scale,) * 2
    for v, limit, bad in zip((m.x, m.y), limits, _XY_RESULTS):
        if not abs(v) <= limit:  # NaN fails too
            return bad
    return mavlink.MAV_MISSION_ACCEPTED


_XY_RESULTS = (mavlink.MAV_MISSION_INVALID_PARAM5_X, mavlink.MAV_MISSION_INVALID_PARAM6_Y)
#: AP_Mission::sanity_check_params: the params (1-4) that may be NaN, per command; none may be
#: infinite, and every other NaN is refused with MAV_MISSION_INVALID_PARAM<n>.
_NAN_PARAMS = {
    mavlink.MAV_CMD_NAV_WAYPOINT: (4,),
    mavlink.MAV_CMD_NAV_LAND: (4,),
    mavlink.MAV_CMD_NAV_TAKEOFF: (4,),
    mavlink.MAV_CMD_NAV_VTOL_TAKEOFF: (4,),
    mavlink.MAV_CMD_NAV_VTOL_LAND: (3, 4),
}
_PARAM_RESULTS = (
    mavlink.MAV_MISSION_INVALID_PARAM1,
    mavlink.MAV_MISSION_INVALID_PARAM2,
    mavlink.MAV_MISSION_INVALID_PARAM3,
    mavlink.MAV_MISSION_INVALID_PARAM4,
)
#: AP_Mission::mavlink_int_to_mission_cmd: an altitude (z) that is NaN or at least this far from 0
#: (m, LOCATION_ALT_MAX_M) is MAV_MISSION_INVALID_PARAM7.
ALT_MAX_M = 83000.0


def _check_params(it: MissionItem) -> int:
    """ArduPilot's check of a MISSION item's params 1-4 (``AP_Mission::sanity_check_params``)."""
    nan_ok = _NAN_PARAMS.get(it.command, ())
    for i, v in enumerate((it.param1, it.param2, it.param3, it.param4), 1):
        if math.isinf(v) or (math.isnan(v) and i not in nan_ok):
            return _PARAM_RESULTS[i - 1]
    return mavlink.MAV_MISSION_ACCEPTED


def check_item(it: MissionItem, strict: bool = False) -> int:
    """MAV_MISSION_ACCEPTED, or the result that rejects the item. ``strict`` adds PX4's checks
    (``handle_mission_item_both``): a fence or rally command in a MISSION, a fence polygon of
    fewer than 3 vertices ("Fence: too few vertices") are MAV_MISSION_ERROR. The numbers of a
    MISSION item are checked as ArduPilot does, for every flavour (params 1-4:
    :func:`_check_params`, before the command; a positioned item's altitude after its position):
    PX4 stores what it gets (read: ``parse_mavlink_mission_item``), but an infinite speed or a NaN
    altitude has no place in the simulator's flight."""
    if strict and it.mission_type == MISSION and it.command in FENCE_COMMANDS | RALLY_COMMANDS:
        return mavlink.MAV_MISSION_ERROR
    if strict and it.mission_type == FENCE and it.command in _POLYGONS and it.param1 < 3:
        return mavlink.MAV_MISSION_ERROR
    if it.mission_type == FENCE and it.command not in FENCE_COMMANDS:
        return mavlink.MAV_MISSION_UNSUPPORTED
    if it.mission_type == RALLY and it.command not in RALLY_COMMANDS:
        return mavlink.MAV_MISSION_UNSUPPORTED
    if it.mission_type == MISSION and (result := _check_params(it)) != mavlink.MAV_MISSION_ACCEPTED:
        return result
    if it.command not in mavlink.enums["MAV_CMD"]:
        return mavlink.MAV_MISSION_UNSUPPORTED
    if it.frame not in mavlink.enums["MAV_FRAME"] or it.frame == mavlink.MAV_FRAME_ENUM_END:
        return mavlink.MAV_MISSION_UNSUPPORTED_FRAME
    if it.frame in GLOBAL_FRAMES:
        if abs(it.x) > 900_000_000:
            return mavlink.MAV_MISSION_INVALID_PARAM5_X
        if abs(it.y) > 1_800_000_000:
            return mavlink.MAV_MISSION_INVALID_PARAM6_Y
        if it.mission_type == MISSION and not abs(it.z) < ALT_MAX_M:  # NaN fails too
            return mavlink.MAV_MISSION_INVALID_PARAM7
    return mavlink.MAV_MISSION_ACCEPTED


# -- the rules of each autopilot's side of the protocol ------------------------------------------


@dataclass(frozen=True)
class ProtocolRules:
    """How one autopilot runs its side of the mission protocol (what the real one does; see
    ``docs/link.md``). Times are the autopilot's own, in its (simulated) seconds.

    ``name``: for logs; ``legacy_requests``: asks for items with MISSION_REQUEST (ArduPilot)
    instead of MISSION_REQUEST_INT; ``incremental``: the mission types written item by item as
    they arrive, after truncating at MISSION_COUNT (ArduPilot's MISSION and RALLY), the others
    are committed whole at the end; ``retry_s``: re-request period; ``timeout_s``: give-up time
    after the last message of the sender; ``one_transfer``: one state machine for every type
    and for downloads too (PX4: busy while any transfer, a download included, is open), else
    one upload per type and stateless downloads (ArduPilot); ``partial_write``: takes
    MISSION_WRITE_PARTIAL_LIST; ``timeout_ack``: MISSION_ACK OPERATION_CANCELLED on giving up;
    ``timeout_texts``: STATUSTEXT on giving up, per mission type; ``cancel_by_ack``: a
    cancelling MISSION_ACK of the sender ends its upload; ``home_at_seq0``: item 0 of a
    MISSION download is the vehicle's home; ``skip_unchanged``: an upload equal to the stored
    mission (``current`` aside) commits nothing (PX4's CRC check); ``done_texts``: STATUSTEXT
    after a complete upload, per type; ``no_space_text``: STATUSTEXT with a NO_SPACE answer
    (``{n}``: the most items it takes)."""

    name: str
    legacy_requests: bool
    incremental: frozenset
    retry_s: float
    timeout_s: float
    one_transfer: bool
    partial_write: bool
    timeout_ack: bool
    timeout_texts: dict
    cancel_by_ack: bool
    home_at_seq0: bool
    skip_unchanged: bool
    done_texts: dict = field(default_factory=dict)
    no_space_text: str | None = None


#: ArduPilot (libraries/GCS_MAVLink/MissionItemProtocol.cpp): ``update()`` re-requests after
#: 1000 ms and gives up ``upload_timeout_ms = 8000`` after the last item, with MISSION_ACK
#: OPERATION_CANCELLED and ``timeout()``'s text; Waypoints and Rally ``truncate()`` at
#: MISSION_COUNT and write each item (``replace_item``/``append_item``); Fence buffers and
#: writes in ``complete()``.
ARDUPILOT_RULES = ProtocolRules(
    name="ArduPilot",
    legacy_requests=True,
    incremental=frozenset({MISSION, RALLY}),
    retry_s=1.0,
    timeout_s=8.0,
    one_transfer=False,
    partial_write=True,
    timeout_ack=True,
    timeout_texts={MISSION: "Mission upload timeout", FENCE: "Fence upload timeout", RALLY: "Rally upload timeout"},
    cancel_by_ack=False,
    home_at_seq0=True,
    skip_unchanged=False,
    done_texts={MISSION: "Flight plan received", RALLY: "Rally points received"},
    no_space_text="Only {n} items are supported",
)
#: PX4 (src/modules/mavlink/mavlink_mission.cpp, mavlink_mission.h): MAVLINK_MISSION_RETRY_TIMEOUT_DEFAULT
#: 250 ms, MAVLINK_MISSION_PROTOCOL_TIMEOUT_DEFAULT 5 s (``send()``: "Operation timeout", no
#: ACK); two dataman slots per type, ``update_active_mission`` after the last item only when
#: the CRC changed; one ``_state`` (IDLE, GETLIST, SENDLIST) for every type.
PX4_RULES = ProtocolRules(
    name="PX4",
    legacy_requests=False,
    incremental=frozenset(),
    retry_s=0.25,
    timeout_s=5.0,
    one_transfer=True,
    partial_write=False,
    timeout_ack=False,
    timeout_texts={MISSION: "Operation timeout", FENCE: "Operation timeout", RALLY: "Operation timeout"},
    cancel_by_ack=True,
    home_at_seq0=False,
    skip_unchanged=True,
)
#: An autopilot that follows the protocol guide: atomic, MISSION_REQUEST_INT, PX4's timers.
GENERIC_RULES = replace(
    PX4_RULES, name="generic", one_transfer=False, timeout_ack=True, timeout_texts={}, skip_unchanged=False
)


def rules_of(flavour) -> ProtocolRules:
    """The :class:`ProtocolRules` of an autopilot ``flavour`` (a Flavour or its name)."""
    from ..mission.flavour import Flavour

    return {Flavour.ARDUPILOT: ARDUPILOT_RULES, Flavour.PX4: PX4_RULES}.get(Flavour.parse(flavour), GENERIC_RULES)


class OneTransfer:
    """PX4's one state machine for every transfer (``MavlinkMissionManager``: IDLE, GETLIST,
    SENDLIST), as a part of :class:`~.mission_server.MissionServer` that uses its state:
    ``_uploads`` (at most one open), ``_sendlist`` (the open download: type, state) and
    ``_done`` (partner, type and seq of the last transfer)."""

    def _busy_count(self, mt, sender, now) -> bool:
        """``handle_mission_count`` outside IDLE; True when the MISSION_COUNT was dealt with."""
        up = next(iter(self._uploads.values()), None)
        if self._sendlist is not None:
            self.text(mavlink.MAV_SEVERITY_CRITICAL, "WPM: IGN MISSION_COUNT: Busy")
            self._deny(sender, mt, mavlink.MAV_MISSION_ERROR)
        elif up is not None:
            up.last_rx = now
            if sender != up.sender:
                self._deny(sender, mt, mavlink.MAV_MISSION_ERROR)
            elif up.expected == 0:  # "looks like our MISSION_REQUEST was lost, try again"
                self._request(up, 0, first=False, now=now)
            else:
                self.text(mavlink.MAV_SEVERITY_CRITICAL, "WPM: REJ. CMD: Busy")
                self._deny(up.sender, mt, mavlink.MAV_MISSION_ERROR)
        else:
            return False
        return True

    def _one_item(self, m, mt, sender, now) -> None:
        up = next(iter(self._uploads.values()), None)
        partner, last_type, last_seq = self._done or ((0, 0), MISSION, 0)
        if up is not None:
            partner, last_type = up.sender, up.mission_type
        elif self._sendlist is not None:
            partner, last_type = self._sendlist[1].sender, self._sendlist[0]
        if sender != partner:
            return self.text(mavlink.MAV_SEVERITY_CRITICAL, "REJ. MIS ITEM: partner id mismatch")
        if mt != last_type:
            return self._ack(sender, mavlink.MAV_MISSION_ERROR, mt)
        if up is not None:
            up.last_rx = now
            if not up.stalled and m.seq == up.expected:
                self._take(up, item_from_message(m), now)
            return  # an item out of order is ignored; the retry timer asks again
        if self._sendlist is not None:
            self.text(mavlink.MAV_SEVERITY_CRITICAL, "IGN MISSION_ITEM: Busy")
            return self._ack(sender, mavlink.MAV_MISSION_ERROR, mt)
        if last_seq and m.seq == last_seq - 1:  # the ground station missed our final ACK
            if self.deviations.final_ack() != "silent":
                self._ack(sender, mavlink.MAV_MISSION_ACCEPTED, mt)
            return
        self.text(mavlink.MAV_SEVERITY_CRITICAL, "IGN MISSION_ITEM: No transfer")
        self._ack(sender, mavlink.MAV_MISSION_ERROR, mt)

    def _one_ack(self, m, mt, sender, now) -> None:
        """``handle_mission_ack``: the partner's CANCELLED ends its upload, any ACK its download."""
        up = self._uploads.get(mt)
        if up is not None and up.sender == sender:
            if m.type == mavlink.MAV_MISSION_OPERATION_CANCELLED:
                del self._uploads[mt]
                self.stats.cancelled_by_sender += 1
            elif m.type == mavlink.MAV_MISSION_UNSUPPORTED:  # the sender wants the other request
                up.legacy = not up.legacy
                self._request(up, up.expected, first=False, now=now)
        elif self._sendlist is not None and self._sendlist[0] == mt and self._sendlist[1].sender == sender:
            self._sendlist = None

    def _busy_list(self, mt, sender) -> bool:
        """``handle_mission_request_list`` while busy; True when it was refused."""
        if self._sendlist is not None and self._sendlist[1].seq >= len(self._sendlist[1].mission):
            self._sendlist = None  # every item was sent: go on without the ACK
        same = self._sendlist is not None and self._sendlist[0] == mt and self._sendlist[1].sender == sender
        if self._uploads or (self._sendlist is not None and not same):
            self.stats.denied += 1
            self.text(mavlink.MAV_SEVERITY_INFO, "Mission download request ignored, already active")
            return True
        return False

    def _one_request(self, mt, seq, sender, now):
        """``handle_mission_request_both``: the open download's state, or None when the request
        is not answered with an item."""
        if self._sendlist is None:
            if self._uploads:
                self.text(mavlink.MAV_SEVERITY_CRITICAL, "WPM: REJ. CMD: Busy")
            return None  # no download open: ignored
        smt, d = self._sendlist
        if sender != d.sender:
            self.text(mavlink.MAV_SEVERITY_CRITICAL, "WPM: REJ. CMD: partner id mismatch")
            return None
        if smt != mt:
            return None
        d.last_rx = now
        if seq == d.seq and seq < len(d.mission):
            d.seq += 1
            self._done = (sender, mt, d.seq)
        elif seq != d.seq - 1 or seq >= len(d.mission):
            self._sendlist = None
            self.text(mavlink.MAV_SEVERITY_CRITICAL, "WPM: REJ. CMD: Req. WP was unexpected")
            self._ack(sender, mavlink.MAV_MISSION_ERROR, mt)
            return None
        return d
