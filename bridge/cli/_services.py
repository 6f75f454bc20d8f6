"""What a service beside the daemon's loop looks like to ``bridge run`` (remote operation, the web console).

A service module (``_remote_opts``, ``_web_opts``) has an option hook, which adds its options to the
``run`` parser, and a service hook, which looks at the parsed arguments and the config (raising
``InputError`` for bad ones, before any device opens) and returns an :data:`Extension` or ``None``. An
extension is called once the daemon is set up, starts its threads, and registers its cleanup on the
run's exit stack (closed before the devices are). ``bridge/cli/run.py`` lists the services.
"""

from __future__ import annotations

import argparse
import contextlib
from collections.abc import Callable
from typing import TYPE_CHECKING, Any, TypeAlias

if TYPE_CHECKING:
    from bridge.daemon.loop import Daemon

__all__ = ["Extension", "OptionHook", "ServiceHook"]

Extension: TypeAlias = "Callable[[Daemon, contextlib.ExitStack], None]"
OptionHook: TypeAlias = Callable[[argparse.ArgumentParser], None]
ServiceHook: TypeAlias = "Callable[[argparse.Namespace, Any], Extension | None]"
