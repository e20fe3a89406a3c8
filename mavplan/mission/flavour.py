"""The autopilot flavour a mission is laid out for and a link talks to: :class:`Flavour`.

ArduPilot keeps home at seq 0 of its MISSION; PX4 has no home item; any other autopilot
(GENERIC) is given a file's items as they are (``docs/conventions.md``, "On the link").
The flavour comes from HEARTBEAT.autopilot (:meth:`Flavour.of_autopilot`).

>>> Flavour.parse("PX4")
<Flavour.PX4: 'px4'>
>>> Flavour.of_autopilot(3), f"{Flavour.ARDUPILOT}"
(<Flavour.ARDUPILOT: 'ardupilot'>, 'ardupilot')
"""

from __future__ import annotations

from pymavlink.dialects.v20 import common as mavlink

from ..enums import TextEnum
from ..errors import InputError


class Flavour(TextEnum):
    """An autopilot flavour; compares equal to its name in lower case (``"px4"``)."""

    ARDUPILOT = "ardupilot"
    PX4 = "px4"
    GENERIC = "generic"

    @classmethod
    def parse(
        cls, value: Flavour | str, field_name: str = "flavour", allowed: tuple[Flavour, ...] | None = None
    ) -> Flavour:
        """The member named ``value`` (any case); InputError naming ``field_name`` otherwise
        (or when it is not one of ``allowed``)."""
        allowed = allowed or tuple(cls)
        try:
            f = cls(str(value).strip().lower())
        except ValueError:
            f = None
        if f not in allowed:
            raise InputError(field_name, value, f"must be one of {', '.join(a.value for a in allowed)}")
        return f

    @classmethod
    def of_autopilot(cls, autopilot: int) -> Flavour:
        """The flavour of a HEARTBEAT ``autopilot`` value (MAV_AUTOPILOT)."""
        return _BY_AUTOPILOT.get(int(autopilot), cls.GENERIC)

    @property
    def autopilot(self) -> int:
        """The HEARTBEAT ``autopilot`` value (MAV_AUTOPILOT) a vehicle of this flavour sends."""
        return _AUTOPILOT[self]

    @property
    def has_home_item(self) -> bool:
        """True when a vehicle of this flavour is given home at seq 0 of its MISSION (ArduPilot;
        a GENERIC autopilot gets the file's items as they are, home included)."""
        return self is not Flavour.PX4

    @property
    def layout(self) -> Flavour:
        """The mission layout a scenario is built in for this flavour: PX4's for PX4, ArduPilot's
        otherwise (``docs/conventions.md``)."""
        return Flavour.PX4 if self is Flavour.PX4 else Flavour.ARDUPILOT


_AUTOPILOT = {
    Flavour.ARDUPILOT: mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA,
    Flavour.PX4: mavlink.MAV_AUTOPILOT_PX4,
    Flavour.GENERIC: mavlink.MAV_AUTOPILOT_GENERIC,
}
_BY_AUTOPILOT = {mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA: Flavour.ARDUPILOT, mavlink.MAV_AUTOPILOT_PX4: Flavour.PX4}
#: The flavours a mission can be laid out in (files, ``plan --flavour``, the simulated vehicle).
LAYOUTS = (Flavour.ARDUPILOT, Flavour.PX4)
#: Their names, as the command line takes them.
LAYOUT_NAMES = tuple(f.value for f in LAYOUTS)
