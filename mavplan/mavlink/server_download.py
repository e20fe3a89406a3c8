"""The download side of the vehicle's mission protocol (MISSION_REQUEST_LIST, MISSION_REQUEST_INT
and the legacy MISSION_REQUEST), as a part of :class:`~.mission_server.MissionServer` that uses
its state: ArduPilot's stateless downloads (each request read from storage, item 0 of a MISSION
the vehicle's home) or PX4's one open download (:class:`~.server_rules.OneTransfer`). Mission
types other than MISSION, FENCE and RALLY never get here (``MissionServer.handle``).
"""

from __future__ import annotations

from dataclasses import replace

from pymavlink.dialects.v20 import common as mavlink

from ..mission.items import MISSION, Mission, MissionItem
from ..mission.wire import item_float_fields, item_int_fields
from .mission_store import Download


class DownloadSide:
    """See the module doc."""

    def _item_at(self, mission: Mission, seq: int) -> MissionItem | None:
        if self.rules.home_at_seq0 and mission.mission_type == MISSION and seq == 0:
            home = self.home_item()
            if home is None:
                home = MissionItem(0, mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_CMD_NAV_WAYPOINT)
            return replace(home, seq=0, current=0, autocontinue=1)
        return mission[seq] if seq < len(mission) else None

    def _on_request_list(self, m, sender, now) -> None:
        mt = getattr(m, "mission_type", MISSION)
        if not self.rules.one_transfer and mt in self._uploads:
            return self._deny(sender, mt)
        if self.rules.one_transfer and self._busy_list(mt, sender):
            return
        if not self.deviations.take_list(mt):
            return
        d = Download(self.store.get(mt), now, sender)
        if self.rules.one_transfer:
            self._sendlist = (mt, d)
            self._done = (sender, mt, 0)
        else:
            self._downloads[(sender, mt)] = d
        self.stats.downloads += 1
        self.mav.mission_count_send(sender[0], sender[1], len(d.mission), mt)

    def _on_request(self, m, sender, now) -> None:
        mt = getattr(m, "mission_type", MISSION)
        seq = m.seq
        if self.rules.one_transfer:
            d = self._one_request(mt, seq, sender, now)
            if d is None:
                return
        else:
            if mt in self._uploads:
                return self._deny(sender, mt)
            d = self._downloads.get((sender, mt))
            if d is None:
                d = self._downloads[(sender, mt)] = Download(self.store.get(mt), now, sender)
            d.mission = self.store.get(mt)  # ArduPilot reads its storage at each request
            d.last_rx = now
        how = self.deviations.read(seq, d)
        if how == "ignore":
            return
        if how == "error":
            if self.rules.one_transfer:
                self._sendlist = None  # PX4 goes idle whenever it answers a download with an error
            return self._ack(sender, self.deviations.fail_result, mt)
        if isinstance(how, int):
            seq = min(how, max(len(d.mission) - 1, 0))
        it = self._item_at(d.mission, seq)
        if it is None:
            return self._ack(sender, mavlink.MAV_MISSION_INVALID_SEQUENCE, mt)
        if m.get_type() == "MISSION_REQUEST":
            if self.rules.home_at_seq0 and seq == 0:
                self.text(mavlink.MAV_SEVERITY_WARNING, "got MISSION_REQUEST; use MISSION_REQUEST_INT!")
            self.mav.mission_item_send(sender[0], sender[1], *item_float_fields(it))
        else:
            self.mav.mission_item_int_send(sender[0], sender[1], *item_int_fields(it))
