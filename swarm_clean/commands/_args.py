"""Flags shared by several subcommands, declared once: the arena, and "AxB" sizes.

Every command that builds an arena (arena, train, evaluate, compare, render) takes the same
flags: ``--arena ROWSxCOLS`` (or ``--rows`` / ``--cols``), ``--tile-size``, ``--dirt``,
``--obstacles`` and ``--arena-seed``. A flag left out keeps the base arena's value (the config's,
the PPO run's, else the reference 10 x 10 floor).
"""

from __future__ import annotations

import argparse
import dataclasses

from swarm_clean.arena import ArenaSpec, parse_grid_arg, parse_tiles_arg

DIRT_HELP = "reference | all | none | a count (8) | a fraction (0.3) | tiles 'ix,iy;ix,iy'"
OBSTACLES_HELP = "reference | none | a count | tiles 'ix,iy;ix,iy'"


def add_arena_arguments(parser: argparse.ArgumentParser, *, default: str = "the reference 10x10 floor") -> None:
    """Adds the arena flags; ``default`` says in the help where unset values come from."""
    group = parser.add_argument_group("arena", f"the floor (unset flags: {default})")
    group.add_argument("--arena", metavar="ROWSxCOLS", help="grid size, e.g. 10x10")
    group.add_argument("--rows", type=int, help="tiles along y (same as the ROWS of --arena)")
    group.add_argument("--cols", type=int, help="tiles along x (same as the COLS of --arena)")
    group.add_argument("--tile-size", type=float, help="tile edge in metres (default 0.2)")
    group.add_argument("--dirt", help=DIRT_HELP)
    group.add_argument("--obstacles", help=OBSTACLES_HELP)
    group.add_argument("--arena-seed", type=int, help="seed for random dirt/obstacle tiles")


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
