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
