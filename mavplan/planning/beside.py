"""One call run beside the caller on a second core (issue 12: the paper's start planned while
the other routes are), in a helper process, or at once.

The helper is a Python process of its own (:mod:`mavplan.planning.helper`), started by
:func:`start_helper`, warm (its compiled kernels loaded) and kept for the caller's lifetime. A
thread would share the interpreter lock with the caller: the plan's Python between kernel calls
and the thread's hand the lock to and fro some 180 times a plan, so that on paper-400km the two
ran in 19-27 ms and 31-42 ms of CPU against 27 ms run in turn (docs/benchmarks.md). Two
processes run as each does alone.

:func:`beside` sends the call (a module-level function and its picklable arguments: the
planning's arrays) to the helper when it is ready and free, else makes it at once; either way
:meth:`result` gives the same value, or raises the same error. A result never collected is
dropped by the next call, a helper that dies is not used again (its calls are made at once),
and the helper ends when its caller does: it reads its socket until end of file. Pure in what
it computes: the helper runs the same function on the same arrays.

>>> r = beside(sum, [1, 2, 3])
>>> r.result()
6
"""

from __future__ import annotations

import atexit
import itertools
import os
import socket
import subprocess
import sys
import threading
import time
from multiprocessing.connection import Connection
from pathlib import Path

#: What the helper sends once its kernels are loaded.
READY = "ready"


class _Done:
    """A call made at once: :meth:`result` gives its value, or raises its error."""

    def __init__(self, value=None, error=None):
        self._value, self._error = value, error

    def result(self):
        if self._error is not None:
            raise self._error
        return self._value


def _at_once(fn, args, kw) -> _Done:
    try:
        return _Done(fn(*args, **kw))
    except Exception as e:
        return _Done(error=e)


class _Remote:
    """A call sent to the helper: :meth:`result` waits for its answer (made at once instead if
    the helper has gone)."""

    def __init__(self, helper: Helper, seq: int, call):
        self._helper, self._seq, self._call, self._done = helper, seq, call, None

    def result(self):
        if self._done is None:
            self._done = self._helper.collect(self._seq, self._call)
        return self._done.result()


class Helper:
    """The helper process and its socket (one per process that starts it)."""

    def __init__(self):
        self._lock = threading.Lock()
        self._seq = itertools.count(1)
        self._proc = self._conn = None
        self._ready = self._dead = False
        self._pending = None  # the sequence number of a call whose answer is not yet read
        self._owner = None

    @property
    def pid(self) -> int | None:
        """The helper's process id while it runs, else None."""
        proc = self._proc
        return proc.pid if proc is not None and proc.poll() is None and self._usable() else None

    def _usable(self) -> bool:
        return self._proc is not None and not self._dead and self._owner == os.getpid()

    def start(self, wait_s: float = 0.0) -> bool:
        """Start the helper (once) and wait up to ``wait_s`` seconds for it to be ready: whether
        it is."""
        with self._lock:
            if self._owner != os.getpid():  # (a fork's copy of the parent's helper is not its own)
                self._proc = self._conn = None
                self._ready = self._dead = False
                self._pending = None
            if self._proc is None and not self._dead:
                self._spawn()
            deadline = time.monotonic() + float(wait_s)
            while self._usable() and not self._ready:
                left = deadline - time.monotonic()
                if not self._poll_ready(max(0.0, left)) and left <= 0:
                    break
            return self._usable() and self._ready

    def _spawn(self) -> None:
        here, there = socket.socketpair()
        # this very package (the folder holding it first on the path), whatever the caller's
        # folder or path holds
        package = __package__ or "mavplan.planning"
        root = str(Path(__file__).resolve().parents[2])
        code = (
            "import signal, sys; signal.signal(signal.SIGINT, signal.SIG_IGN); "  # (see helper.py)
            f"sys.path.insert(0, {root!r}); from {package}.helper import serve; sys.exit(serve({there.fileno()}))"
        )
        try:
            self._proc = subprocess.Popen(
                [sys.executable, "-c", code], pass_fds=(there.fileno(),), stdin=subprocess.DEVNULL,
                stdout=subprocess.DEVNULL,
            )  # fmt: skip
        except OSError:
            here.close()
            self._dead = True
            return
        finally:
            there.close()
        self._conn = Connection(here.detach())
        self._owner = os.getpid()

    def _poll_ready(self, timeout_s: float) -> bool:
        try:
            if self._conn.poll(timeout_s):
                if self._conn.recv() == READY:
                    self._ready = True
                    return True
                self._fail()
            elif self._proc.poll() is not None:
                self._fail()
        except (EOFError, OSError):
            self._fail()
        return False

    def _fail(self) -> None:
        """The helper is gone or broken: it is not used again."""
        self._dead, self._ready = True, False
        self.stop()

    def submit(self, fn, args, kw):
        """The call sent to the helper, or None when there is none ready and free (or another
        thread is using it)."""
        if not self._lock.acquire(blocking=False):
            return None
        try:
            if not self._usable():
                return None
            if not self._ready and not self._poll_ready(0.0):
                return None
            if self._pending is not None:
                # an earlier call's answer not yet read: dropped if it is here, else the helper is busy
                try:
                    if not self._conn.poll(0.0):
                        return None
                    self._conn.recv()
                except (EOFError, OSError):
                    self._fail()
                    return None
                self._pending = None
            seq = next(self._seq)
            try:
                self._conn.send((seq, fn, args, kw))
            except (OSError, ValueError):
                self._fail()
                return None
            self._pending = seq
            return _Remote(self, seq, (fn, args, kw))
        finally:
            self._lock.release()

    def collect(self, seq: int, call) -> _Done:
        """The answer to call ``seq`` (answers to calls left uncollected are dropped); made at
        once if the helper has gone."""
        with self._lock:
            while self._usable() and self._pending == seq:
                try:
                    got, ok, value = self._conn.recv()
                except (EOFError, OSError):
                    self._fail()
                    break
                if got == seq:
                    self._pending = None
                    return _Done(value) if ok else _Done(error=value)
        return _at_once(*call)

    def stop(self) -> None:
        """End the helper (closing its socket ends it; killed if it has not gone in 2 s)."""
        conn, proc = self._conn, self._proc
        self._conn = self._proc = None
        self._ready, self._pending = False, None
        if conn is not None:
            conn.close()
        if proc is not None and self._owner == os.getpid():
            try:
                proc.wait(2.0)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(2.0)


_HELPER = Helper()
atexit.register(_HELPER.stop)


def start_helper(wait_s: float = 30.0) -> bool:
    """Start this process's helper (once; a second core) and wait up to ``wait_s`` seconds for
    its kernels to load (some 1-2 s): whether it is ready. Until it is, calls are made at once.
    On a machine (or CPU set) of one core there is no helper."""
    if cores() < 2:
        return False
    return _HELPER.start(wait_s)


def stop_helper() -> None:
    """End this process's helper (a later :func:`start_helper` does not start another)."""
    with _HELPER._lock:
        _HELPER._dead = True
        _HELPER.stop()


def helper_pid() -> int | None:
    """The process id of this process's helper while it runs, else None."""
    return _HELPER.pid


def cores() -> int:
    """The cores this process may run on (its CPU set where the OS gives one)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # (no CPU sets on this OS)
        return os.cpu_count() or 1


def beside(fn, *args, **kw):
    """``fn(*args, **kw)`` in the helper process when it is ready and free (:func:`start_helper`),
    else at once: an object whose ``result()`` gives the value (waiting for it) or raises the
    error. ``fn`` is a module-level function; it and the arguments are pickled."""
    remote = _HELPER.submit(fn, args, kw)
    return remote if remote is not None else _at_once(fn, args, kw)
