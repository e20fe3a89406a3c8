"""Retry timing of the mission protocol: the wait before a resend adapts to the link
(RFC 6298's smoothed round-trip time plus four deviations, Karn's rule), in seconds.
"""

from __future__ import annotations


class RttEstimator:
    """Retry timeout from measured round trips (RFC 6298: srtt + 4 * rttvar), in seconds,
    clamped to [min_s, max_s]; ``max_s`` until the first sample."""

    def __init__(self, min_s: float, max_s: float):
        self.min_s, self.max_s = float(min_s), float(max_s)
        self.srtt: float | None = None
        self.rttvar = 0.0

    def sample(self, rtt_s: float) -> None:
        if self.srtt is None:
            self.srtt, self.rttvar = rtt_s, rtt_s / 2
        else:
            self.rttvar = 0.75 * self.rttvar + 0.25 * abs(self.srtt - rtt_s)
            self.srtt = 0.875 * self.srtt + 0.125 * rtt_s

    @property
    def rto_s(self) -> float:
        if self.srtt is None:
            return self.max_s
        return min(self.max_s, max(self.min_s, self.srtt + 4 * self.rttvar))


class Exchange:
    """One request that waits for an answer: when it was last sent, whether it was resent
    (no RTT sample then: Karn's rule), and when the transfer last made progress."""

    def __init__(self, now: float):
        self.sent_at = now
        self.resent = False
        self.progress_at = now
        self.backoff = 1.0

    def sent(self, now: float, resend: bool, backoff: bool = False) -> None:
        """Note a send; ``backoff`` doubles the wait before the next resend (MISSION_COUNT:
        a vehicle that asks for a wrong item first must get to ask again before our next
        COUNT restarts its upload)."""
        self.sent_at = now
        self.resent = resend
        self.backoff = min(self.backoff * 2.0, 64.0) if backoff else 1.0
