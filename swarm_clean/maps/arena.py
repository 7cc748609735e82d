"""Tile arenas: the spec a user writes, the layout it resolves to, and the MJCF it generates.

Tiles are ``(ix, iy)`` with ix along +x (``cols`` of them) and iy along +y (``rows``), (0, 0) at the
(-x, -y) corner; the floor is centred on the world origin. A spec is either a rectangle with
dirt and obstacle rules, or a room drawn as text (``ArenaSpec.from_map``, see ``floorplan``).
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from typing import Any, Mapping, Sequence, Union

import numpy as np

from swarm_clean.core import epuck
from swarm_clean.core.memory import require_memory
from swarm_clean.core.plain import check_number, from_mapping, parse_pair, to_dict
from swarm_clean.maps.floorplan import FloorPlan, base_heading, parse_map

Tile = tuple[int, int]
TileSpec = Union[str, int, float, Sequence[Sequence[int]]]

# What a floor costs in memory, measured as the peak RSS (ru_maxrss) of a process that builds the spec, its
# layout and a one-robot physics env, resets it and steps once, less the peak before: 10 .. 1000 tiles a
# side, dirt 0.3, no obstacles, gave 150 B a tile (300 -> 500 a side), 194 B (500 -> 1000); an obstacle or
# a tile geom (``build_mjcf(tile_geoms=True)``, ``swarm-clean arena``) is an MJCF element, compiled:
# 17.8 KB an obstacle (900 -> 3600 on 60 -> 120 a side), 15.3 KB a tile geom (3600 -> 14400).
# The estimate rounds them up: 1000 x 1000 tiles about 200 MB, with a geom per tile 18 GB.
BYTES_PER_TILE = 200
BYTES_PER_GEOM = 18_000
MAX_TILE_SIZE = 10.0  # m

# The reference's fixed obstacle tiles ("Single-Agent to Swarm: PPO-Based Reinforcement Learning for Autonomous Tile Cleaning").
_REFERENCE_OBSTACLES = {
    (10, 10): [(2, 2), (7, 7)],
    (20, 20): [(2, 2), (17, 17), (5, 14), (14, 5), (3, 10), (10, 3), (7, 17), (17, 7)],
}
_KEYWORDS = ("reference", "all", "none")


def _tile_tuples(value):
    return [tuple(t) for t in value] if isinstance(value, list) else value


@dataclass(frozen=True)
class ArenaSpec:
    """What a user asks for: a rows x cols floor of square tiles with dirt and obstacles.

    ``dirt``: a list of tiles, a count (int), a fraction of the free tiles (float in [0, 1]),
    ``"reference"`` (the reference rule: 32 dirty tiles on 10 x 10), ``"all"`` or ``"none"``.
    ``obstacles``: a list of tiles, a count, ``"reference"`` or ``"none"``.
    Random choices use ``seed`` (0 when None), so a spec always gives the same floor.
    ``map``: a room drawn as text (see ``from_map``); with it, rows, cols, dirt and obstacles
    are read from the map.
    """

    rows: int = 10
    cols: int = 10
    tile_size: float = 0.2
    dirt: TileSpec = "reference"
    obstacles: TileSpec = "reference"
    seed: int | None = None
    map: str | None = None

    def __post_init__(self):
        if self.map is not None:
            self._take_map()
        for name in ("rows", "cols"):
            check_number("ArenaSpec", name, getattr(self, name), minimum=1, integer=True)
        check_number("ArenaSpec", "tile_size", self.tile_size, minimum=0, exclusive_minimum=True,
                     maximum=MAX_TILE_SIZE)
        if self.tile_size < 2.2 * epuck.BODY_RADIUS:
            raise ValueError(
                f"ArenaSpec.tile_size={self.tile_size} m is smaller than an e-puck "
                f"({2 * epuck.BODY_RADIUS:.3f} m across); use at least {2.2 * epuck.BODY_RADIUS:.3f}")
        if self.seed is not None:
            check_number("ArenaSpec", "seed", self.seed, minimum=0, maximum=2 ** 32 - 1, integer=True)
        require_memory(f"arena {self.cols} x {self.rows}", estimated_bytes(self), "choose a smaller floor")
        self.layout()  # validates dirt and obstacles

    @classmethod
    def from_map(cls, text: str, tile_size: float = 0.2, *, require_base: bool = False) -> "ArenaSpec":
        """A room drawn as text, one character per tile (``floorplan``: '.', 'd', 'B', '#', 'o', space).

        Bad maps (unknown characters, a base off the room's edge, unreachable dirt, floor open to
        the outside, no base with ``require_base``) are ValueErrors naming the row and column.
        """
        spec = cls(tile_size=tile_size, map=text)
        if require_base and not spec._plan.bases:
            raise ValueError(f"map has no charging base: put a 'B' on a floor tile by a wall "
                             f"(rows 1..{spec.rows}, columns 1..{spec.cols})")
        return spec

    def _take_map(self) -> None:
        """Reads rows, cols, dirt and obstacles from ``map``; fields given apart must agree with it."""
        plan = parse_map(self.map)
        derived = dict(rows=plan.rows, cols=plan.cols, dirt=sorted(plan.dirt), obstacles=sorted(plan.obstacles))
        defaults = {f.name: f.default for f in fields(self)}
        for name, value in derived.items():
            given = getattr(self, name)
            same = given == value or (isinstance(value, list) and isinstance(given, (list, tuple))
                                      and {tuple(t) for t in given} == set(value))
            if given != defaults[name] and not same:
                raise ValueError(f"ArenaSpec.{name}={given!r} disagrees with the map; with map= the {name} "
                                 "come from the map: leave the field out")
            object.__setattr__(self, name, value)
        object.__setattr__(self, "_plan", plan)

    @classmethod
    def from_dict(cls, values: Mapping[str, Any]) -> "ArenaSpec":
        """Builds a spec from a config mapping; an unknown key is a ValueError naming it."""
        return from_mapping(cls, values, "arena", dirt=_tile_tuples, obstacles=_tile_tuples)

    def to_dict(self) -> dict[str, Any]:
        """The spec as plain data (YAML/JSON friendly)."""
        out = to_dict(self)
        if out["map"] is None:
            del out["map"]
        for key in ("dirt", "obstacles"):
            if not isinstance(out[key], (str, int, float)):
                out[key] = [list(map(int, t)) for t in getattr(self, key)]
        return out

    def layout(self) -> "ArenaLayout":
        """Resolves the spec into concrete tiles (validated)."""
        if self.map is not None:
            plan: FloorPlan = self._plan
            return ArenaLayout(self, plan.obstacles, plan.dirt, walls=plan.walls, outside=plan.outside,
                               bases=plan.bases)
        rng = np.random.RandomState(0 if self.seed is None else self.seed)
        all_tiles = [(ix, iy) for ix in range(self.cols) for iy in range(self.rows)]
        obstacles = self._resolve("obstacles", self.obstacles, all_tiles, rng, exclude=set())
        free = [t for t in all_tiles if t not in obstacles]
        dirt = self._resolve("dirt", self.dirt, free, rng, exclude=obstacles)
        return ArenaLayout(self, frozenset(obstacles), frozenset(dirt))

    def _resolve(self, name: str, value: TileSpec, candidates: list[Tile], rng, exclude: set[Tile]) -> set[Tile]:
        n = len(candidates)
        if isinstance(value, str):
            if value == "none":
                return set()
            if value == "all":
                if name == "obstacles":
                    raise ValueError("ArenaSpec.obstacles='all' leaves no floor; give a count or a tile list")
                return set(candidates)
            if value == "reference":
                if name == "obstacles":
                    return set(self._reference_obstacles())
                return {(x, y) for (x, y) in candidates
                        if (x + y) % 3 == 0 and not (4 <= x <= 5 and 4 <= y <= 5)}
            raise ValueError(f"ArenaSpec.{name}={value!r} is not a known keyword; use one of {list(_KEYWORDS)}, "
                             "a count, a fraction or a list of (ix, iy) tiles")
        if isinstance(value, bool):
            raise ValueError(f"ArenaSpec.{name} must be a keyword, count, fraction or tile list, got {value!r}")
        if isinstance(value, (int, np.integer)):
            if value < 0:
                raise ValueError(f"ArenaSpec.{name}={value} must not be negative")
            if value > n:
                raise ValueError(f"ArenaSpec.{name}={value} is more than the {n} tiles available "
                                 f"on a {self.cols}x{self.rows} arena (after obstacles)")
            if name == "obstacles" and value >= n:
                raise ValueError(f"ArenaSpec.obstacles={value} leaves no free tile")
            picks = rng.choice(n, size=int(value), replace=False)
            return {candidates[i] for i in picks}
        if isinstance(value, float):
            if not 0.0 <= value <= 1.0:
                raise ValueError(f"ArenaSpec.{name}={value} as a fraction must lie in [0, 1]")
            if name == "obstacles":
                raise ValueError("ArenaSpec.obstacles takes a count or a tile list, not a fraction")
            picks = rng.choice(n, size=int(round(value * n)), replace=False)
            return {candidates[i] for i in picks}
        try:
            tiles = [(int(t[0]), int(t[1])) for t in value]
            if any(len(t) != 2 for t in value):
                raise TypeError
        except (TypeError, IndexError, ValueError):
            raise ValueError(f"ArenaSpec.{name} must be a keyword, count, fraction or list of (ix, iy) tiles, "
                             f"got {value!r}") from None
        for ix, iy in tiles:
            if not (0 <= ix < self.cols and 0 <= iy < self.rows):
                raise ValueError(f"ArenaSpec.{name} tile ({ix}, {iy}) lies outside the {self.cols}x{self.rows} grid "
                                 f"(ix in 0..{self.cols - 1}, iy in 0..{self.rows - 1})")
            if (ix, iy) in exclude:
                raise ValueError(f"ArenaSpec.dirt tile ({ix}, {iy}) is an obstacle tile")
        if name == "obstacles" and len(set(tiles)) >= self.rows * self.cols:
            raise ValueError("ArenaSpec.obstacles cover every tile; leave some floor free")
        return set(tiles)

    def _reference_obstacles(self) -> list[Tile]:
        if (self.cols, self.rows) in _REFERENCE_OBSTACLES:
            return _REFERENCE_OBSTACLES[(self.cols, self.rows)]
        # Other sizes: the 10 x 10 pattern's two tiles, mirrored from the corners, where they fit.
        if self.cols >= 6 and self.rows >= 6:
            return [(2, 2), (self.cols - 3, self.rows - 3)]
        return []


@dataclass(frozen=True)
class ArenaLayout:
    """A resolved arena: which tiles are obstacles, walls or outside, which start dirty, the bases.

    ``obstacles`` are the low boxes; ``walls`` the full-height wall tiles and ``outside`` the
    tiles beyond the room (maps only). No robot stands on any of the three: ``blocked``.
    ``bases`` are the charging-base tiles, in the map's reading order.
    """

    spec: ArenaSpec
    obstacles: frozenset = field(default_factory=frozenset)
    dirt: frozenset = field(default_factory=frozenset)
    walls: frozenset = field(default_factory=frozenset)
    outside: frozenset = field(default_factory=frozenset)
    bases: tuple = ()

    @property
    def blocked(self) -> frozenset:
        """Tiles no robot can stand on: obstacles, walls and outside."""
        return self.obstacles | self.walls | self.outside

    @property
    def shape(self) -> tuple[int, int]:
        """Grid shape as (cols, rows), the shape of arrays indexed [ix, iy]."""
        return (self.spec.cols, self.spec.rows)

    @property
    def size(self) -> tuple[float, float]:
        """Floor size (x, y) in metres."""
        return (self.spec.cols * self.spec.tile_size, self.spec.rows * self.spec.tile_size)

    def free_tiles(self) -> list[Tile]:
        """Tiles a robot may stand on, in (ix, iy) order."""
        blocked = self.blocked
        return [(ix, iy) for ix in range(self.spec.cols) for iy in range(self.spec.rows)
                if (ix, iy) not in blocked]

    def check_team(self, n_robots: int) -> None:
        """Raises ValueError unless ``n_robots`` robots fit on distinct free tiles."""
        n_free = len(self.free_tiles())
        if n_robots > n_free:
            raise ValueError(f"n_robots={n_robots} is more than the {n_free} free tiles of the arena")

    def obstacle_mask(self) -> np.ndarray:
        """Bool array [ix, iy], True where no robot can stand (obstacles, walls, outside)."""
        mask = np.zeros(self.shape, dtype=bool)
        for t in self.blocked:
            mask[t] = True
        return mask

    def wall_mask(self) -> np.ndarray:
        """Bool array [ix, iy], True on full-height wall tiles."""
        mask = np.zeros(self.shape, dtype=bool)
        for t in self.walls:
            mask[t] = True
        return mask

    def base_heading(self, tile: Tile) -> int:
        """Heading (degrees, a multiple of 90) from base ``tile``'s wall into the room."""
        heading = base_heading(tile, ~self.obstacle_mask())
        if heading is None:
            raise ValueError(f"tile {tile} is not on the room's edge with floor in front")
        return heading

    def dirt_mask(self) -> np.ndarray:
        """Bool array [ix, iy], True on tiles dirty at the start of an episode."""
        mask = np.zeros(self.shape, dtype=bool)
        for t in self.dirt:
            mask[t] = True
        return mask

    def tile_center(self, ix, iy) -> np.ndarray:
        """World (x, y) of a tile's centre; works element-wise on arrays."""
        ts = self.spec.tile_size
        w, h = self.size
        return np.stack([(np.asarray(ix) + 0.5) * ts - w / 2, (np.asarray(iy) + 0.5) * ts - h / 2], axis=-1)

    def tile_of(self, xy: np.ndarray) -> np.ndarray:
        """Integer tile (ix, iy) under world points (..., 2); may lie outside the grid."""
        ts = self.spec.tile_size
        w, h = self.size
        xy = np.asarray(xy)
        return np.floor((xy + np.array([w / 2, h / 2])) / ts).astype(int)

    def in_grid(self, ix: int, iy: int) -> bool:
        """True when (ix, iy) is a tile of this arena."""
        return 0 <= ix < self.spec.cols and 0 <= iy < self.spec.rows


def estimated_bytes(spec: ArenaSpec, *, tile_geoms: bool = False) -> int:
    """The memory a floor takes, its layout, tile maps and MJCF physics model (bytes; see BYTES_PER_TILE).

    ``tile_geoms`` counts a geom per tile as well (the MJCF ``swarm-clean arena`` writes).
    """
    tiles = int(spec.rows) * int(spec.cols)
    obstacles = spec.obstacles
    if isinstance(obstacles, (list, tuple, frozenset, set)):
        geoms = len(obstacles)
    elif isinstance(obstacles, (int, np.integer)) and not isinstance(obstacles, bool):
        geoms = int(obstacles)
    else:  # "none", or "reference": at most the 8 tiles of the 20 x 20 pattern
        geoms = 0 if obstacles == "none" else max(map(len, _REFERENCE_OBSTACLES.values()))
    return tiles * BYTES_PER_TILE + (tiles if tile_geoms else min(geoms, tiles)) * BYTES_PER_GEOM


def parse_tiles_arg(value: str, name: str) -> TileSpec:
    """Parses a CLI value for --dirt/--obstacles: a keyword, count, fraction or 'ix,iy;ix,iy'."""
    text = value.strip()
    if text in _KEYWORDS:
        return text
    if ";" in text or "," in text:
        tiles = []
        for part in filter(None, (p.strip() for p in text.split(";"))):
            try:
                ix, iy = (int(v) for v in part.split(","))
            except ValueError:
                raise ValueError(f"--{name}: {part!r} is not a tile; write tiles as 'ix,iy;ix,iy'") from None
            tiles.append((ix, iy))
        return tiles
    try:
        return int(text)
    except ValueError:
        pass
    try:
        return float(text)
    except ValueError:
        raise ValueError(f"--{name}={value!r}: use one of {list(_KEYWORDS)}, a count (8), a fraction (0.3) "
                         "or tiles 'ix,iy;ix,iy'") from None


def parse_grid_arg(value: str, flag: str = "--arena") -> tuple[int, int]:
    """Parses a grid 'ROWSxCOLS' (e.g. --arena 10x10) into (rows, cols)."""
    return parse_pair(value, flag, ("ROWS", "COLS"), "10x10")
