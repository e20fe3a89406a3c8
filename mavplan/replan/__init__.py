"""Live replanning: ``mavplan fly``. The one place where the planner and the link meet.

One module, one job:

- :mod:`.loop` -- the replan loop (:class:`Replanner`): plan, upload, follow, replan on threats;
- :mod:`.splice` -- the flying plan, and how a new route splices into the mission (pure);
- :mod:`.vehicle_link` -- the vehicle link (dialect, signing), the embedded vehicle, the Inbox
  that follows telemetry and queues THREAT messages;
- :mod:`.intake` -- threat reports from both links into the threat feed, each logged;
- :mod:`.threat_link` -- the ``--threats`` link, where mavplan answers as a vehicle (FENCE);
- :mod:`.track` -- the flown track and its survivability;
- :mod:`.events` -- the JSON-lines event log and the operator's status lines;
- :mod:`.session` -- opens and closes everything one flight needs;
- :mod:`.plot` -- the figure of a flight.

Documented in ``docs/fly.md``.
"""

from .events import EventLog
from .loop import Replanner
from .options import FlightResult, FlyOptions
from .session import FlySession

__all__ = ["EventLog", "FlightResult", "FlyOptions", "FlySession", "Replanner"]
