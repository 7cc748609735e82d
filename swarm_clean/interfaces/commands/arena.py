"""swarm-clean arena: writes a generated arena (optionally with robots) as self-contained MJCF."""

from __future__ import annotations

from swarm_clean.interfaces.commands._args import add_arena_arguments, arena_from_args, check_output, integer
from swarm_clean.maps.arena import ArenaSpec
from swarm_clean.sim.mjcf import build_mjcf
from swarm_clean.task.settings import EnvSettings


def run(args) -> int:
    spec = arena_from_args(args, ArenaSpec())
    layout = spec.layout()
    out = check_output(args.out, "--out")
    if args.robots:
        EnvSettings(arena=spec, n_robots=args.robots)  # checks that the robots fit
    model = build_mjcf(layout, args.robots, tile_geoms=True)
    out.write_text(model.to_xml_string())
    print(f"wrote {out}: {spec.cols}x{spec.rows} tiles, {len(layout.dirt)} dirty, "
          f"{len(layout.obstacles)} obstacles, {args.robots} robots")
    return 0


def register(subparsers) -> None:
    parser = subparsers.add_parser("arena", help="write a generated arena as MJCF")
    add_arena_arguments(parser)
    parser.add_argument("--robots", type=integer(0), default=0, help="e-pucks to include (default 0)")
    parser.add_argument("--out", required=True, help="output .xml path")
    parser.set_defaults(run=run)
