"""`mwr-opt animate` (being written)."""

from __future__ import annotations

import argparse


def add_parser(commands: argparse._SubParsersAction) -> None:
    """Add the ``animate`` subparser."""
    parser = commands.add_parser("animate", help="(being written)")
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Run ``mwr-opt animate``; return the exit code."""
    raise NotImplementedError
