"""Helpers the tests share: waiting on a condition instead of sleeping a fixed time."""

from __future__ import annotations

import time


def wait_until(condition, timeout_s: float = 5.0, poll_s: float = 0.005, what: str = "the condition"):
    """Poll ``condition()`` until it returns a true value (returned), at most ``timeout_s``;
    AssertionError naming ``what`` otherwise."""
    deadline = time.monotonic() + timeout_s
    while True:
        value = condition()
        if value:
            return value
        if time.monotonic() >= deadline:
            raise AssertionError(f"{what} did not hold within {timeout_s:g} s")
        time.sleep(poll_s)


def small_scenario_toml(name: str, threat: bool = True) -> str:
    """The 30 km scenario the fly tests use: a 24 km route east along y = 15 km at 500 m and
    30 m/s, and (``threat``) one threat south of it (10, 3) km, sigma 1.5 km, pk_max 0.5."""
    text = f"""
name = "{name}"
[origin]
lat_deg = 36.0
lon_deg = 127.0
[area]
x_km = [0.0, 30.0]
y_km = [0.0, 30.0]
[route]
start_km = [3.0, 15.0]
goal_km = [27.0, 15.0]
altitude_m = 500.0
speed_m_s = 30.0
"""
    if threat:
        text += "[[threats]]\nx_km = 10.0\ny_km = 3.0\nsigma_km = 1.5\npk_max = 0.5\n"
    return text
