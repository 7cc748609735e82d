"""The swarm-clean command line: finds its subcommands in swarm_clean/commands/.

Bad input (a ValueError raised anywhere below, or a bad flag) and file-system errors (a path that
is missing, not a folder, not writable) are reported in one line with exit code 2, never as a
traceback; warnings take one line each; Ctrl-C, from start-up on, exits with 130 in one line.
"""

from __future__ import annotations

import argparse
import importlib
import pkgutil
import shlex
import sys
import warnings

ORDER = ("demo", "arena", "train", "evaluate", "compare", "render", "view", "runs", "bench")


class OneLineParser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line on stderr (exit 2), naming where help is."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every subcommand registered."""
    from swarm_clean.interfaces import commands

    parser = OneLineParser(prog="swarm-clean", description="e-puck swarms that learn to clean tiled floors (MuJoCo)")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    modules = sorted(pkgutil.iter_modules(commands.__path__), key=lambda m: (
        ORDER.index(m.name) if m.name in ORDER else len(ORDER), m.name))
    for info in modules:
        if info.name.startswith("_"):  # shared helpers (_args), not subcommands
            continue
        importlib.import_module(f"swarm_clean.interfaces.commands.{info.name}").register(sub)
    return parser


def _one_line_warning(message, category, filename, lineno, file=None, line=None) -> None:
    print(f"swarm-clean: warning: {message}", file=sys.stderr if file is None else file)


def interrupted(error: BaseException | None) -> bool:
    """Whether ``error`` is a Ctrl-C (or SIGTERM), or an extension's failed import caused by one: pybind11
    modules (mujoco's) turn an exception in their initialisation into ``ImportError: initialization failed``."""
    while error is not None and not isinstance(error, KeyboardInterrupt):
        error = error.__cause__ or error.__context__
    return error is not None


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``swarm-clean`` console script."""
    command, running = "swarm-clean", False
    try:
        warnings.showwarning = _one_line_warning
        parser = build_parser()
        try:
            args = parser.parse_args(argv)
        except SystemExit as done:  # --help, or a bad flag already reported in one line
            return int(done.code or 0)
        if not getattr(args, "run", None):
            parser.print_help()
            return 2
        command = f"swarm-clean {args.command}"
        args.command_line = list(sys.argv[1:] if argv is None else argv)  # to print the command again
        running = True
        return int(args.run(args) or 0)
    except ValueError as error:
        print(f"{command}: error: {error}", file=sys.stderr)
        return 2
    except OSError as error:
        where = f": {error.filename}" if error.filename else ""
        print(f"{command}: error: {error.strerror or error}{where}", file=sys.stderr)
        return 2
    except (KeyboardInterrupt, ImportError) as error:
        if not interrupted(error):
            raise
        again = "" if running else ("while starting, before it did anything; run it again with "
                                    + shlex.join(["swarm-clean", *(sys.argv[1:] if argv is None else argv)]))
        print(f"{command}: interrupted {again}".rstrip(), file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
