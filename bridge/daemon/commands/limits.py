"""Bounds on the work a client can cause: a token bucket per connection.

Every front end charges each message (an empty line, a ping, a malformed packet included) to its
connection's bucket. A client within its rate never waits; one beyond it is slowed down (the front end
stops reading from it for :meth:`TokenBucket.take`'s answer, so the kernel's buffers push back on the
sender) or, where a protocol has no way to push back (UDP, a Zenoh subscription), its messages beyond
the rate are dropped and counted. Pure: times come from the caller.
"""

from __future__ import annotations

__all__ = ["TokenBucket"]


class TokenBucket:
    """``rate`` tokens a second, at most ``burst`` saved up."""

    __slots__ = ("burst", "rate", "tokens", "updated")

    def __init__(self, rate: float, burst: float, now: float) -> None:
        if not (rate > 0 and burst >= 1):
            raise ValueError(f"a token bucket needs rate > 0 and burst >= 1, got {rate}, {burst}")
        self.rate = rate
        self.burst = burst
        self.tokens = burst
        self.updated = now

    def _refill(self, now: float) -> None:
        if now > self.updated:
            self.tokens = min(self.burst, self.tokens + (now - self.updated) * self.rate)
            self.updated = now

    def take(self, now: float, n: float = 1.0) -> float:
        """Charge ``n`` tokens: how long (s) the caller must wait before acting on them (0: at once).
        The debt is kept: a client that does not wait falls further behind."""
        self._refill(now)
        self.tokens -= n
        return 0.0 if self.tokens >= 0 else -self.tokens / self.rate

    def allow(self, now: float, n: float = 1.0) -> bool:
        """Charge ``n`` tokens if they are there (``True``); otherwise charge nothing (drop the message)."""
        self._refill(now)
        if self.tokens >= n:
            self.tokens -= n
            return True
        return False
