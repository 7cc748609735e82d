"""swarm-clean arena: writes a generated arena (optionally with robots) as self-contained MJCF."""

from __future__ import annotations

from pathlib import Path

from swarm_clean.arena import ArenaSpec, build_mjcf, parse_tiles_arg


def add_arena_arguments(parser) -> None:
    """The arena flags shared by the commands that build an arena (--rows/--cols/--dirt/--obstacles)."""
    parser.add_argument("--rows", type=int, default=10, help="tiles along y (default 10)")
    parser.add_argument("--cols", type=int, default=10, help="tiles along x (default 10)")
    parser.add_argument("--tile-size", type=float, default=0.2, help="tile edge in metres (default 0.2)")
    parser.add_argument("--dirt", default="reference",
                        help="reference | all | none | a count (8) | a fraction (0.3) | tiles 'ix,iy;ix,iy'")
    parser.add_argument("--obstacles", default="reference",
                        help="reference | none | a count | tiles 'ix,iy;ix,iy'")
    parser.add_argument("--arena-seed", type=int, default=None, help="seed for random dirt/obstacle tiles")


def arena_from_args(args) -> ArenaSpec:
    """The ArenaSpec the shared arena flags describe."""
    return ArenaSpec(rows=args.rows, cols=args.cols, tile_size=args.tile_size,
                     dirt=parse_tiles_arg(args.dirt, "dirt"),
                     obstacles=parse_tiles_arg(args.obstacles, "obstacles"), seed=args.arena_seed)


def run(args) -> int:
    spec = arena_from_args(args)
    layout = spec.layout()
    if args.robots < 0:
        raise ValueError(f"--robots={args.robots} must not be negative")
    if args.robots > len(layout.free_tiles()):
        raise ValueError(f"--robots={args.robots} is more than the {len(layout.free_tiles())} free tiles")
    model = build_mjcf(layout, args.robots, tile_geoms=True)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(model.to_xml_string())
    print(f"wrote {out}: {spec.cols}x{spec.rows} tiles, {len(layout.dirt)} dirty, "
          f"{len(layout.obstacles)} obstacles, {args.robots} robots")
    return 0


def register(subparsers) -> None:
    parser = subparsers.add_parser("arena", help="write a generated arena as MJCF")
    add_arena_arguments(parser)
    parser.add_argument("--robots", type=int, default=0, help="e-pucks to include (default 0)")
    parser.add_argument("--out", required=True, help="output .xml path")
    parser.set_defaults(run=run)
