""":class:`TextEnum`: an enum whose members are their text, as ``enum.StrEnum`` (Python 3.11)
makes them: a member equals its value, prints as it, and goes into JSON as it.

>>> class Colour(TextEnum):
...     RED = "red"
>>> Colour.RED == "red", f"{Colour.RED}", str(Colour("red"))
(True, 'red', 'red')
"""

from __future__ import annotations

import enum


class TextEnum(str, enum.Enum):
    """A ``str`` enum printed as its value (see the module doc)."""

    def __str__(self) -> str:
        return self.value

    def __format__(self, spec: str) -> str:
        return format(self.value, spec)
