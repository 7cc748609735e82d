"""The swarm-clean command line: finds its subcommands in swarm_clean/commands/.

Bad input (a ValueError raised anywhere below, or a bad flag) and file-system errors (a path that
is missing, not a folder, not writable) are reported in one line with exit code 2, never as a
traceback; Ctrl-C exits with 130.
"""

from __future__ import annotations

import argparse
import importlib
import pkgutil
import sys

from swarm_clean import commands

ORDER = ("demo", "arena", "train", "evaluate", "compare", "render", "bench")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every subcommand registered."""
    parser = argparse.ArgumentParser(prog="swarm-clean",
                                     description="e-puck swarms that learn to clean tiled floors (MuJoCo)")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    modules = sorted(pkgutil.iter_modules(commands.__path__), key=lambda m: (
        ORDER.index(m.name) if m.name in ORDER else len(ORDER), m.name))
    for info in modules:
        if info.name.startswith("_"):  # shared helpers (_args), not subcommands
            continue
        importlib.import_module(f"swarm_clean.commands.{info.name}").register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``swarm-clean`` console script."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "run", None):
        parser.print_help()
        return 2
    try:
        return int(args.run(args) or 0)
    except ValueError as error:
        print(f"swarm-clean {args.command}: error: {error}", file=sys.stderr)
        return 2
    except OSError as error:
        where = f": {error.filename}" if error.filename else ""
        print(f"swarm-clean {args.command}: error: {error.strerror or error}{where}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"swarm-clean {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
