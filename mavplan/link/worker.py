"""A loop in a daemon thread of its own, with the socket it owns: the shape the simulated
vehicle, the lossy relay and the replanner's threats link share.

A subclass sets ``self._stop = threading.Event()`` and ``self._conn`` (or overrides
:meth:`_close` for other sockets), opens its sockets in ``start`` and then calls
:meth:`_spawn`; its ``_run`` loops until ``self._stop`` is set. :meth:`stop` joins the thread
and closes what it holds, so nothing is left behind; ``with`` starts and stops it.
"""

from __future__ import annotations

import threading

from .connection import Endpoint


def peer_connect_string(endpoint: Endpoint, address: tuple[str, int] | None) -> str:
    """The connection string a peer on this machine uses to reach ``endpoint``, bound at
    ``address`` (a ``udpin``/``tcpin`` on port 0 is reached at the port it got).

    >>> from mavplan.link.connection import parse_connection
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

    def _spawn(self, name: str) -> None:
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        self._thread.start()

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
