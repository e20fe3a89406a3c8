"""QGC WPL 110 ``.waypoints`` files, as Mission Planner, MAVProxy (``wp load``/``wp save``) and
pymavlink's ``mavwp.MAVWPLoader`` read and write them.

Layout: the header line ``QGC WPL 110``, then one item a line, 12 tab-separated columns::

    seq  current  frame  command  param1  param2  param3  param4  x/lat  y/lon  z/alt  autocontinue

Line 2 (seq 0) is the home position. Latitude/longitude are written in degrees with 8
decimals, which holds degE7 exactly (mavwp's own writer keeps 6, about 11 cm); params and
altitude with the shortest decimal that reads back to the same float (never exponent
notation). Local frames carry metres, other non-global frames the raw x/y.

Reading accepts what mavwp accepts (blank lines and ``#`` comment lines are skipped; columns
may be separated by any whitespace; Mission Planner's home line with command 0 is read as
NAV_WAYPOINT) and checks each line: 12 columns, integers where integers belong, finite
positions within range, sequence numbers 0, 1, 2, ... in order. A bad line raises
:class:`mavplan.errors.MissionFileError` naming the file and line number.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from ..atomic import write_atomic
from ..errors import MissionFileError
from ..mission.items import MISSION, Mission, MissionItem
from .model import MissionFile, check_item_numbers, position_from_file, position_to_file, wire_float
from .textio import read_text

HEADER = "QGC WPL 110"
_FLOAT_COLUMNS = ("param1", "param2", "param3", "param4", "z (altitude)")
_FLOAT_COLUMN_NUMBERS = (5, 6, 7, 8, 11)


def _num(v: float) -> str:
    """Shortest positional decimal that reads back as the same float ('50.0', '-1.0', 'nan')."""
    v = float(v)
    if not math.isfinite(v):
        return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf")
    return np.format_float_positional(v, unique=True, trim="0")


def format_waypoints(mission: Mission) -> str:
    """The text of a ``.waypoints`` file for ``mission`` (file layout: home at seq 0)."""
    lines = [HEADER]
    for it in mission.items:
        x, y = position_to_file(it)
        if it.is_global:
            xs, ys = f"{x:.8f}", f"{y:.8f}"
        else:
            xs, ys = _num(x), _num(y)
        lines.append(
            "\t".join(
                [
                    str(it.seq),
                    str(it.current),
                    str(it.frame),
                    str(it.command),
                    _num(it.param1),
                    _num(it.param2),
                    _num(it.param3),
                    _num(it.param4),
                    xs,
                    ys,
                    _num(it.z),
                    str(it.autocontinue),
                ]
            )
        )
    return "\n".join(lines) + "\n"


def write_waypoints(path: str | Path, mf: MissionFile | Mission) -> Path:
    """Write a ``.waypoints`` file atomically. Only the mission is kept (the format has no fence)."""
    mission = mf.mission if isinstance(mf, MissionFile) else mf
    if mission.mission_type != MISSION:
        raise MissionFileError(str(path), None, "a .waypoints file holds MISSION items only")
    return write_atomic(path, format_waypoints(mission))


def parse_waypoints(text: str, source: str = "<text>") -> MissionFile:
    """Parse the text of a ``.waypoints`` file; ``source`` names it in errors."""
    lines = text.splitlines()
    if lines and lines[0].startswith("\ufeff"):
        lines[0] = lines[0][1:]
    if not lines or lines[0].strip() != HEADER:
        got = lines[0].strip() if lines else ""
        raise MissionFileError(
            f"{source}: line 1", got[:40] or None, f"not a QGC WPL 110 file (the first line must be '{HEADER}')"
        )
    items = []
    for lineno, raw in enumerate(lines[1:], start=2):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        where = f"{source}: line {lineno}"
        cols = raw.rstrip("\r\n").split("\t")
        if len(cols) != 12:
            cols = line.split()
        if len(cols) != 12:
            raise MissionFileError(where, None, f"expected 12 tab-separated columns, found {len(cols)}")
        try:
            seq, current, frame, command = (int(c) for c in cols[0:4])
            autocontinue = int(cols[11])
        except ValueError:
            raise MissionFileError(
                where, None, "columns 1-4 and 12 (seq, current, frame, command, autocontinue) must be integers"
            ) from None
        try:
            p1, p2, p3, p4, p5, p6, p7 = (float(c) for c in cols[4:11])
        except ValueError:
            raise MissionFileError(where, None, "columns 5-11 (param1-4, x, y, z) must be numbers") from None
        if seq != len(items):
            raise MissionFileError(where, seq, f"sequence number out of order (expected {len(items)})")
        check_item_numbers(frame, command, current, autocontinue, where)
        if command == 0 and seq == 0:  # Mission Planner's home line
            command = mavlink.MAV_CMD_NAV_WAYPOINT
        if math.isinf(p7):
            raise MissionFileError(where, p7, "altitude must be finite")
        for col, (name, v) in enumerate(zip(_FLOAT_COLUMNS, (p1, p2, p3, p4, p7))):
            wire_float(v, f"{where}: {name} (column {_FLOAT_COLUMN_NUMBERS[col]})")
        x, y = position_from_file(frame, p5, p6, where)
        items.append(
            MissionItem(
                seq=seq,
                frame=frame,
                command=command,
                current=current,
                autocontinue=autocontinue,
                param1=p1,
                param2=p2,
                param3=p3,
                param4=p4,
                x=x,
                y=y,
                z=p7,
            )
        )
    return MissionFile(mission=Mission(tuple(items), MISSION), flavour=None)


def read_waypoints(path: str | Path) -> MissionFile:
    """Read a ``.waypoints`` file (see :func:`parse_waypoints`)."""
    return parse_waypoints(read_text(path), str(path))
