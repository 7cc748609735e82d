"""Flags shared by several subcommands, declared once: the arena, checked numbers and seeds, output paths.

Every command that builds an arena (arena, train, evaluate, compare, render) takes the same
flags: ``--arena ROWSxCOLS`` (or ``--rows`` / ``--cols``), ``--tile-size``, ``--dirt``,
``--obstacles`` and ``--arena-seed``. A flag left out keeps the base arena's value (the config's,
the PPO run's, else the reference 10 x 10 floor). The commands that run teams (train, evaluate,
compare) also take ``--marks KIND`` and ``--mark-decay D``: marks on the floor
(``swarm_clean.task.features.marks``), over the config's or PPO run's own, and ``--backend``: what
the envs run on, the MuJoCo physics or tile kinematics (render and view always film the physics).
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
from pathlib import Path

from swarm_clean.maps.arena import ArenaSpec, parse_grid_arg, parse_tiles_arg

DIRT_HELP = "reference | all | none | a count (8) | a fraction (0.3) | tiles 'ix,iy;ix,iy'"
OBSTACLES_HELP = "reference | none | a count | tiles 'ix,iy;ix,iy'"


def add_arena_arguments(parser: argparse.ArgumentParser, *, default: str = "the reference 10x10 floor") -> None:
    """Adds the arena flags; ``default`` says in the help where unset values come from."""
    group = parser.add_argument_group("arena", f"the floor (unset flags: {default})")
    group.add_argument("--arena", metavar="ROWSxCOLS", help="grid size, e.g. 10x10")
    group.add_argument("--rows", type=integer(1), help="tiles along y (same as the ROWS of --arena)")
    group.add_argument("--cols", type=integer(1), help="tiles along x (same as the COLS of --arena)")
    group.add_argument("--tile-size", type=number(0, above=True), help="tile edge in metres (default 0.2)")
    group.add_argument("--dirt", help=DIRT_HELP)
    group.add_argument("--obstacles", help=OBSTACLES_HELP)
    seed_argument(group, "--arena-seed", help="seed for random dirt/obstacle tiles")


def arena_changes(args: argparse.Namespace) -> dict:
    """The ArenaSpec fields the arena flags set (unset flags are left out)."""
    changes = {}
    if args.arena is not None:
        if args.rows is not None or args.cols is not None:
            raise ValueError("--arena ROWSxCOLS and --rows/--cols say the same thing; give one of them")
        changes["rows"], changes["cols"] = parse_grid_arg(args.arena)
    for name in ("rows", "cols"):
        if getattr(args, name) is not None:
            changes[name] = getattr(args, name)
    if args.tile_size is not None:
        changes["tile_size"] = args.tile_size
    if args.dirt is not None:
        changes["dirt"] = parse_tiles_arg(args.dirt, "dirt")
    if args.obstacles is not None:
        changes["obstacles"] = parse_tiles_arg(args.obstacles, "obstacles")
    if args.arena_seed is not None:
        changes["seed"] = args.arena_seed
    return changes


def arena_from_args(args: argparse.Namespace, base: ArenaSpec | None = None) -> ArenaSpec | None:
    """``base`` (default the reference floor) with the arena flags' changes; None when neither is given."""
    changes = arena_changes(args)
    if base is None and not changes:
        return None
    return dataclasses.replace(base or ArenaSpec(), **changes)


def given_arena_flags(args: argparse.Namespace) -> list[str]:
    """The arena flags set on the command line, as spelt there (e.g. ['--arena', '--dirt'])."""
    return [f"--{name.replace('_', '-')}" for name in ("arena", "rows", "cols", "tile_size", "dirt", "obstacles",
                                                        "arena_seed") if getattr(args, name) is not None]


MARKS_OFF = "off"


def add_marks_arguments(parser: argparse.ArgumentParser, *, default: str) -> None:
    """Adds ``--marks KIND`` and ``--mark-decay D``; ``default`` says in the help where unset values come from."""
    from swarm_clean.task.features.marks import KINDS

    group = parser.add_argument_group("marks", f"marks on the floor, read on the perceived tiles (unset: {default})")
    group.add_argument("--marks", choices=(MARKS_OFF, *KINDS), metavar="KIND",
                       help=f"what each robot leaves on its tile: {' | '.join((MARKS_OFF, *KINDS))}")
    group.add_argument("--mark-decay", type=number(0), metavar="D",
                       help="strength a mark (1.0 when fresh) loses per step; 0 keeps marks all episode "
                            "(default 0.01, or the config's)")


def marks_from_args(args: argparse.Namespace, base):
    """The MarkConfig the marks flags make of ``base`` (a MarkConfig or None); None for ``--marks off``."""
    from swarm_clean.task.features.marks import KINDS, MarkConfig

    if args.marks == MARKS_OFF:
        if args.mark_decay is not None:
            raise ValueError("--mark-decay with --marks off: give a kind (--marks visited) or leave --mark-decay out")
        return None
    if args.marks is None and args.mark_decay is None:
        return base
    if args.marks is None and base is None:
        raise ValueError(f"--mark-decay needs marks on the floor; add --marks KIND ({' | '.join(KINDS)})")
    changes = {}
    if args.marks is not None:
        changes["kind"] = args.marks
    if args.mark_decay is not None:
        changes["decay"] = args.mark_decay
    return dataclasses.replace(base or MarkConfig(), **changes)


def add_backend_argument(parser: argparse.ArgumentParser, *, default: str) -> None:
    """Adds ``--backend {physics,tiles}``; ``default`` says in the help where an unset value comes from."""
    from swarm_clean.task.environment import BACKENDS

    parser.add_argument("--backend", choices=tuple(BACKENDS),
                        help="what the envs run on: physics (MuJoCo) or tiles (tile kinematics, discrete actions "
                             f"only, the same task; make_env(backend=...)); unset: {default}")


SEED_MAX = 2 ** 32 - 1  # numpy's seeds


def integer(minimum: int | None = None, maximum: int | None = None):
    """An argparse type: a whole number in [minimum, maximum]; argparse names the flag in the error."""
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
        if (minimum is not None and value < minimum) or (maximum is not None and value > maximum):
            raise argparse.ArgumentTypeError(f"{value} is out of range; use {_range(minimum, maximum)}")
        return value

    return parse


def number(minimum: float | None = None, maximum: float | None = None, *, above: bool = False):
    """An argparse type: a finite number in [minimum, maximum] (above ``minimum`` with ``above``)."""
    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
        if not math.isfinite(value):
            raise argparse.ArgumentTypeError(f"{text!r} is not a finite number")
        low = minimum is not None and (value <= minimum if above else value < minimum)
        if low or (maximum is not None and value > maximum):
            raise argparse.ArgumentTypeError(f"{value:g} is out of range; use {_range(minimum, maximum, above)}")
        return value

    return parse


def seed_argument(parser: argparse.ArgumentParser, flag: str = "--seed", **kwargs) -> None:
    """Adds a seed flag: a whole number from 0 to 2**32 - 1."""
    parser.add_argument(flag, type=integer(0, SEED_MAX), **kwargs)


def _range(minimum, maximum, above: bool = False) -> str:
    if minimum is not None and maximum is not None:
        return f"a value from {minimum:g}{' (excluded)' if above else ''} to {maximum:g}"
    if minimum is not None:
        return f"a value {'above' if above else 'of at least'} {minimum:g}"
    return f"a value of at most {maximum:g}"


def check_output(path: str | os.PathLike, flag: str, suffixes: tuple[str, ...] | None = None) -> Path:
    """``path`` once it is known to be writable (its folder is created); a ValueError names ``flag``.

    Run before the work that fills the file, so a bad path fails in a second, not after an hour.
    """
    path = Path(path)
    if suffixes is not None and path.suffix.lower() not in suffixes:
        raise ValueError(f"{flag}={str(path)!r} must end in {' or '.join(suffixes)}")
    if path.is_dir():
        raise ValueError(f"{flag}={str(path)!r} is a folder; give a file name inside it")
    existed = path.exists()
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with open(path, "ab"):
            pass
    except OSError as error:
        raise ValueError(f"{flag}={str(path)!r} cannot be written: {error.strerror or error}") from None
    if not existed:
        path.unlink()
    return path
