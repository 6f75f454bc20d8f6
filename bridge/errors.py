"""The one error root: every error the program reports to a person is a :class:`BridgeError`, whose
``exit_code`` the command line returns (``bridge.cli.main`` is the one handler).

- :class:`InputError` (exit code 2): bad input -- a file, a line, a field, an argument, a config key, a
  rig that does not match its config. Raised before anything moves.
- :class:`DeviceError` (exit code 1): a device that is not there or cannot be opened (a serial port, a
  servo, a trackball, a socket, a network address).

Each message is one line and names where the problem is (``tour.csv:7: qw is not a number``).
"""

from __future__ import annotations

__all__ = ["BridgeError", "DeviceError", "InputError"]


class BridgeError(Exception):
    """An error the command line reports in one line; ``exit_code`` is what it exits with."""

    exit_code: int = 1


class InputError(BridgeError):
    """Bad user input: a file, a line, a field or an argument (exit code 2; nothing moves)."""

    exit_code = 2


class DeviceError(BridgeError):
    """A device that is not there or cannot be opened (exit code 1)."""

    exit_code = 1
