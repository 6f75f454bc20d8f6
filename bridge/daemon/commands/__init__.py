"""The daemon's command layer: one registry of commands (schema, handler, whether it steers), one lease,
and the one service every front end goes through (``docs/architecture.md``)."""

from bridge.daemon.commands.registry import REGISTRY, CommandSpec, Registry
from bridge.daemon.commands.schema import Command, MessageError
from bridge.daemon.commands.service import CommandService, SteerItem
from bridge.daemon.commands.ticket import Ticket

__all__ = [
    "REGISTRY",
    "Command",
    "CommandService",
    "CommandSpec",
    "MessageError",
    "Registry",
    "SteerItem",
    "Ticket",
]
