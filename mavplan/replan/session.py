"""Everything one flight needs, opened and closed together: the vehicle (the embedded simulated
one when no connection string is given, on a free loopback port), the vehicle link, the
optional ``--threats`` link, signing, the event log and the :class:`~.loop.Replanner`.

Use::

    with FlySession(scenario, speedup=200) as fs:
        result = fs.replanner.run()
"""

from __future__ import annotations

from ..mavlink import dialect
from ..mavlink.connection import open_link, parse_connection
from ..sim.vehicle import SimVehicle
from .events import EventLog, status_line
from .loop import Replanner
from .options import FlightResult, FlyOptions
from .threat_link import ThreatLink


class FlySession:
    """Opens on ``__enter__`` (or :meth:`open`), closes everything it opened on exit.

    ``connect``: the vehicle's connection string, or None for the embedded SimVehicle
    (``speedup``, ``flavour``, ``sim_kw`` go to it); ``sitl``: instead, a real autopilot's SITL
    (:mod:`mavplan.sim.sitl`, not yet started) that the session starts, flies and stops.
    ``threats``: connection string of the threats link, or None. ``signing_key``: 32 bytes or
    None. ``events``: an EventLog (one without a file is made when None). ``status``: a callable
    taking a line for the operator.
    """

    def __init__(
        self,
        scenario,
        *,
        connect: str | None = None,
        threats: str | None = None,
        signing_key: bytes | None = None,
        events: EventLog | None = None,
        options: FlyOptions | None = None,
        speedup: float = 100.0,
        flavour: str = "ardupilot",
        sim_kw: dict | None = None,
        sitl=None,
        connect_timeout_s: float = 10.0,
        status=None,
        mission_plan=None,
    ):
        if connect is not None:
            parse_connection(connect, "--connect")
        if threats is not None:
            parse_connection(threats, "--threats")
        self.scenario = scenario
        self.connect = connect
        self.threats = threats
        self.signing_key = signing_key
        self.events = events or EventLog()
        self.options = options or FlyOptions()
        self.speedup = speedup
        self.flavour = flavour
        self.sim_kw = dict(sim_kw or {})
        self.connect_timeout_s = connect_timeout_s
        self.status = status
        self.mission_plan = mission_plan  # an existing mission to fly (:mod:`.mission_plan`), or None
        self.sim: SimVehicle | None = None
        self.sitl = sitl
        self.link = None
        self.threat_link: ThreatLink | None = None
        self.replanner: Replanner | None = None

    def open(self) -> FlySession:
        try:
            connect = self.connect
            if self.sitl is not None:
                connect = self.sitl.start().connect_string
            elif connect is None:
                from ..geo import enu_km_to_geodetic

                lat, lon = enu_km_to_geodetic(*self.scenario.route.start_km, self.scenario.origin)
                kw = {
                    "position_period_s": 0.05,
                    "home": (float(lat), float(lon), self.scenario.origin.alt_m),
                    **self.sim_kw,
                }
                self.sim = SimVehicle(
                    "udpin:127.0.0.1:0", flavour=self.flavour, speedup=self.speedup, signing_key=self.signing_key, **kw
                ).start()
                connect = self.sim.connect_string
            # the mavplan dialect, so THREAT messages on the vehicle link are decoded too
            self.link = open_link(
                connect,
                timeout_s=self.connect_timeout_s,
                dialect=dialect.load(),
                signing_key=self.signing_key,
                field_name="--connect",
            )
            if self.threats is not None:
                self.threat_link = ThreatLink(
                    self.threats, signing_key=self.signing_key, flavour=self.link.flavour
                ).start()
            if self.status is not None:
                self.events.listen(self._status)
            self.replanner = Replanner(
                self.scenario,
                self.link,
                events=self.events,
                threat_link=self.threat_link,
                vehicle=self.sim,
                options=self.options,
                mission_plan=self.mission_plan,
            )
            self.events.emit(
                "connected",
                vehicle=connect,
                flavour=self.link.flavour,
                embedded=self.sim is not None,
                sitl=self.sitl.name if self.sitl is not None else None,
                threats_link=self.threats,
                threats_address=(self.threat_link.connect_string if self.threat_link else None),
                signing=self.signing_key is not None,
            )
        except BaseException:
            self.close()
            raise
        return self

    def _status(self, e: dict) -> None:
        line = status_line(e)
        if line is not None:
            self.status(line)

    def fly(self) -> FlightResult:
        return self.replanner.run()

    def close(self) -> None:
        if self.replanner is not None:
            self.replanner.inbox.detach()
        if self.threat_link is not None:
            self.threat_link.stop()
        if self.link is not None:
            self.link.close()
        if self.sim is not None:
            self.sim.stop()
        if self.sitl is not None:
            self.sitl.stop()
        self.events.close()

    def __enter__(self) -> FlySession:
        return self.open()

    def __exit__(self, *exc) -> None:
        self.close()
