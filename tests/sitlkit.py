"""The real autopilots for the tests: ArduPilot SITL (``$ARDUPILOT_SITL_DIR``: arducopter,
arduplane, default_params/) and PX4 SITL with SIH (``$PX4_SITL_DIR``: bin/px4, etc/), started
in a scratch folder at a home, with a link to them, and stopped by PID whatever happens.

Without the variable the tests skip, naming it; with it set, a missing or failing binary fails
them (``.ci/run`` sets both where the SITLs are). How to build them: ``docs/sitl.md``.
"""

from __future__ import annotations

import contextlib
import os
from pathlib import Path

import pytest

from mavplan.geo import enu_km_to_geodetic
from mavplan.mavlink.connection import open_link
from mavplan.planning.scenario import load_scenario
from mavplan.sim.sitl import ARDUPILOT_ENV, PX4_ENV, ArduPilotSitl, Px4Sitl

ROOT = Path(__file__).resolve().parent.parent
SHORT = load_scenario(ROOT / "missions" / "sitl-2km.toml")
#: Speeds these tests run the SITLs at (each needs one core at its top speed, README of the builds).
SPEED = {"arducopter": 40.0, "arduplane": 60.0, "px4": 10.0}
#: ArduPilot SITL's default home, CMAC (lat, lon, alt m AMSL, heading deg).
CMAC = (-35.363262, 149.165237, 584.0, 353.0)


def ardupilot_binary(name: str) -> Path:
    base = os.environ.get(ARDUPILOT_ENV)
    if not base:
        pytest.skip(f"set {ARDUPILOT_ENV} to a folder with ArduPilot SITL's arducopter, arduplane, default_params/")
    p = Path(base) / name
    if not p.is_file():
        pytest.fail(f"{ARDUPILOT_ENV}={base} has no {name}")
    return p


def px4_folder() -> Path:
    base = os.environ.get(PX4_ENV)
    if not base:
        pytest.skip(f"set {PX4_ENV} to a PX4 SITL folder with bin/px4 and etc/")
    if not (Path(base) / "bin" / "px4").is_file():
        pytest.fail(f"{PX4_ENV}={base} has no bin/px4")
    return Path(base)


def start_of(scenario=SHORT) -> tuple[float, float, float, float]:
    """The route's start as a SITL home (lat, lon, alt m AMSL = the origin's, heading 0)."""
    lat, lon = enu_km_to_geodetic(*scenario.route.start_km, scenario.origin)
    return float(lat), float(lon), float(scenario.origin.alt_m), 0.0


def ardupilot_sitl(name: str, home=None, speedup: float | None = None) -> ArduPilotSitl:
    return ArduPilotSitl(ardupilot_binary(name), home=home or start_of(), speedup=speedup or SPEED[name])


def px4_sitl(model: str = "sihsim_quadx", home=None, speed: float | None = None) -> Px4Sitl:
    return Px4Sitl(px4_folder(), home=(home or start_of())[:3], model=model, speed=speed or SPEED["px4"])


@contextlib.contextmanager
def linked(sitl, **link_kw):
    """``(sitl, link)``: the SITL started and a link open to it; both closed and stopped on exit."""
    link = None
    try:
        sitl.start()
        link = open_link(sitl.connect_string, timeout_s=30.0, **link_kw)
        yield sitl, link
    finally:
        if link is not None:
            link.close()
        sitl.stop()
        assert sitl.proc is None
