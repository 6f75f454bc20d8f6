"""Who may steer: one controller at a time, by lease.

Every control path (the control socket, remote operators over Zenoh, web consoles) names its client.
A steering message from a client takes the lease when it is free or expired, renews it when the client
holds it, and is refused (``control is held by ...``) when another client holds it. ``request`` with
``force`` takes the lease over; ``release`` gives it up. The lease expires ``ttl`` s after the holder's
last message. The physical trackball on the daemon's own machine is not a client: it always steers.
Pure: times come from the caller.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["Lease"]


@dataclass
class Lease:
    ttl: float = 5.0
    holder: str | None = None
    expires: float = 0.0
    since: float = 0.0

    def current(self, now: float) -> str | None:
        """The holder now (``None`` when free or expired)."""
        if self.holder is not None and now >= self.expires:
            self.holder = None
        return self.holder

    def holder_at(self, now: float) -> str | None:
        """The holder at ``now`` without changing anything (safe from another thread)."""
        holder = self.holder
        return holder if holder is not None and now < self.expires else None

    def steer(self, client: str, now: float) -> bool:
        """``client`` wants to steer: taken (free/expired), renewed (held by it), or refused."""
        holder = self.current(now)
        if holder is None:
            self.holder, self.since = client, now
        elif holder != client:
            return False
        self.expires = now + self.ttl
        return True

    def request(self, client: str, now: float, *, force: bool = False) -> bool:
        holder = self.current(now)
        if holder not in (None, client) and not force:
            return False
        if holder != client:
            self.since = now
        self.holder = client
        self.expires = now + self.ttl
        return True

    def release(self, client: str) -> bool:
        if self.holder == client:
            self.holder = None
            return True
        return False

    def status(self, now: float) -> dict[str, object]:
        holder = self.current(now)
        return {
            "holder": holder,
            "expires_in_s": max(self.expires - now, 0.0) if holder is not None else None,
            "ttl_s": self.ttl,
        }
