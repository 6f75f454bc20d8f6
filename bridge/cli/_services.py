"""What a front end beside the control socket looks like to ``bridge run`` (remote operation, the web
console, the protocol servers).

A front-end module (``_remote_opts``, ``_web_opts``) has an option hook, which adds its options to the
``run`` parser, and a service hook, which looks at the parsed arguments and the config (raising
``InputError`` for bad ones, before any device opens) and returns a
:data:`~bridge.daemon.build.FrontEnd` or ``None``. The builder starts each front end with the command
service and the config (never the loop itself); it starts its threads and registers its cleanup on the
run's exit stack (closed before the devices are). ``bridge/cli/run.py`` lists them.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from typing import TYPE_CHECKING, Any, TypeAlias

if TYPE_CHECKING:
    from bridge.daemon.build import FrontEnd

__all__ = ["ConfigHook", "OptionHook", "ServiceHook"]

OptionHook: TypeAlias = Callable[[argparse.ArgumentParser], None]
ServiceHook: TypeAlias = "Callable[[argparse.Namespace, Any], FrontEnd | None]"
#: The config with what a front end's options set in its place (``bridge run --print-config`` shows it).
ConfigHook: TypeAlias = Callable[[argparse.Namespace, Any], Any]
