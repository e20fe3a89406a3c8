"""The flying plan and how a replan splices into it (pure: no I/O, no clock).

A :class:`FlyingPlan` is the mission the vehicle holds and where its route waypoints are: the
route (km, ENU) and the sequence number of each route point's NAV_WAYPOINT (the start has none:
it is the home item or the takeoff point). Units: km of the scenario's ENU frame.

Splicing (:func:`splice`): a replan from the vehicle's present position P to the goal gives a
route [P, w1, ..., goal]. The new mission keeps the items of the old one before index ``k``
(home, takeoff, speed and the waypoints already flown, unchanged), then has w1 ... goal and the
final action. ``k`` is the vehicle's current item when that is a route waypoint, so the item the
vehicle is flying to when the new mission commits is already w1 (the vehicle keeps its current
index on a new mission, as ArduPilot does): it goes on to w1 and never turns back to an old
waypoint, even before MISSION_SET_CURRENT confirms it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..mission.builder import build_mission
from ..mission.items import MISSION, Mission


@dataclass(frozen=True)
class FlyingPlan:
    """The mission on the vehicle and its route: ``route_km`` (N, 2) start to goal,
    ``wp_seq`` (N-1,) the mission seq of route points 1..N-1 (goal last), ``first_wp_seq``
    the seq of the first route waypoint of the original layout (after home/takeoff/speed)."""

    mission: Mission
    route_km: np.ndarray
    wp_seq: np.ndarray
    first_wp_seq: int

    @property
    def goal_seq(self) -> int:
        return int(self.wp_seq[-1])

    def remaining_km(self, position_km, current_seq: int) -> np.ndarray:
        """The route still to fly from ``position_km`` when the vehicle flies to ``current_seq``:
        the position, then every route waypoint from the current one to the goal."""
        ahead = self.route_km[1:][self.wp_seq >= int(current_seq)]
        return np.vstack([np.asarray(position_km, dtype=float).reshape(1, 2), ahead])


def _layout_prefix(mission: Mission, n_route: int) -> int:
    """Items before the first route waypoint in a mission built by build_mission."""
    return len(mission) - (n_route - 1) - 1


def initial_plan(route_km, scenario, flavour: str) -> FlyingPlan:
    """The FlyingPlan of the first mission, built from ``route_km`` in ``flavour``'s layout."""
    r = np.asarray(route_km, dtype=float)
    mission = build_mission(r, scenario, flavour)
    k = _layout_prefix(mission, len(r))
    return FlyingPlan(mission, r, np.arange(k, k + len(r) - 1), k)


def splice(plan: FlyingPlan, new_route_km, current_seq: int, scenario, flavour: str) -> tuple[FlyingPlan, int]:
    """The new FlyingPlan with ``new_route_km`` ([P, w1, ..., goal]) from item
    ``k = max(current_seq, first_wp_seq)`` on, and ``k``: the seq of w1, the item to make current.
    The route kept for the record is the old route up to k, then the new points after P."""
    new = np.asarray(new_route_km, dtype=float)
    k = max(int(current_seq), plan.first_wp_seq)
    built = build_mission(new, scenario.with_start(tuple(new[0])), flavour)
    tail = built.items[_layout_prefix(built, len(new)) :]  # w1 ... goal, final action
    items = list(plan.mission.items[:k]) + list(tail)
    mission = Mission.renumbered(items, MISSION)
    kept = plan.wp_seq < k
    route = np.vstack([plan.route_km[:1], plan.route_km[1:][kept], new[1:]])
    wp_seq = np.concatenate([plan.wp_seq[kept], np.arange(k, k + len(new) - 1)])
    return FlyingPlan(mission, route, wp_seq, plan.first_wp_seq), k
