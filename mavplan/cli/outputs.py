"""The files a command writes, checked before it does any work (``-o``, ``--plot``, ``--events``,
``download -o``, convert's ``OUT``), so that bad output paths fail at once with exit code 2 and
never after a plan, a transfer or a whole flight.

A path is accepted when its suffix is one the command writes, it is not a folder, and its
folder exists and takes a new file (probed by creating and removing a temporary file there, as
the atomic write will: this also catches read-only file systems and a root user's full disk
quota, which permission bits do not show). Several outputs are all checked before the first is
written.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Iterable
from pathlib import Path

from ..errors import InputError

#: What ``mavplan fly --events`` writes: JSON Lines.
EVENT_SUFFIXES = (".jsonl", ".ndjson")


def check_output(path: str | os.PathLike, option: str, suffixes: Iterable[str], what: str = "the file") -> Path:
    """``path`` as a Path when a file of one of ``suffixes`` can be written there; InputError
    naming ``option`` and the path otherwise."""
    p = Path(path)
    allowed = tuple(suffixes)
    s = p.suffix.lower()
    if s not in allowed:
        raise InputError(
            option, str(path), f"unknown suffix {s or '(none)'!r}: {what} is written as one of {', '.join(allowed)}"
        )
    if p.is_dir():
        raise InputError(option, str(path), "is a folder, not a file")
    folder = p.parent
    if not folder.exists():
        raise InputError(option, str(path), f"its folder {str(folder)!r} does not exist")
    if not folder.is_dir():
        raise InputError(option, str(path), f"{str(folder)!r} is not a folder")
    try:
        fd, probe = tempfile.mkstemp(prefix=f".{p.name}.", suffix=".check", dir=folder)
    except OSError as e:
        raise InputError(option, str(path), f"its folder {str(folder)!r} is not writable ({e.strerror or e})") from None
    os.close(fd)
    os.unlink(probe)
    return p


def check_outputs(outputs: Iterable[tuple[str | os.PathLike, str, Iterable[str]]]) -> list[Path]:
    """:func:`check_output` of every ``(path, option, suffixes)``, all before anything is written."""
    return [check_output(path, option, suffixes) for path, option, suffixes in outputs]


def check_plot(path: str | os.PathLike, option: str = "--plot") -> Path:
    """A figure path: matplotlib installed (else exit 2 naming ``option``) and a suffix it can
    write here (:func:`mavplan.plot.plot_suffixes`)."""
    from ..plot import plot_suffixes, pyplot

    pyplot()
    return check_output(path, option, plot_suffixes(), "a figure")


def check_events(path: str | os.PathLike, option: str = "--events") -> Path:
    return check_output(path, option, EVENT_SUFFIXES, "the event log")
