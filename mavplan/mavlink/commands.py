"""Vehicle commands over COMMAND_LONG, each confirmed by its COMMAND_ACK (the ground-station
side): arm, set the flight mode, start the mission.

A command is resent (with ``confirmation`` counting up, as the MAVLink command protocol asks)
every ``timeout_s`` (1 s) until its COMMAND_ACK comes, ``retries`` times (3). A final
MAV_RESULT other than ACCEPTED raises :class:`CommandError` with the result's name; no answer
at all raises it with ``result = None`` (TIMEOUT). MAV_RESULT_IN_PROGRESS keeps waiting.

>>> CommandError("MAV_CMD_COMPONENT_ARM_DISARM", 2).result_name
'MAV_RESULT_DENIED'
"""

from __future__ import annotations

import time

from ..errors import MavplanError
from . import modes
from .connection import Link, mavlink

DEFAULT_TIMEOUT_S = 1.0
DEFAULT_RETRIES = 3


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


def arm(link: Link, **kw) -> None:
    """Arm the vehicle (MAV_CMD_COMPONENT_ARM_DISARM, param1 = 1)."""
    send_command(link, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, (1,), **kw)


def set_mode(link: Link, mode: str, **kw) -> None:
    """Set a flight mode by name (``"AUTO"``, ``"RTL"``, ``"LOITER"``, ...) with
    MAV_CMD_DO_SET_MODE, numbered for the link's flavour (:mod:`.modes`)."""
    table = modes.mode_table(link.flavour, link.mav_type)
    send_command(link, mavlink.MAV_CMD_DO_SET_MODE, table.do_set_mode_params(mode), **kw)


def mission_start(link: Link, first_seq: int = 0, **kw) -> None:
    """Start the mission (MAV_CMD_MISSION_START; ``first_seq`` 0 means from the vehicle's
    first item)."""
    send_command(link, mavlink.MAV_CMD_MISSION_START, (first_seq, 0), **kw)


def arm_and_start(link: Link, **kw) -> None:
    """Arm, switch to AUTO and start the mission: what a ground station's "Start mission" does."""
    arm(link, **kw)
    set_mode(link, modes.AUTO, **kw)
    mission_start(link, **kw)
