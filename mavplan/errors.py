"""The error types of mavplan. Every error a user can cause derives from MavplanError.

The CLI turns a MavplanError into a one-line message and exit code 2 (usage and input
errors) or 1 (link and runtime failures), never a traceback.
"""

from __future__ import annotations


class MavplanError(Exception):
    """Base of every error mavplan raises on purpose."""

    exit_code = 1


class PlanningError(MavplanError, ValueError):
    """The planning core was given arguments it cannot plan with (a bad option, mismatched
    arrays, an index out of range). A ValueError too, so code that catches ValueError keeps
    working; exit code 2: it is bad input, not a failure of the run."""

    exit_code = 2


class InputError(MavplanError):
    """Bad input from the user: a file, a field or a command-line value.

    ``field`` names where the problem is (``threats[3].sigma_km``, ``line 7``) and
    ``value`` is the offending value (or None when there is none to show).
    """

    exit_code = 2

    def __init__(self, field: str, value: object, problem: str):
        self.field = field
        self.value = value
        self.problem = problem
        shown = "" if value is None else f" (got {shown_value(value)})"
        super().__init__(f"{field}: {problem}{shown}")


#: The longest value an error message shows (a value from a file may be anything).
MAX_SHOWN = 120


def shown_value(value: object) -> str:
    """``repr(value)``, cut to :data:`MAX_SHOWN` characters; a value too deeply nested to show
    is said to be so.

    >>> shown_value("x" * 200)[-5:], shown_value(1.5)
    ('xx...', '1.5')
    """
    try:
        text = repr(value)
    except RecursionError:
        return f"a {type(value).__name__} nested too deeply to show"
    return text if len(text) <= MAX_SHOWN else text[: MAX_SHOWN - 3] + "..."


class ScenarioError(InputError):
    """A scenario file that cannot be used as given."""


class MissionFileError(InputError):
    """A mission file (.waypoints, .plan, .geojson) that cannot be read."""


class GeodesyError(InputError):
    """An invalid geodetic origin or coordinate."""
