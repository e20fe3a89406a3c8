"""Vehicle commands over COMMAND_LONG, each confirmed by its COMMAND_ACK (the ground-station
side): arm, set the flight mode, start the mission, ask for telemetry, and the start of a flight
as each autopilot needs it.

A command is resent (with ``confirmation`` counting up, as the MAVLink command protocol asks)
every ``timeout_s`` (1 s) until its COMMAND_ACK comes, ``retries`` times (3). A final
MAV_RESULT other than ACCEPTED raises :class:`CommandError` with the result's name; no answer
at all raises it with ``result = None`` (TIMEOUT). MAV_RESULT_IN_PROGRESS keeps waiting.

What the autopilots need (``docs/link.md`` has the table):

- arming is refused while the pre-arm checks fail, typically for 20-45 s after an ArduPilot SITL
  boots and ~4 s for PX4: :func:`arm` retries for ``wait_s`` and names the vehicle's reasons;
- PX4 answers DO_SET_MODE with ACCEPTED even when it does not change mode (no RC for POSCTL),
  so :func:`set_mode` waits for the HEARTBEAT to show the mode;
- ArduCopter sends no position or mission progress until asked (its stream rates default to 0):
  :func:`request_telemetry` asks with MAV_CMD_SET_MESSAGE_INTERVAL;
- MAV_CMD_MISSION_START starts the mission from its first item and switches to AUTO (PX4 also
  arms): ArduPilot denies a non-zero first item, PX4 jumps to it, and from Hold or RTL it pulls
  the vehicle back into the mission. :func:`start_flight` sends it once, on the ground; nothing
  here sends it in flight.

>>> CommandError("MAV_CMD_COMPONENT_ARM_DISARM", 2).result_name
'MAV_RESULT_DENIED'
"""

from __future__ import annotations

import logging
import re
import time

from ..errors import MavplanError
from ..mission.flavour import Flavour
from . import modes
from .autopilots import VehicleKind
from .connection import Link, mavlink

log = logging.getLogger(__name__)

DEFAULT_TIMEOUT_S = 1.0
DEFAULT_RETRIES = 3
#: COMMAND_ACK results that mean "not now" for arming (the pre-arm checks fail).
_NOT_YET = {mavlink.MAV_RESULT_DENIED, mavlink.MAV_RESULT_FAILED, mavlink.MAV_RESULT_TEMPORARILY_REJECTED}
#: What the vehicle says when it refuses to arm (ArduPilot "PreArm:"/"Arm:", PX4 "Arming denied", "Preflight Fail").
_ARM_TEXT = re.compile(r"arm|preflight|denied", re.IGNORECASE)
#: Telemetry a flight follows, as (message id, interval s): position 5 Hz, mission progress and home.
TELEMETRY = (
    (mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, 0.2),
    (mavlink.MAVLINK_MSG_ID_MISSION_CURRENT, 0.5),
    (mavlink.MAVLINK_MSG_ID_HOME_POSITION, 2.0),
)


def _result_name(result: int | None) -> str:
    if result is None:
        return "TIMEOUT"
    e = mavlink.enums["MAV_RESULT"].get(result)
    return e.name if e is not None else f"MAV_RESULT({result})"


def _command_name(command: int) -> str:
    e = mavlink.enums["MAV_CMD"].get(command)
    return e.name if e is not None else f"MAV_CMD({command})"


class CommandError(MavplanError):
    """A command the vehicle refused (``result``: its MAV_RESULT) or never answered (None)."""

    def __init__(self, command: str, result: int | None, detail: str = ""):
        self.command = command
        self.result = result
        self.result_name = _result_name(result)
        super().__init__(f"{command}: {self.result_name}" + (f" ({detail})" if detail else ""))


def send_command(
    link: Link,
    command: int,
    params=(0, 0, 0, 0, 0, 0, 0),
    *,
    timeout_s: float = DEFAULT_TIMEOUT_S,
    retries: int = DEFAULT_RETRIES,
) -> int:
    """Send COMMAND_LONG ``command`` with up to seven params and wait for its ACCEPTED ACK.
    Returns MAV_RESULT_ACCEPTED; raises CommandError otherwise."""
    p = list(params) + [0.0] * (7 - len(params))
    name = _command_name(command)
    for confirmation in range(retries + 1):
        link.mav.command_long_send(link.target_system, link.target_component, command, min(confirmation, 255), *p)
        deadline = time.monotonic() + timeout_s
        while True:
            m = link.recv(max(0.0, deadline - time.monotonic()), ("COMMAND_ACK",), lambda m: m.command == command)
            if m is None:
                break
            if m.result == mavlink.MAV_RESULT_IN_PROGRESS:
                deadline = time.monotonic() + timeout_s
                continue
            if m.result != mavlink.MAV_RESULT_ACCEPTED:
                raise CommandError(name, m.result)
            return m.result
    raise CommandError(name, None, f"no COMMAND_ACK after {retries + 1} sends, {timeout_s:g} s apart")


def _said(link: Link, since_s: float, pattern=None) -> str:
    """The vehicle's STATUSTEXTs since ``since_s`` (matching ``pattern``), last ones first, joined."""
    watch = link.watch
    if watch is None:
        return ""
    texts = [t for t in watch.texts_since(since_s) if pattern is None or pattern.search(t)]
    return "; ".join(dict.fromkeys(reversed(texts)))  # newest first, no repeats


def _until(link: Link, condition, timeout_s: float) -> bool:
    """Read the link until ``condition(link.watch)`` holds (True) or ``timeout_s`` passes (False)."""
    watch = link.watch
    if watch is None:
        return True
    deadline = time.monotonic() + timeout_s
    while not condition(watch):
        if time.monotonic() >= deadline:
            return False
        link.recv(min(0.1, deadline - time.monotonic()), ("HEARTBEAT",))
    return True


def arm(link: Link, *, wait_s: float = 0.0, retry_s: float = 1.0, **kw) -> None:
    """Arm the vehicle (MAV_CMD_COMPONENT_ARM_DISARM, param1 = 1). While the vehicle refuses
    (DENIED, FAILED, TEMPORARILY_REJECTED: its pre-arm checks fail) try again every ``retry_s``
    for up to ``wait_s`` seconds; the error names what the vehicle said."""
    t0 = time.monotonic()
    while True:
        try:
            send_command(link, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, (1,), **kw)
            _until(link, lambda w: w.armed, 2.0)  # the HEARTBEAT says so a moment later
            return
        except CommandError as e:
            waited = time.monotonic() - t0
            if e.result not in _NOT_YET or waited + retry_s > wait_s:
                link.idle(0.2)  # the vehicle's reason comes just after its COMMAND_ACK
                said = _said(link, t0, _ARM_TEXT)
                raise CommandError(
                    e.command,
                    e.result,
                    (f"the vehicle said: {said}" if said else "")
                    + (f"; refused for {waited:.1f} s" if waited >= retry_s else ""),
                ) from None
            log.debug("arming refused (%s), again in %.1f s", e.result_name, retry_s)
            link.idle(retry_s)


def set_mode(link: Link, mode: str, *, confirm_s: float = 3.0, **kw) -> None:
    """Set a flight mode by name (``"AUTO"``, ``"GUIDED"``, ``"LOITER"``, ...) with
    MAV_CMD_DO_SET_MODE, numbered for the link's autopilot and vehicle (:mod:`.modes`), and wait
    up to ``confirm_s`` for the HEARTBEAT to show it (PX4 ACKs a mode it does not enter)."""
    table = modes.mode_table(link.flavour, link.mav_type)
    send_command(link, mavlink.MAV_CMD_DO_SET_MODE, table.do_set_mode_params(mode), **kw)
    if confirm_s > 0 and not _until(link, lambda w: w.mode == mode, confirm_s):
        raise CommandError(
            "MAV_CMD_DO_SET_MODE",
            mavlink.MAV_RESULT_ACCEPTED,
            f"accepted, but the vehicle stayed in {link.watch.mode} instead of {mode}",
        )


def mission_start(link: Link, **kw) -> None:
    """MAV_CMD_MISSION_START from the first item (param1 = param2 = 0; ArduPilot denies others).
    It switches the vehicle to AUTO (PX4: arms it too) wherever it was: only for the start of a
    flight, never in flight (see the module doc)."""
    send_command(link, mavlink.MAV_CMD_MISSION_START, (0, 0), **kw)


def request_telemetry(link: Link, intervals=TELEMETRY, **kw) -> dict[int, str]:
    """Ask for each (message id, interval s) with MAV_CMD_SET_MESSAGE_INTERVAL (per link, in the
    vehicle's time). Returns each id's outcome ("ACCEPTED" or the refusal): PX4 refuses it for
    MISSION_CURRENT, which it sends anyway; a refusal is not an error."""
    out = {}
    for msg_id, interval_s in intervals:
        try:
            send_command(link, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, (msg_id, int(interval_s * 1e6)), **kw)
            out[msg_id] = "ACCEPTED"
        except CommandError as e:
            out[msg_id] = e.result_name
    return out


def vehicle_home(link: Link, wait_s: float = 2.0) -> tuple[float, float, float] | None:
    """The vehicle's home (lat_deg, lon_deg, alt_m AMSL) from HOME_POSITION, asked for with
    MAV_CMD_REQUEST_MESSAGE when none has been seen; None when the vehicle does not say (ArduPilot
    before its EKF origin is set)."""
    watch = link.watch
    if watch is not None and watch.home is not None:
        return watch.home
    link.mav.command_long_send(
        link.target_system,
        link.target_component,
        mavlink.MAV_CMD_REQUEST_MESSAGE,
        0,
        mavlink.MAVLINK_MSG_ID_HOME_POSITION,
        0,
        0,
        0,
        0,
        0,
        0,
    )
    m = link.recv(wait_s, ("HOME_POSITION",))
    if m is None:
        return None
    return m.latitude / 1e7, m.longitude / 1e7, m.altitude / 1000.0


def disarm(link: Link, **kw) -> None:
    """Disarm the vehicle (MAV_CMD_COMPONENT_ARM_DISARM, param1 = 0)."""
    send_command(link, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, (0,), **kw)


def start_flight(link: Link, *, arm_wait_s: float = 0.0, before_start=None, **kw) -> list[str]:
    """Start the mission the vehicle holds from the ground, as its autopilot needs it; returns
    the steps taken. ``before_start()`` runs once armed, before MISSION_START (it may raise to
    stop: the vehicle stays armed on the ground, the caller disarms it).

    - ArduPilot: item 1 made current first (ArduPilot resumes a mission where it was);
    - ArduCopter: then GUIDED, arm, MISSION_START. Arming in AUTO is refused ("Arm: AUTO mode not
      armable" unless AUTO_OPTIONS allows it) and a copter armed in GUIDED then put in AUTO
      does not take off until MISSION_START sets auto_armed (``ArduCopter/mode_auto.cpp``,
      ``GCS_MAVLink_Copter.cpp`` handle_MAV_CMD_MISSION_START);
    - ArduPlane and other ArduPilot vehicles: arm, MISSION_START (which switches to AUTO);
    - PX4: arm (MISSION_START would arm too, but then a refusal could not be retried), then
      MISSION_START, at once: PX4 disarms an armed vehicle that does not take off;
    - a GENERIC autopilot: arm, AUTO, MISSION_START.
    """
    steps = []
    profile = link.profile
    if profile.flavour is Flavour.ARDUPILOT:
        # from the first item: with MIS_RESTART 0 ArduPilot resumes where its mission was, and a
        # copter that is past its takeoff item refuses AUTO on the ground (AP_Mission::
        # starts_with_takeoff_cmd looks from the current item)
        send_command(link, mavlink.MAV_CMD_DO_SET_MISSION_CURRENT, (1, 0), **kw)
        steps.append("current 1")
        if profile.kind is VehicleKind.COPTER:
            set_mode(link, modes.GUIDED, **kw)
            steps.append("GUIDED")
    arm(link, wait_s=arm_wait_s, **kw)
    steps.append("armed")
    if before_start is not None:
        before_start()
    if profile.flavour is Flavour.GENERIC:
        set_mode(link, modes.AUTO, confirm_s=0.0, **kw)
        steps.append("AUTO")
    mission_start(link, **kw)
    steps.append("MISSION_START")
    return steps
