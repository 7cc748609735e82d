"""Rooms for the robot vacuum: generated layouts by difficulty level, and the hand-written maps.

Levels (``generate``): 0 an open rectangle; 1 a rectangle with a few low obstacles; 2 an L-shape
(a corner of the rectangle is outside the room, lined with walls); 3 two rooms joined by a
doorway one tile wide; 4 an apartment: three rooms, doorways, furniture. All floor starts dirty;
the charging base ('B') lies on a random tile of the room's edge, facing into the room (the
seed's chapter 3.4.4). The same (level, seed) always gives the same room.

The hand-written maps live in ``assets/maps/*.txt`` (``map_names``, ``load_map``).
"""

from __future__ import annotations

import importlib.resources
import textwrap
from pathlib import Path

import numpy as np

from swarm_clean.maps.arena import ArenaSpec
from swarm_clean.maps.floorplan import STEPS, base_heading

LEVELS = (0, 1, 2, 3, 4)
_ATTEMPTS = 200


def generate(level: int, seed: int = 0, *, bases: int = 1, tile_size: float = 0.2) -> ArenaSpec:
    """A room of difficulty ``level`` (0-4) with ``bases`` charging bases, as an ``ArenaSpec`` with its map."""
    if isinstance(level, bool) or level not in LEVELS:
        raise ValueError(f"level={level!r} is not one of {list(LEVELS)}")
    if isinstance(bases, bool) or not isinstance(bases, int) or bases < 1:
        raise ValueError(f"bases must be a positive integer, got {bases!r}")
    rng = np.random.RandomState(np.random.SeedSequence([level, int(seed)]).generate_state(1))
    for _ in range(_ATTEMPTS):
        grid = _LAYOUTS[level](rng)
        if place_bases(grid, bases, rng):
            try:
                return ArenaSpec.from_map(render(grid), tile_size=tile_size, require_base=True)
            except ValueError:  # furniture cut the room in two: draw again
                continue
    raise ValueError(f"no level-{level} room with {bases} bases found in {_ATTEMPTS} draws; use fewer bases")


def grid_of(spec: ArenaSpec) -> np.ndarray:
    """The [line, column] character grid of a map spec."""
    lines = [line.rstrip() for line in textwrap.dedent(spec.map.expandtabs()).split("\n") if line.strip()]
    width = max(len(line) for line in lines)
    return np.array([list(line.ljust(width)) for line in lines], dtype="<U1")


def augment(spec: ArenaSpec, rng: np.random.RandomState, bases: int = 1) -> ArenaSpec:
    """The room turned by a random multiple of 90 degrees, mirrored or not, with its bases placed
    afresh (the seed's chapter 5.4 augmentation); dirt stays where it was."""
    grid = grid_of(spec)
    grid[grid == "B"] = "."
    grid = np.rot90(grid, rng.randint(4))
    if rng.rand() < 0.5:
        grid = np.fliplr(grid)
    grid = np.ascontiguousarray(grid)
    if not place_bases(grid, bases, rng):
        raise ValueError(f"the room has fewer than {bases} edge tiles for bases")
    return ArenaSpec.from_map(render(grid), tile_size=spec.tile_size, require_base=True)


def render(grid: np.ndarray) -> str:
    """The map text of a character grid indexed [line, column]."""
    return "\n".join("".join(line).rstrip() for line in grid) + "\n"


def map_names() -> list[str]:
    """Names of the hand-written maps (``load_map`` takes them)."""
    return sorted(p.stem for p in _maps_dir().glob("*.txt"))


def load_map(name: str, tile_size: float = 0.2) -> ArenaSpec:
    """The hand-written map ``name`` (see ``map_names``) as an ``ArenaSpec``."""
    path = _maps_dir() / f"{name}.txt"
    if not path.is_file():
        raise ValueError(f"no map named {name!r}; the maps are {map_names()}")
    return ArenaSpec.from_map(path.read_text(), tile_size=tile_size, require_base=True)


def _maps_dir() -> Path:
    # The source tree first: an editable install may point swarm_clean.assets at another checkout.
    source = Path(__file__).resolve().parents[2] / "assets" / "maps"
    if source.is_dir():
        return source
    return Path(str(importlib.resources.files("swarm_clean.assets"))) / "maps"


# --- layouts: each returns a [line, column] grid of map characters ---------------------------
def _floor(rng, cols: tuple[int, int], rows: tuple[int, int]) -> np.ndarray:
    return np.full((rng.randint(rows[0], rows[1] + 1), rng.randint(cols[0], cols[1] + 1)), "d", dtype="<U1")


def _furnish(grid: np.ndarray, rng, count: int, sizes=((1, 1),)) -> None:
    """Puts ``count`` low obstacles of the given (lines, columns) sizes on floor tiles away from the border."""
    lines, columns = grid.shape
    for _ in range(count):
        h, w = sizes[rng.randint(len(sizes))]
        for _ in range(20):
            r, c = rng.randint(1, max(2, lines - h)), rng.randint(1, max(2, columns - w))
            if (grid[r:r + h, c:c + w] == "d").all():
                grid[r:r + h, c:c + w] = "o"
                break


def _cut_corner(grid: np.ndarray, rng) -> None:
    """Makes one corner of the rectangle outside the room, lined with walls: an L-shape."""
    lines, columns = grid.shape
    h, w = rng.randint(2, lines // 2 + 1), rng.randint(2, columns // 2 + 1)
    rows = slice(0, h) if rng.rand() < 0.5 else slice(lines - h, lines)
    cols = slice(0, w) if rng.rand() < 0.5 else slice(columns - w, columns)
    notch = np.zeros(grid.shape, dtype=bool)
    notch[rows, cols] = True
    grid[notch] = " "
    grid[notch & _touches(grid != " ")] = "#"


def _touches(mask: np.ndarray) -> np.ndarray:
    """Cells with a neighbour (4-neighbour or diagonal) in ``mask``."""
    padded = np.pad(mask, 1, constant_values=False)
    out = np.zeros(mask.shape, dtype=bool)
    for dr in (-1, 0, 1):
        for dc in (-1, 0, 1):
            out |= padded[1 + dr:1 + dr + mask.shape[0], 1 + dc:1 + dc + mask.shape[1]]
    return out


def _wall_with_door(grid: np.ndarray, rng, *, column: int | None = None, line: int | None = None,
                    span: slice = slice(None)) -> None:
    """A wall along one column (or line) over ``span``, with a doorway one tile wide."""
    if column is not None:
        cells = np.arange(grid.shape[0])[span]
        grid[cells, column] = "#"
        door = cells[rng.randint(1, len(cells) - 1)]
        grid[door, column] = "d"
    else:
        cells = np.arange(grid.shape[1])[span]
        grid[line, cells] = "#"
        door = cells[rng.randint(1, len(cells) - 1)]
        grid[line, door] = "d"


def _level0(rng):
    return _floor(rng, (5, 7), (5, 7))


def _level1(rng):
    grid = _floor(rng, (6, 8), (5, 7))
    _furnish(grid, rng, rng.randint(2, 5))
    return grid


def _level2(rng):
    grid = _floor(rng, (7, 9), (6, 8))
    _cut_corner(grid, rng)
    _furnish(grid, rng, rng.randint(0, 3))
    return grid


def _level3(rng):
    grid = _floor(rng, (9, 11), (6, 8))
    _wall_with_door(grid, rng, column=rng.randint(4, grid.shape[1] - 4))
    _furnish(grid, rng, rng.randint(1, 3))
    return grid


def _level4(rng):
    grid = _floor(rng, (12, 14), (9, 11))
    lines, columns = grid.shape
    split = rng.randint(5, columns - 5)
    _wall_with_door(grid, rng, column=split)
    line = rng.randint(4, lines - 4)
    left = rng.rand() < 0.5
    _wall_with_door(grid, rng, line=line, span=slice(0, split) if left else slice(split + 1, columns))
    if rng.rand() < 0.5:
        _cut_corner(grid, rng)
    _furnish(grid, rng, rng.randint(3, 6), sizes=((1, 2), (2, 1), (2, 2), (1, 1)))
    return grid


_LAYOUTS = {0: _level0, 1: _level1, 2: _level2, 3: _level3, 4: _level4}


def place_bases(grid: np.ndarray, count: int, rng) -> bool:
    """Turns ``count`` random edge tiles of a [line, column] character grid (a wall or the border
    behind, floor ahead) into bases; False when there are not enough.

    No base lies on the tile in front of another: a robot docked for good on its base would wall
    in the base behind it."""
    lines = grid.shape[0]
    walkable = np.isin(grid, ("d", ".")).T[:, ::-1]  # [ix, iy] with iy = lines - 1 - line
    candidates = [(ix, iy) for ix, iy in zip(*np.nonzero(walkable)) if base_heading((ix, iy), walkable) is not None]
    # A base needs room in front: the robot leaves it facing into the room.
    candidates = [t for t in candidates if _front_clear(t, walkable)]
    chosen, fronts = [], set()
    for k in rng.permutation(len(candidates)):  # the draws of rng.choice(..., replace=False)
        tile = candidates[k]
        dx, dy = STEPS[base_heading(tile, walkable)]
        front = (tile[0] + dx, tile[1] + dy)
        if tile in fronts or front in chosen:
            continue
        chosen.append(tile)
        fronts.add(front)
        if len(chosen) == count:
            break
    if len(chosen) < count:
        return False
    for ix, iy in chosen:
        grid[lines - 1 - iy, ix] = "B"
    return True


def _front_clear(tile, walkable: np.ndarray) -> bool:
    dx, dy = STEPS[base_heading(tile, walkable)]
    cols, rows = walkable.shape
    x, y = tile[0] + 2 * dx, tile[1] + 2 * dy
    return 0 <= x < cols and 0 <= y < rows and walkable[x, y]
