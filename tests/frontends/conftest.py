"""Fixtures of the front ends' tests: the real clients that come from Debian's packages."""

from __future__ import annotations

import os
import shutil

import pytest


@pytest.fixture(scope="session")
def rotctl_exe() -> str:
    """hamlib's ``rotctl`` (libhamlib-utils) for the rotctld server's tests with the real client: skipped
    without it, except under CI (``CI`` set), where a missing one fails (``.ci/run`` installs it)."""
    exe = shutil.which("rotctl")
    if exe is None:
        if os.environ.get("CI"):
            pytest.fail("rotctl is missing under CI: .ci/run must install libhamlib-utils")
        pytest.skip(
            "rotctl not installed (apt-get install libhamlib-utils); the real rotctld client is untested"
        )
    return exe
