"""Threat reports from the link, checked and turned into threats of the scenario's ENU frame.

Two kinds of input (``docs/threats.md``):

* a THREAT message of the mavplan dialect (:mod:`mavplan.mavlink.dialect`): :meth:`ThreatValidator.threat_message`
  gives a :class:`ThreatUpdate` (add, update, remove, clear) or a :class:`Rejected`;
* the items of a FENCE upload: each MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION is a threat at the
  circle's centre with ``sigma_km = sigma_from_exclusion_radius_km(radius_km, pk_max=1.0)``,
  the inverse of the ``.plan`` export's circle at DEFAULT_FENCE_PK (0.05): the kill
  probability falls to 0.05 on the circle. :meth:`ThreatValidator.fence_items` gives the
  :class:`FenceThreat` s and a :class:`Rejected` for every other item.

A report is refused, with a reason code and a message naming the field and value, when a
number is NaN or infinite (``not_finite``), out of its range (``out_of_range``: latitude
outside [-90, 90] deg, longitude outside [-180, 180] deg, sigma not in (0, max_sigma_km],
pk_max not in (0, 1], a fence radius not in (0, max_radius_km]), the position lies more than
``margin_km`` outside the scenario area (``outside_area``), the action is unknown
(``unknown_action``), the message is addressed to another system (``not_for_us``), or a
fence item is not an exclusion circle (``not_exclusion_circle``) or not in a global frame
(``bad_frame``).

Positions: THREAT and fence items carry latitude/longitude in degE7 (WGS84); the conversion
to (east_km, north_km) is ``to_enu_km(lat_deg, lon_deg)``, by default
:func:`mavplan.geo.geodetic_to_enu_km` about the scenario's origin. It must accept floats and
numpy arrays. This module does no I/O and keeps no state beyond its limits.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..enums import TextEnum
from ..mission.items import GLOBAL_FRAMES
from ..planning.scenario import Area, Threat
from ..planning.threat_model import DEFAULT_FENCE_PK, sigma_from_exclusion_radius_km

#: MAVPLAN_THREAT_ACTION values (as in ``mavplan/mavlink/dialects/mavplan.xml``) and their names here.
ACTIONS = {1: "add", 2: "update", 3: "remove", 4: "clear"}
#: MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION.
CMD_FENCE_CIRCLE_EXCLUSION = 5004
#: Peak kill probability given to a fence circle's threat.
FENCE_PK_MAX = 1.0


class Reason(TextEnum):
    """Why a threat report was refused. The validator's (:class:`Rejected`): NOT_FINITE ...
    BAD_FRAME; the feed's: RATE_LIMITED (shed before any check), and the store's, STALE (older
    than what it holds) and FULL (no room); the signing check's are
    :class:`mavplan.mavlink.signing.SigningVerdict`."""

    NOT_FINITE = "not_finite"
    OUT_OF_RANGE = "out_of_range"
    OUTSIDE_AREA = "outside_area"
    UNKNOWN_ACTION = "unknown_action"
    NOT_FOR_US = "not_for_us"
    NOT_EXCLUSION_CIRCLE = "not_exclusion_circle"
    BAD_FRAME = "bad_frame"
    RATE_LIMITED = "rate_limited"
    STALE = "stale"
    FULL = "full"


#: Every reason code a :class:`Rejected` may carry.
REASONS = (
    Reason.NOT_FINITE,
    Reason.OUT_OF_RANGE,
    Reason.OUTSIDE_AREA,
    Reason.UNKNOWN_ACTION,
    Reason.NOT_FOR_US,
    Reason.NOT_EXCLUSION_CIRCLE,
    Reason.BAD_FRAME,
)

ToEnu = Callable[[Any, Any], tuple[Any, Any]]


@dataclass(frozen=True)
class ThreatUpdate:
    """One checked THREAT message.

    ``action``: ``add``, ``update``, ``remove`` or ``clear``. ``threat``: the threat in km of the
    ENU frame, id set (add and update only). ``source``: (system id, component id) of the
    sender. ``time_usec``: the message's timestamp (0: none).
    """

    action: str
    threat_id: int | None
    threat: Threat | None
    source: tuple[int, int]
    time_usec: int = 0


@dataclass(frozen=True)
class FenceThreat:
    """One exclusion circle of a fence upload as a threat: ``seq`` is its item's sequence number,
    ``radius_km`` its radius, ``threat`` the threat (id None)."""

    seq: int
    radius_km: float
    threat: Threat


@dataclass(frozen=True)
class Rejected:
    """A report refused: ``reason`` (one of :data:`REASONS`), the ``field`` and ``value`` at
    fault, ``detail`` (a sentence for the operator), and who sent it."""

    reason: Reason
    field: str
    value: Any
    detail: str
    source: tuple[int, int] | None = None
    threat_id: int | None = None
    seq: int | None = None

    def __str__(self) -> str:
        shown = "" if self.value is None else f" (got {self.value!r})"
        return f"{self.field}: {self.detail}{shown}"


def _is_finite(v) -> bool:
    try:
        return math.isfinite(float(v))
    except (TypeError, ValueError):
        return False


def default_to_enu_km(origin) -> ToEnu:
    """``(lat_deg, lon_deg) -> (east_km, north_km)`` about ``origin`` with :mod:`mavplan.geo`."""
    from ..geo import geodetic_to_enu_km

    def to_enu_km(lat_deg, lon_deg):
        return geodetic_to_enu_km(lat_deg, lon_deg, origin)

    return to_enu_km


class ThreatValidator:
    """Checks threat reports against the scenario's area and limits and converts their positions.

    ``area``: the scenario's area (km). ``to_enu_km``: see the module docstring.
    ``margin_km``: how far outside the area a threat may lie (default: the area's longer side,
    at least 50 km; a threat farther out cannot matter to a route inside it).
    ``max_sigma_km`` (default: twice the longer side, at least 100 km) and ``max_radius_km``
    (default: the fence radius of that sigma) bound sizes. ``own_system``/``own_component``: the
    planner's ids; a THREAT addressed (target_system/target_component non-zero) to other ids is
    refused. None accepts any target.
    """

    def __init__(
        self,
        area: Area,
        to_enu_km: ToEnu,
        margin_km: float | None = None,
        max_sigma_km: float | None = None,
        max_radius_km: float | None = None,
        own_system: int | None = None,
        own_component: int | None = None,
        fence_level: float = DEFAULT_FENCE_PK,
        fence_pk_max: float = FENCE_PK_MAX,
    ):
        side = max(area.x_km[1] - area.x_km[0], area.y_km[1] - area.y_km[0])
        self.area = area
        self.to_enu_km = to_enu_km
        self.margin_km = float(max(50.0, side) if margin_km is None else margin_km)
        self.max_sigma_km = float(max(100.0, 2.0 * side) if max_sigma_km is None else max_sigma_km)
        if not fence_pk_max > fence_level:
            raise ValueError("fence_pk_max must exceed fence_level")
        self.fence_level = float(fence_level)
        self.fence_pk_max = float(fence_pk_max)
        self.max_radius_km = float(
            self.max_sigma_km * math.sqrt(2.0 * math.log(fence_pk_max / fence_level))
            if max_radius_km is None
            else max_radius_km
        )
        self.own_system = own_system
        self.own_component = own_component

    @classmethod
    def for_scenario(cls, scenario, to_enu_km: ToEnu | None = None, **kwargs) -> ThreatValidator:
        """A validator for ``scenario``'s area, converting about its origin unless told otherwise."""
        return cls(scenario.area, to_enu_km or default_to_enu_km(scenario.origin), **kwargs)

    # ------------------------------------------------------------------ helpers

    def distance_outside_km(self, x_km: float, y_km: float) -> float:
        """Distance (km) from (x, y) to the area rectangle; 0 inside."""
        a = self.area
        dx = max(a.x_km[0] - x_km, 0.0, x_km - a.x_km[1])
        dy = max(a.y_km[0] - y_km, 0.0, y_km - a.y_km[1])
        return math.hypot(dx, dy)

    def _position(self, lat_e7, lon_e7, where: str, **who):
        """(x_km, y_km) of a degE7 position, or a Rejected."""
        for name, v, lim in (("lat", lat_e7, 90), ("lon", lon_e7, 180)):
            if not _is_finite(v):
                return Rejected(Reason.NOT_FINITE, f"{where}.{name}", v, "must be a finite number", **who)
            if abs(float(v)) > lim * 1e7:
                return Rejected(
                    Reason.OUT_OF_RANGE, f"{where}.{name}", v, f"must be within [-{lim}e7, {lim}e7] degE7", **who
                )
        try:
            x, y = self.to_enu_km(float(lat_e7) / 1e7, float(lon_e7) / 1e7)
            x, y = float(x), float(y)
        except Exception as e:
            return Rejected(
                Reason.OUTSIDE_AREA,
                f"{where}.lat/lon",
                (lat_e7, lon_e7),
                f"cannot be placed in the scenario's frame ({e})",
                **who,
            )
        return self._inside(x, y, (lat_e7, lon_e7), where, **who)

    def _inside(self, x, y, value, where, **who):
        if not (math.isfinite(x) and math.isfinite(y)):
            return Rejected(
                Reason.OUTSIDE_AREA, f"{where}.lat/lon", value, "cannot be placed in the scenario's frame", **who
            )
        out = self.distance_outside_km(x, y)
        if out > self.margin_km:
            return Rejected(
                Reason.OUTSIDE_AREA,
                f"{where}.lat/lon",
                value,
                f"lies {out:.1f} km outside the scenario area (at most {self.margin_km:g} km "
                f"allowed), at x={x:.1f} km, y={y:.1f} km",
                **who,
            )
        return x, y

    # ------------------------------------------------------------------ THREAT

    def threat_message(self, msg, own: tuple[int, int] | None = None) -> ThreatUpdate | Rejected:
        """Check a decoded THREAT message (pymavlink's object, or anything with its fields and
        ``get_srcSystem()``/``get_srcComponent()``). ``own``: the planner's (system, component)
        on the link the message came in on, in place of ``own_system``/``own_component``."""
        source = (int(msg.get_srcSystem()), int(msg.get_srcComponent()))
        tid = int(msg.threat_id)
        who = {"source": source, "threat_id": tid}
        ids = own if own is not None else (self.own_system, self.own_component)
        for name, mine in zip(("target_system", "target_component"), ids):
            target = int(getattr(msg, name, 0) or 0)
            if mine is not None and target not in (0, mine):
                return Rejected(
                    Reason.NOT_FOR_US,
                    f"THREAT.{name}",
                    target,
                    f"names another planner (this one is {mine} on that link)",
                    **who,
                )
        action = ACTIONS.get(int(msg.action))
        if action is None:
            return Rejected(
                Reason.UNKNOWN_ACTION,
                "THREAT.action",
                int(msg.action),
                f"must be one of {', '.join(f'{k} ({v})' for k, v in ACTIONS.items())}",
                **who,
            )
        time_usec = int(msg.time_usec)
        if action == "clear":
            return ThreatUpdate("clear", None, None, source, time_usec)
        if action == "remove":
            return ThreatUpdate("remove", tid, None, source, time_usec)
        sigma_m, pk = msg.sigma, msg.pk_max
        for name, v in (("sigma", sigma_m), ("pk_max", pk)):
            if not _is_finite(v):
                return Rejected(Reason.NOT_FINITE, f"THREAT.{name}", v, "must be a finite number", **who)
        sigma_km = float(sigma_m) / 1000.0
        if not 0.0 < sigma_km <= self.max_sigma_km:
            return Rejected(
                Reason.OUT_OF_RANGE,
                "THREAT.sigma",
                float(sigma_m),
                f"must be > 0 and <= {self.max_sigma_km * 1000.0:g} m",
                **who,
            )
        pk = float(pk)
        if not 0.0 < pk <= 1.0:
            return Rejected(Reason.OUT_OF_RANGE, "THREAT.pk_max", pk, "must be > 0 and <= 1", **who)
        pos = self._position(msg.lat, msg.lon, "THREAT", **who)
        if isinstance(pos, Rejected):
            return pos
        x, y = pos
        return ThreatUpdate(action, tid, Threat(x, y, sigma_km, pk, tid), source, time_usec)

    # ------------------------------------------------------------------ FENCE

    def fence_items(
        self, items: Iterable, source: tuple[int, int] | None = None
    ) -> tuple[list[FenceThreat], list[Rejected]]:
        """The exclusion circles of a fence upload as threats, and a Rejected for every other item.

        ``items``: :class:`mavplan.mission.items.MissionItem` s (or MISSION_ITEM_INT messages) of the
        FENCE mission type: ``param1`` the radius in m, ``x``/``y`` the centre in degE7, a global
        frame (GLOBAL, GLOBAL_INT, GLOBAL_RELATIVE_ALT(_INT), GLOBAL_TERRAIN_ALT(_INT)).
        Positions are converted in one vectorised call.
        """
        circles: list[tuple[int, float, int, int]] = []
        rejected: list[Rejected] = []
        for i, it in enumerate(items):
            seq = int(getattr(it, "seq", i))
            where = f"fence[{seq}]"
            who = {"source": source, "seq": seq}
            if int(it.command) != CMD_FENCE_CIRCLE_EXCLUSION:
                rejected.append(
                    Rejected(
                        Reason.NOT_EXCLUSION_CIRCLE,
                        f"{where}.command",
                        int(it.command),
                        "is not MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION (5004); only exclusion circles become threats",
                        **who,
                    )
                )
                continue
            if int(it.frame) not in GLOBAL_FRAMES:
                rejected.append(
                    Rejected(
                        Reason.BAD_FRAME,
                        f"{where}.frame",
                        int(it.frame),
                        "must be a global frame (latitude/longitude in degE7)",
                        **who,
                    )
                )
                continue
            radius_m = it.param1
            if not _is_finite(radius_m):
                rejected.append(
                    Rejected(Reason.NOT_FINITE, f"{where}.param1", radius_m, "radius must be finite", **who)
                )
                continue
            radius_km = float(radius_m) / 1000.0
            if not 0.0 < radius_km <= self.max_radius_km:
                rejected.append(
                    Rejected(
                        Reason.OUT_OF_RANGE,
                        f"{where}.param1",
                        float(radius_m),
                        f"radius must be > 0 and <= {self.max_radius_km * 1000.0:g} m",
                        **who,
                    )
                )
                continue
            bad = None
            for name, v, lim in (("x", it.x, 90), ("y", it.y, 180)):
                if not _is_finite(v):
                    bad = Rejected(Reason.NOT_FINITE, f"{where}.{name}", v, "must be a finite number", **who)
                elif abs(float(v)) > lim * 1e7:
                    bad = Rejected(
                        Reason.OUT_OF_RANGE, f"{where}.{name}", v, f"must be within [-{lim}e7, {lim}e7] degE7", **who
                    )
                if bad:
                    break
            if bad:
                rejected.append(bad)
                continue
            circles.append((seq, radius_km, int(it.x), int(it.y)))
        if not circles:
            return [], rejected
        lat = np.array([c[2] for c in circles], dtype=float) / 1e7
        lon = np.array([c[3] for c in circles], dtype=float) / 1e7
        try:
            xs, ys = self.to_enu_km(lat, lon)
            xs = np.broadcast_to(np.asarray(xs, dtype=float), lat.shape)
            ys = np.broadcast_to(np.asarray(ys, dtype=float), lat.shape)
        except Exception:
            xs = ys = None
        sigmas = sigma_from_exclusion_radius_km(np.array([c[1] for c in circles]), self.fence_pk_max, self.fence_level)
        out: list[FenceThreat] = []
        for k, (seq, radius_km, xe7, ye7) in enumerate(circles):
            who = {"source": source, "seq": seq}
            if xs is None:
                pos = self._position(xe7, ye7, f"fence[{seq}]", **who)
            else:
                pos = self._inside(float(xs[k]), float(ys[k]), (xe7, ye7), f"fence[{seq}]", **who)
            if isinstance(pos, Rejected):
                rejected.append(pos)
                continue
            out.append(FenceThreat(seq, radius_km, Threat(pos[0], pos[1], float(sigmas[k]), self.fence_pk_max, None)))
        rejected.sort(key=lambda r: r.seq if r.seq is not None else -1)
        return out, rejected
