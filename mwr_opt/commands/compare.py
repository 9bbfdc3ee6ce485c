"""`mwr-opt compare` (being written)."""

from __future__ import annotations

import argparse


def add_parser(commands: argparse._SubParsersAction) -> None:
    """Add the ``compare`` subparser."""
    parser = commands.add_parser("compare", help="(being written)")
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Run ``mwr-opt compare``; return the exit code."""
    raise NotImplementedError
