"""No message ends a receive loop: an exception raised while a message is read or handled is
caught, counted by kind and logged once per kind, and the loop goes on (``docs/link.md``,
"Robustness").

:class:`HandlerErrors` is the counter one loop keeps (the simulated vehicle's, the threats
link's, a ground-station :class:`~.connection.Link`'s). :meth:`HandlerErrors.call` runs a
handler, :meth:`HandlerErrors.hook` wraps a pymavlink message hook, and :func:`recv_guarded`
reads the next message as ``conn.recv_msg()`` does, except that an exception raised in
pymavlink's parser or in a message hook is recorded and the message is passed on as a BAD_DATA
(which every loop skips) instead of ending the loop. Socket errors (OSError) are not handlers'
errors: they still reach the caller.

A kind is (message type, exception type); the first of each kind is logged at WARNING (with
its traceback at DEBUG), later ones only counted, so a flood of bad packets cannot flood the
log. At most :data:`MAX_KINDS` kinds are kept; beyond that they are counted in ``total`` only.
"""

from __future__ import annotations

import logging
import threading
from collections import Counter

from pymavlink.dialects.v20 import common as mavlink

log = logging.getLogger(__name__)

#: How many kinds of error are counted one by one (the rest only in the total).
MAX_KINDS = 256


class HandlerErrors:
    """The errors of one receive loop, named ``where`` in the log (see the module doc).

    ``total``: every error recorded; ``counts``: by kind, ``(message type, exception type)``;
    ``last``: a line about the last one. Thread-safe."""

    def __init__(self, where: str, logger: logging.Logger = log):
        self.where = where
        self.logger = logger
        self.total = 0
        self.counts: Counter = Counter()
        self.last: str | None = None
        self._lock = threading.Lock()

    def record(self, exc: BaseException, msg=None) -> None:
        """Count ``exc``, raised while reading or handling ``msg`` (None if unknown)."""
        mtype = _type_of(msg)
        kind = (mtype, type(exc).__name__)
        line = f"{mtype}: {type(exc).__name__}: {exc}"
        with self._lock:
            self.total += 1
            self.last = line
            first = kind not in self.counts
            if first and len(self.counts) >= MAX_KINDS:
                return
            self.counts[kind] += 1
        if first:
            self.logger.warning(
                "%s: handling a %s message raised %s: %s (logged once per kind, counted; the loop goes on)",
                self.where,
                mtype,
                type(exc).__name__,
                exc,
                exc_info=self.logger.isEnabledFor(logging.DEBUG),
            )

    def call(self, handler, msg, *args):
        """``handler(msg, *args)``; an exception is recorded (then None is returned)."""
        try:
            return handler(msg, *args)
        except Exception as e:
            self.record(e, msg)
            return None

    def hook(self, fn):
        """A pymavlink message hook ``fn(conn, msg)`` whose exceptions are recorded."""

        def guarded(conn, msg):
            try:
                fn(conn, msg)
            except Exception as e:
                self.record(e, msg)

        return guarded

    def as_dict(self) -> dict:
        """For reports: ``{"total": n, "kinds": {"MSG_TYPE ExceptionType": n, ...}}``."""
        with self._lock:
            return {"total": self.total, "kinds": {f"{m} {e}": n for (m, e), n in sorted(self.counts.items())}}


def _type_of(msg) -> str:
    try:
        return msg.get_type() if msg is not None else "(unknown)"
    except Exception:  # pragma: no cover - anything without a usable get_type
        return type(msg).__name__


#: Messages pymavlink keeps per name in its tables, without bound: PARAM_VALUE (``param_state``)
#: and the instance messages keyed by a 10-character name. mavplan reads neither table.
_NAMED = frozenset({"PARAM_VALUE", "NAMED_VALUE_FLOAT", "NAMED_VALUE_INT", "DEBUG_VECT"})


def recv_guarded(conn, errors: HandlerErrors):
    """``conn.recv_msg()``: the next message, or None when nothing is waiting. An exception
    other than OSError (raised in the parser or a message hook) is recorded in ``errors`` and a
    BAD_DATA message is returned in place of the message, so the caller reads on. What pymavlink
    keeps of the messages in :data:`_NAMED` is forgotten at once: a flood of random names would
    otherwise grow its tables without bound."""
    try:
        m = conn.recv_msg()
    except OSError:
        raise
    except Exception as e:
        errors.record(e)
        return mavlink.MAVLink_bad_data(b"", f"mavplan: {type(e).__name__}: {e}")
    if m is not None and m.get_type() in _NAMED:
        _forget(conn, m)
    return m


def _forget(conn, m) -> None:
    src = (m.get_srcSystem(), m.get_srcComponent())
    try:
        if m.get_type() == "PARAM_VALUE":
            state = conn.param_state.get(src)
            if state is not None:
                state.params.clear()
        else:
            conn.sysid_state[src[0]].messages.pop(m.get_type(), None)
    except (AttributeError, KeyError):  # pragma: no cover - another pymavlink's tables
        pass
