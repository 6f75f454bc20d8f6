"""SIGHUP: the config re-read off the loop, then swapped in by the loop.

:meth:`Reloader.request` (the loop calls it when the signal's flag is up) hands the file to the
preparer, which reads, checks and merges it and computes the step's parameters in its process
(``prepare_config``: a config with thousands of presets takes a few hundred ms there); the result comes
back through the inbox, and :func:`merged_state` is all the loop does with it: the running presets the
file does not name are kept, and the mapping changes only if the file changed it. The bus and the joints
need a restart (a warning says so). A file that does not load leaves the running config as it is.
"""

from __future__ import annotations

import dataclasses
import logging
from collections.abc import Callable, Mapping
from typing import Any

from bridge.config import Config
from bridge.control.step import State
from bridge.daemon.commands.service import Preparer
from bridge.daemon.prepare.jobs import PreparedConfig
from bridge.daemon.router import Prepared

log = logging.getLogger(__name__)

__all__ = ["Reloader", "merged_state"]


class Reloader:
    """``source``: the config file and the command line's overrides (``None``: nothing to re-read)."""

    def __init__(
        self,
        preparer: Preparer,
        deliver: Callable[[Prepared], None],
        source: tuple[str, Mapping[str, Any]] | None = None,
    ) -> None:
        self.preparer = preparer
        self.deliver = deliver
        self.source = source

    def request(self, current: Config) -> None:
        if self.source is None:
            log.warning("SIGHUP: no --config file to reload")
            return
        path, overrides = self.source
        payload = {"path": path, "overrides": dict(overrides), "current": current}

        def done(ok: bool, value: object) -> None:  # the preparer's thread
            if ok:
                self.deliver(Prepared("reload", value))
            else:
                log.error("SIGHUP: keeping the running config: %s", value)

        self.preparer.submit("config", payload, done)


def merged_state(state: State, running: Config, prepared: PreparedConfig) -> State:
    """The loop's state under a re-read config: presets from the file, and those stored at run time that
    the file does not name; the file's mapping if it changed it (a button's switch stays otherwise)."""
    for text in prepared.warnings:
        log.warning("%s", text)
    cfg, new = prepared.config, prepared.params
    presets = {**new.presets, **{k: v for k, v in state.presets.items() if k not in new.presets}}
    mode = state.mode
    if cfg.mapping.mode != running.mapping.mode:
        mode = cfg.mapping.mode
    return dataclasses.replace(state, presets=presets, mode=mode)
