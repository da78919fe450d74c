"""Compatibility: the command line moved to :mod:`tvharness.commands` (``main``,
``build_parser``, ``SUBCOMMANDS``). No module of the harness imports this one."""
from .commands import SUBCOMMANDS, build_parser, main  # noqa: F401
