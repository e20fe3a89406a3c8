"""A seeded lossy UDP relay between a ground station and a vehicle, on 127.0.0.1 only.

The ground station sends to the relay's address (``udpout:127.0.0.1:PORT``, see
:attr:`LossyRelay.connect_string`); the relay forwards each datagram to the vehicle's UDP
address (a ``udpin`` vehicle) from a socket of its own, and the vehicle's answers back to the
last ground-station address it heard. Each direction has its own :class:`Impairment`: a
datagram (one MAVLink message, as pymavlink sends them) is dropped with probability ``loss``,
else sent twice with probability ``duplicate``; each copy waits ``delay_s`` plus a uniform
``jitter_s`` and, with probability ``reorder``, ``reorder_delay_s`` more, so later datagrams
overtake it. Each direction draws from its own ``random.Random`` seeded from ``seed``, so a run
is repeatable as far as the arrival order is.

Runs in a thread: :meth:`start` / :meth:`stop` (joins the thread and closes both sockets).
"""

from __future__ import annotations

import heapq
import ipaddress
import random
import select
import socket
import threading
import time
from dataclasses import dataclass, field

from ..errors import InputError
from ..mavlink.worker import ThreadWorker


@dataclass(frozen=True)
class Impairment:
    """What one direction of the relay does to datagrams (probabilities in [0, 1], times in s)."""

    loss: float = 0.0
    duplicate: float = 0.0
    reorder: float = 0.0
    delay_s: float = 0.0
    jitter_s: float = 0.0
    reorder_delay_s: float = 0.02

    def __post_init__(self):
        for name in ("loss", "duplicate", "reorder"):
            v = getattr(self, name)
            if not 0.0 <= v <= 1.0:
                raise InputError(name, v, "must be a probability in [0, 1]")
        for name in ("delay_s", "jitter_s", "reorder_delay_s"):
            v = getattr(self, name)
            if not 0.0 <= v <= 60.0:
                raise InputError(name, v, "must be in [0, 60] s")


@dataclass
class DirectionStats:
    received: int = 0
    dropped: int = 0
    duplicated: int = 0
    reordered: int = 0
    sent: int = 0


@dataclass
class RelayStats:
    up: DirectionStats = field(default_factory=DirectionStats)  # ground station -> vehicle
    down: DirectionStats = field(default_factory=DirectionStats)  # vehicle -> ground station


def _loopback(host: str, what: str) -> str:
    try:
        ok = host == "localhost" or ipaddress.ip_address(host).is_loopback
    except ValueError:
        ok = False
    if not ok:
        raise InputError(what, host, "the relay works on loopback addresses only (127.0.0.1)")
    return "127.0.0.1" if host == "localhost" else host


class LossyRelay(ThreadWorker):
    """Relay between ground stations sending to ``listen`` and the vehicle at ``upstream``.

    ``upstream``: the vehicle's (host, port); ``up``: impairment from the ground station to
    the vehicle; ``down``: from the vehicle to the ground station; ``seed``: the RNG seed.
    """

    def __init__(
        self,
        upstream: tuple[str, int],
        *,
        listen: tuple[str, int] = ("127.0.0.1", 0),
        up: Impairment = Impairment(),
        down: Impairment = Impairment(),
        seed: int = 0,
    ):
        self.upstream = (_loopback(upstream[0], "upstream"), int(upstream[1]))
        self.listen = (_loopback(listen[0], "listen"), int(listen[1]))
        self.up, self.down = up, down
        self.seed = seed
        self._rng_up = random.Random(f"{seed}:up")
        self._rng_down = random.Random(f"{seed}:down")
        self.stats = RelayStats()
        self._front = self._back = None
        self._client = None
        self._queue: list = []
        self._counter = 0
        self._stop = threading.Event()
        self.address: tuple[str, int] | None = None

    @property
    def connect_string(self) -> str:
        return f"udpout:{self.address[0]}:{self.address[1]}"

    def start(self) -> LossyRelay:
        self._front = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._back = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self._front.bind(self.listen)
            self._back.bind((self.listen[0], 0))
        except OSError:
            self._close()
            raise
        self._front.setblocking(False)
        self._back.setblocking(False)
        self.address = self._front.getsockname()[:2]
        self._spawn(f"LossyRelay[{self.address[1]}]")
        return self

    def _close(self) -> None:
        for s in (self._front, self._back):
            if s is not None:
                s.close()
        self._front = self._back = None

    def _schedule(self, data: bytes, direction: str, now: float) -> None:
        imp, rng, st = (
            (self.up, self._rng_up, self.stats.up)
            if direction == "up"
            else (self.down, self._rng_down, self.stats.down)
        )
        st.received += 1
        if rng.random() < imp.loss:
            st.dropped += 1
            return
        copies = 1
        if imp.duplicate and rng.random() < imp.duplicate:
            copies = 2
            st.duplicated += 1
        for _ in range(copies):
            delay = imp.delay_s + (rng.uniform(0.0, imp.jitter_s) if imp.jitter_s else 0.0)
            if imp.reorder and rng.random() < imp.reorder:
                delay += imp.reorder_delay_s
                st.reordered += 1
            self._counter += 1
            heapq.heappush(self._queue, (now + delay, self._counter, direction, data))

    def _deliver(self, now: float) -> None:
        while self._queue and self._queue[0][0] <= now:
            _, _, direction, data = heapq.heappop(self._queue)
            try:
                if direction == "up":
                    self._back.sendto(data, self.upstream)
                    self.stats.up.sent += 1
                elif self._client is not None:
                    self._front.sendto(data, self._client)
                    self.stats.down.sent += 1
            except OSError:
                pass

    def _run(self) -> None:
        front, back = self._front, self._back
        while not self._stop.is_set():
            now = time.monotonic()
            self._deliver(now)
            timeout = 0.05
            if self._queue:
                timeout = max(0.0, min(timeout, self._queue[0][0] - now))
            try:
                readable, _, _ = select.select([front, back], [], [], timeout)
            except (OSError, ValueError):
                return
            now = time.monotonic()
            for sock in readable:
                while True:
                    try:
                        data, addr = sock.recvfrom(65535)
                    except OSError:  # nothing more waiting (BlockingIOError) or the socket failed
                        break
                    if sock is front:
                        self._client = addr
                        self._schedule(data, "up", now)
                    elif addr[:2] == self.upstream or addr[1] == self.upstream[1]:
                        self._schedule(data, "down", now)
