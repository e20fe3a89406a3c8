"""A loop in a daemon thread of its own, with the socket it owns: the shape the simulated
vehicle, the lossy relay and the replanner's threats link share.

A subclass sets ``self._stop = threading.Event()`` and ``self._conn`` (or overrides
:meth:`_close` for other sockets), opens its sockets in ``start`` and then calls
:meth:`_spawn`; its ``_run`` loops until ``self._stop`` is set. :meth:`stop` joins the thread
and closes what it holds, so nothing is left behind; ``with`` starts and stops it. Should
``_run`` ever raise, the thread ends with the exception in :attr:`ThreadWorker.error` (and
logged): :attr:`ThreadWorker.running` is then False, which is how an owner notices.
:class:`EndpointWorker` adds the reading side of an endpoint that answers as a vehicle: no
message ends its loop (:mod:`.handler_errors`).
"""

from __future__ import annotations

import logging
import select
import socket
import threading
import time

from .connection import Endpoint
from .handler_errors import HandlerErrors, recv_guarded

log = logging.getLogger(__name__)


def peer_connect_string(endpoint: Endpoint, address: tuple[str, int] | None) -> str:
    """The connection string a peer on this machine uses to reach ``endpoint``, bound at
    ``address`` (a ``udpin``/``tcpin`` on port 0 is reached at the port it got).

    >>> from mavplan.mavlink.connection import parse_connection
    >>> peer_connect_string(parse_connection("udpin:127.0.0.1:0"), ("127.0.0.1", 40123))
    'udpout:127.0.0.1:40123'
    """
    host, port = address or (endpoint.host, endpoint.port)
    kind = {"udpin": "udpout", "udpout": "udpin", "tcpin": "tcp"}.get(endpoint.kind, endpoint.kind)
    return f"{kind}:{host}:{port}"


class ThreadWorker:
    """See the module doc."""

    _thread: threading.Thread | None = None
    _conn = None
    #: the exception that ended the thread, if one did
    error: BaseException | None = None

    def _spawn(self, name: str) -> None:
        self._stop.clear()
        self.error = None
        self._thread = threading.Thread(target=self._main, name=name, daemon=True)
        self._thread.start()

    def _main(self) -> None:
        try:
            self._run()
        except BaseException as e:  # reported through .error and .running
            self.error = e
            log.error("%s stopped: %s: %s", threading.current_thread().name, type(e).__name__, e, exc_info=e)

    @property
    def running(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    def stop(self, timeout_s: float = 5.0) -> None:
        """Stop the thread, wait for it (at most ``timeout_s``) and close its sockets."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout_s)
            self._thread = None
        self._close()

    def _close(self) -> None:
        if self._conn is not None:
            try:
                self._conn.close()
            except OSError:  # pragma: no cover
                pass
            self._conn = None

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()


class EndpointWorker(ThreadWorker):
    """A :class:`ThreadWorker` that answers on one pymavlink connection as a vehicle does (the
    simulated vehicle, the threats link). :meth:`_read_all` hands every waiting message to
    ``self._handle(m)`` and greets a new ground station at once with ``self._send_heartbeat()``;
    on ``tcpin`` a client that went away is dropped so that the next one is accepted
    (pymavlink's tcpin does not notice). An exception raised while a message is read or handled
    is counted in :attr:`handler_errors` and logged once per kind; the loop goes on. A subclass
    sets ``self.endpoint`` (an Endpoint) and defines ``_handle`` and ``_send_heartbeat``."""

    _known_clients = 0
    _handler_errors: HandlerErrors | None = None

    @property
    def handler_errors(self) -> HandlerErrors:
        """The errors of message handlers caught in this loop (:class:`~.handler_errors.HandlerErrors`)."""
        if self._handler_errors is None:
            self._handler_errors = HandlerErrors(f"{type(self).__name__}[{self.endpoint.device_string()}]")
        return self._handler_errors

    def _read_all(self, conn, limit: int = 1000) -> None:
        if self.endpoint.kind == "tcpin":
            self._tcp_eof_check(conn)
        errors = self.handler_errors
        for _ in range(limit):
            try:
                m = recv_guarded(conn, errors)
            except OSError:
                break
            if m is None:
                break
            errors.call(self._handle, m)
        if self.endpoint.kind == "tcpin":
            clients = 0 if getattr(conn, "port", None) is None else 1
        else:
            clients = len(getattr(conn, "clients", ()) or ())
        if clients > self._known_clients:
            self._send_heartbeat()
        self._known_clients = clients

    def _tcp_eof_check(self, conn) -> None:
        port = getattr(conn, "port", None)
        if port is None:
            return
        try:
            r, _, _ = select.select([port], [], [], 0)
            if r and port.recv(1, socket.MSG_PEEK) == b"":
                raise ConnectionResetError
        except (OSError, ValueError):
            try:
                port.close()
            except OSError:  # pragma: no cover
                pass
            conn.port = None
            conn.fd = conn.listen.fileno()
            self._known_clients = 0

    @staticmethod
    def _wait(conn, timeout_s: float) -> None:
        """Sleep until the connection has data or ``timeout_s`` has passed."""
        try:
            select.select([conn.fd], [], [], timeout_s)
        except (OSError, ValueError):
            time.sleep(timeout_s)
