"""Errors the front ends turn into a one-line message and exit code 2."""

from __future__ import annotations


class InputError(Exception):
    """Bad user input: a file, a line, a field or an argument.

    The message is one line and names where the problem is (``tour.csv:7: qw is not a number``).
    The CLI prints it and exits with code 2 before anything moves.
    """


class DeviceError(Exception):
    """A device that is not there or cannot be opened (a serial port, a servo, a trackball, a socket).

    The message is one line naming the device; the CLI prints it and exits with code 1.
    """
