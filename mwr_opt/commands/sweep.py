"""`mwr-opt sweep` (being written)."""

from __future__ import annotations

import argparse


def add_parser(commands: argparse._SubParsersAction) -> None:
    """Add the ``sweep`` subparser."""
    parser = commands.add_parser("sweep", help="(being written)")
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Run ``mwr-opt sweep``; return the exit code."""
    raise NotImplementedError
