"""Reading mission files as text and JSON: the errors every reader gives the same way.

A file that cannot be read, is not UTF-8, is not JSON (line and column named) or nests too
deeply ("malformed JSON (nesting too deep)") becomes a :class:`~mavplan.errors.MissionFileError`
naming the file; an error about a field inside it is prefixed with the file's name.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

from ..errors import MissionFileError


def read_text(path: str | Path) -> str:
    """The file's text (UTF-8); MissionFileError naming the file when it cannot be read."""
    p = Path(path)
    try:
        return p.read_text(encoding="utf-8", errors="strict")
    except UnicodeDecodeError:
        raise MissionFileError(str(p), None, "not UTF-8 text") from None
    except OSError as e:
        raise MissionFileError(str(p), None, f"cannot read file: {e.strerror or e}") from None


def parse_json(text: str, source: str, from_dict: Callable[[Any, str], Any]):
    """``from_dict(root, source)`` of the JSON document ``text``; MissionFileError naming
    ``source`` (and the line and column) for malformed JSON, and prefixing ``source`` to the
    field of an error ``from_dict`` raises."""
    try:
        root = json.loads(text, parse_int=_json_int)
    except json.JSONDecodeError as e:
        raise MissionFileError(
            f"{source}: line {e.lineno} column {e.colno}", None, f"malformed JSON: {e.msg}"
        ) from None
    except RecursionError:
        raise MissionFileError(source, None, "malformed JSON (nesting too deep)") from None
    except ValueError as e:  # what the int hook refuses
        raise MissionFileError(source, None, f"malformed JSON: {e}") from None
    try:
        return from_dict(root, source)
    except MissionFileError as e:
        if e.field.startswith(source):
            raise
        raise MissionFileError(f"{source}: {e.field}", e.value, e.problem) from None
    except RecursionError:
        raise MissionFileError(source, None, "malformed (nesting too deep)") from None


def _json_int(text: str):
    """JSON integers: beyond 18 digits as floats, which the readers then refuse as out of range
    or not integers (Python refuses to convert integers of thousands of digits at all)."""
    return int(text) if len(text.lstrip("-")) <= 18 else float(text)
