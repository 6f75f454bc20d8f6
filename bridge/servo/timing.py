"""How long to wait for a reply: derived from the wire, not the SDK's fixed 34 ms. Pure code.

A transaction takes the instruction's bytes on the wire, each replying servo's Return Delay Time, the
replies' bytes on the wire (10 bits a byte, 8N1), and the USB adapter's latency timer once each way (an
FTDI chip holds received bytes until its latency timer runs out or 62 bytes are in). ``slack_s`` is what
the host's own scheduling may add; 2 ms, the constant the SDK adds to its 32 ms of latency allowance::

    timeout = (tx_bytes + rx_bytes) * 10 / baud + replies * return_delay + 2 * usb_latency + slack

At 1 Mbit/s with a 1 ms latency timer and Return Delay Time 0, a Fast Sync Read of two positions after the
Sync Write of their goals (24 + 16 bytes out, 24 back) gets 4.6 ms; a ping to a silent ID costs the same
order, where the stock SDK spins a core for 34 ms.
"""

from __future__ import annotations

__all__ = [
    "BITS_PER_BYTE",
    "DEFAULT_SLACK_S",
    "MAX_RETURN_DELAY_S",
    "reply_timeout_s",
    "wire_time_s",
]

BITS_PER_BYTE = 10  # start bit, 8 data bits, stop bit
#: Return Delay Time at its largest (254 x 2 us): what is assumed before setup has written the servos'
MAX_RETURN_DELAY_S = 254 * 2e-6
DEFAULT_SLACK_S = 0.002


def wire_time_s(n_bytes: int, baud: float) -> float:
    """Seconds ``n_bytes`` occupy the wire at ``baud`` bit/s."""
    return n_bytes * BITS_PER_BYTE / baud


def reply_timeout_s(
    *,
    baud: float,
    tx_bytes: int,
    rx_bytes: int,
    return_delay_s: float,
    usb_latency_s: float,
    replies: int = 1,
    slack_s: float = DEFAULT_SLACK_S,
) -> float:
    """How long after sending ``tx_bytes`` a host waits for ``rx_bytes`` from ``replies`` servos."""
    return wire_time_s(tx_bytes + rx_bytes, baud) + replies * return_delay_s + 2.0 * usb_latency_s + slack_s
