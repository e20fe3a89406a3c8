"""Atomic file writes: write a temp file in the target's folder, fsync, then rename over it.

A reader (or a crash) sees either the old file or the whole new one, never a part. A write
that fails (the folder gone, the disk full) leaves the old file as it was, no temporary file
behind, and raises :class:`mavplan.errors.MavplanError` naming the path (exit code 1: the CLI
checks output paths before it starts, so this is a failure at run time).
"""

from __future__ import annotations

import os
import stat
import tempfile
from pathlib import Path

from .errors import MavplanError


def write_atomic(path: str | Path, data: str | bytes, encoding: str = "utf-8") -> Path:
    """Write ``data`` to ``path`` atomically; returns the path. Text is written as ``encoding``."""
    p = Path(path)
    payload = data.encode(encoding) if isinstance(data, str) else data
    try:
        return _write(p, payload)
    except OSError as e:
        raise MavplanError(f"cannot write {str(p)!r}: {e.strerror or e}") from None


def _write(p: Path, payload: bytes) -> Path:
    fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", suffix=".tmp", dir=p.parent if str(p.parent) else ".")
    try:
        os.fchmod(fd, _mode_for(p))  # mkstemp makes 0600; give the file the mode a plain open() would
        with os.fdopen(fd, "wb") as f:
            f.write(payload)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, p)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise
    return p


def _mode_for(p: Path) -> int:
    """The replaced file's permission bits, or 0666 less the umask for a new file."""
    try:
        return stat.S_IMODE(os.stat(p).st_mode)
    except OSError:
        mask = os.umask(0o022)
        os.umask(mask)
        return 0o666 & ~mask
