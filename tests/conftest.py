"""Shared test fixtures: the planner's kernels are compiled (or loaded from numba's cache) once
for the whole run, before the first test and outside its timeout; every test, whatever it
starts, must leave no mavplan worker thread (simulated vehicle, lossy relay, threats link,
scripted peer) running behind it."""

from __future__ import annotations

import threading
import time

import pytest

WORKER_PREFIXES = ("SimVehicle", "LossyRelay", "ThreatLink", "Scripted")


def pytest_sessionstart(session):
    from mavplan.planning.pipeline import warm_up

    warm_up()


@pytest.fixture(autouse=True)
def no_leftover_threads():
    before = set(threading.enumerate())
    yield
    deadline = time.monotonic() + 2.0
    while True:
        left = [
            t for t in threading.enumerate() if t not in before and t.is_alive() and t.name.startswith(WORKER_PREFIXES)
        ]
        if not left:
            return
        if time.monotonic() >= deadline:
            pytest.fail(f"threads left behind: {[t.name for t in left]}")
        time.sleep(0.02)
