"""Flying an existing mission (``mavplan fly MISSION.plan --threats-from FILE``): the mission as the
first upload, and replans that change only what ``mavplan improve`` would (:mod:`.improve`).

The part flown with replanning runs from the route's first item to its last (or the
``from_seq``/``to_seq`` given); its fixed items are the items with a position that are not plain
NAV_WAYPOINTs (takeoff, loiter, land, ...). A replan from the vehicle's position P, flying to item
``cur``, plans from P to the first fixed item at or after ``cur`` (or the part's last item): the
plain waypoints before it are replaced by the new route, the items without a position between
them keep their order and place along it (:func:`.improve.section_items`), and every item from the
fixed item on is unchanged. The route after that item is part of the comparison (the new route
must be better over the whole remaining part). Units: km of the threat set's ENU frame.
"""

from __future__ import annotations

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from ..mission.builder import drop_home
from ..mission.flavour import Flavour
from ..mission.items import MISSION, Mission, MissionItem
from ..mission.legs import has_position
from .improve import part_of, positions_km, section_items, sections_of
from .splice import FlyingPlan


class ExistingPlan:
    """``mission``: file layout (home at seq 0); ``origin``: the ENU frame of the threats."""

    def __init__(self, mission: Mission, origin, from_seq: int | None = None, to_seq: int | None = None):
        self.origin = origin
        self.mission = mission
        self.part = part_of(mission, origin, from_seq, to_seq)
        self.home_z = float(mission[0].z) if mission[0].is_global else 0.0
        sections_of(
            mission, positions_km(mission, origin), *self.part, self.home_z
        )  # bad altitudes: now, not in flight
        self._shift = 0

    def start_goal_km(self) -> tuple[np.ndarray, np.ndarray]:
        pos = positions_km(self.mission, self.origin)
        return pos[self.part[0]], pos[self.part[1]]

    def initial(self, flavour) -> FlyingPlan:
        """The mission in ``flavour``'s layout (PX4: without home) and its route."""
        if Flavour.parse(flavour) is Flavour.PX4:
            self._shift = 1
            mission = drop_home(self.mission)
        else:
            mission = self.mission
        return self._plan_of(mission, self.part[1] - self._shift)

    def _plan_of(self, mission: Mission, to_seq: int) -> FlyingPlan:
        """The FlyingPlan of ``mission`` whose part ends at item ``to_seq``."""
        a = self.part[0] - self._shift
        seqs, pts = [], []
        pos = positions_km(mission, self.origin) if self._shift == 0 else self._positions(mission)
        for s in sorted(pos):
            if a <= s <= to_seq:
                if pts and np.allclose(pts[-1], pos[s], atol=1e-9):
                    seqs[-1] = s
                    continue
                seqs.append(s)
                pts.append(pos[s])
        route = np.array(pts if len(pts) > 1 else [pos[a], pos[to_seq]])
        wp = np.array(seqs[1:] if len(seqs) > 1 else [to_seq])
        return FlyingPlan(mission, route, wp, int(wp[0]))

    def _positions(self, mission: Mission) -> dict[int, np.ndarray]:
        """Positions by seq of a mission without home (PX4): every item of the route's kind."""
        home = MissionItem(0, mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_CMD_NAV_WAYPOINT)  # no position: not counted
        shifted = Mission.renumbered([home, *mission.items], MISSION)
        return {s - 1: p for s, p in positions_km(shifted, self.origin).items() if s > 0}

    def _fixed(self, mission: Mission, s: int) -> bool:
        it = mission[s]
        return has_position(it) and it.command != mavlink.MAV_CMD_NAV_WAYPOINT

    def target(self, plan: FlyingPlan, current_seq: int) -> tuple[int, np.ndarray, np.ndarray]:
        """(seq of the item the replan ends at, its km, the route after it in km)."""
        k = max(int(current_seq), plan.first_wp_seq)
        end = next((s for s in range(k, plan.goal_seq) if self._fixed(plan.mission, s)), plan.goal_seq)
        at = plan.route_km[1:][plan.wp_seq == end]
        end_km = at[0] if len(at) else plan.route_km[-1]
        return end, end_km, plan.route_km[1:][plan.wp_seq > end]

    def splice(self, plan: FlyingPlan, new_route_km, current_seq: int) -> tuple[FlyingPlan, int]:
        """The new FlyingPlan with ``new_route_km`` ([P, ..., the target item]) in place of the
        waypoints from ``k = max(current_seq, first_wp_seq)`` to the target; and ``k``."""
        m = plan.mission
        k = max(int(current_seq), plan.first_wp_seq)
        end, _end_km, _tail = self.target(plan, current_seq)
        new = np.asarray(new_route_km, dtype=float)
        pos = dict(zip((int(s) for s in plan.wp_seq), plan.route_km[1:]))
        pos.update(self._positions(m) if self._shift else positions_km(m, self.origin))
        cur = m[k]
        start = MissionItem(-1, cur.frame if cur.is_global else m[end].frame, mavlink.MAV_CMD_NAV_WAYPOINT, z=cur.z)
        middle = section_items(m.items[k:end], start, new[0], m[end], pos, new, self.origin, self.home_z)
        items = list(m.items[:k]) + middle + list(m.items[end:])
        to_seq = plan.goal_seq + len(middle) - (end - k)
        return self._plan_of(Mission.renumbered(items, MISSION), to_seq), k
