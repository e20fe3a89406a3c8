"""How a flight is flown (:class:`FlyOptions`) and what it gave (:class:`FlightResult`)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..planning.options import PlanOptions


@dataclass
class FlyOptions:
    """How to fly. ``replan``: replan on threat changes (False: threats are taken and logged
    but the first mission is flown as it is, for comparison). ``timeout_s``: wall-clock bound
    on the flight. ``link_lost_s``: silence of the autopilot that is logged as ``link_lost``.
    ``tolerance_km``: routes closer than this are the same (None: 0.2 % of the
    area's longer side, at least 0.1 km). ``retry_s``/``retry_max_s``: upload retry backoff.
    ``feed``: keyword arguments for ThreatFeed (rate limits, coalescing). ``arm_wait_s``: how
    long to keep trying to arm while the vehicle's pre-arm checks fail; ``ready_wait_s``: how long
    to keep trying the first upload while the vehicle is not ready for one; ``home_tolerance_m``:
    how far the vehicle's home may be from the route's start."""

    replan: bool = True
    timeout_s: float = 600.0
    tolerance_km: float | None = None
    retry_s: float = 0.25
    retry_max_s: float = 4.0
    poll_s: float = 0.01
    link_lost_s: float = 3.0
    plan: PlanOptions = field(default_factory=PlanOptions)
    feed: dict = field(default_factory=dict)
    transfer: dict = field(default_factory=lambda: {"timeout_s": 0.5, "retries": 4})
    arm_wait_s: float = 120.0
    ready_wait_s: float = 30.0
    home_tolerance_m: float = 100.0


@dataclass
class FlightResult:
    """The outcome: ``summary`` is the summary event; ``track_km`` the flown track; ``routes``
    (label, route_km) of every mission uploaded; ``threats`` the final threat set."""

    summary: dict
    track_km: np.ndarray
    routes: list
    threats: tuple
    goal_reached: bool
