"""One call run beside the caller on a second core (issue 12: the paper's start planned while
the other routes are). The planning kernels are compiled without the GIL (numba ``nogil``),
so a thread runs them while the caller's Python goes on; on a machine (or CPU set) of one
core the call is made at once. Pure: no I/O; a thread a call, joined by its result.

>>> r = beside(sum, [1, 2, 3])
>>> r.result()
6
"""

from __future__ import annotations

import os
import threading


class _Done:
    """A call made at once: :meth:`result` gives its value, or raises its error, as a thread's."""

    def __init__(self, value=None, error=None):
        self._value, self._error = value, error

    def result(self):
        if self._error is not None:
            raise self._error
        return self._value


class _Running:
    """A call on its own thread: :meth:`result` waits for it and gives its value, or raises
    its error."""

    def __init__(self, fn, args, kw):
        self._box = {}
        self._thread = threading.Thread(target=self._run, args=(fn, args, kw), name="mavplan-beside", daemon=True)
        self._thread.start()

    def _run(self, fn, args, kw):
        try:
            self._box["value"] = fn(*args, **kw)
        except BaseException as e:
            self._box["error"] = e

    def result(self):
        self._thread.join()
        if "error" in self._box:
            raise self._box["error"]
        return self._box["value"]


def cores() -> int:
    """The cores this process may run on (its CPU set where the OS gives one)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # (no CPU sets on this OS)
        return os.cpu_count() or 1


def beside(fn, *args, **kw):
    """``fn(*args, **kw)`` on a thread of its own when this process has a second core, else at
    once: an object whose ``result()`` gives the value (waiting for it) or raises the error.
    (A thread a call rather than a pool: nothing outlives the caller's use of it, and a batch
    worker forked later inherits no pool whose thread is gone.)"""
    if cores() < 2:
        try:
            return _Done(fn(*args, **kw))
        except Exception as e:
            return _Done(error=e)
    return _Running(fn, args, kw)
