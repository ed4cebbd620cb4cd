"""Subcommands of ``hrc`` (registered by hrc_cpp.cli)."""

from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:
    """Add this module's subcommands to the ``hrc`` parser."""
