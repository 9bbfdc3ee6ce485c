"""Subcommands of ``mwr-opt`` beyond check and plan, one module each.

Each module defines ``add_parser(commands)``, which adds its subparser and sets
``run`` (a function ``run(args) -> int`` returning the exit code) as the
parser's default; heavy imports stay inside ``run``.
"""

MODULES = (
    "mwr_opt.commands.sweep",
    "mwr_opt.commands.compare",
    "mwr_opt.commands.animate",
    "mwr_opt.commands.view",
    "mwr_opt.commands.urdf",
)
"""The subcommand modules, in the order they appear in ``mwr-opt --help``."""
