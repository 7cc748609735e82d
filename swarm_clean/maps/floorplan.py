"""Room layouts from text: one character per tile, parsed and checked, and walls merged into boxes.

A map is drawn as seen from above, north (+y) up: the first line is the row of largest ``iy``,
the first character of a line is ``ix = 0``. Characters:

- ``.`` clean floor, ``d`` dirty floor, ``B`` a charging base (a walkable, clean floor tile);
- ``#`` a wall (full height, collides, blocks IR and LiDAR), ``o`` a low obstacle (0.04 m box);
- a space: outside the room (no floor, never reachable).

Lines may differ in length (short lines end in outside tiles); blank lines before and after the
map and indentation shared by every line are ignored. Errors name the 1-based row (line of the
map) and column (character) of the offending tile.
"""

from __future__ import annotations

import collections
import textwrap
from dataclasses import dataclass

import numpy as np

Tile = tuple[int, int]
FLOOR, DIRT, BASE, WALL, OBSTACLE, OUTSIDE = ".", "d", "B", "#", "o", " "
CHARACTERS = (FLOOR, DIRT, BASE, WALL, OBSTACLE, OUTSIDE)
# Cardinal directions: heading (degrees, 0 = +x) -> tile step.
STEPS = {0: (1, 0), 90: (0, 1), 180: (-1, 0), 270: (0, -1)}


@dataclass(frozen=True)
class FloorPlan:
    """A parsed map: its grid size and the tiles of each kind, as (ix, iy)."""

    rows: int
    cols: int
    dirt: frozenset
    obstacles: frozenset
    walls: frozenset
    outside: frozenset
    bases: tuple  # in reading order (top line first, then left to right)

    @property
    def walkable(self) -> np.ndarray:
        """Bool [ix, iy]: floor, dirt and base tiles."""
        mask = np.ones((self.cols, self.rows), dtype=bool)
        for tile in self.obstacles | self.walls | self.outside:
            mask[tile] = False
        return mask


def where(tile: Tile, rows: int) -> str:
    """'row R, column C' (1-based, as the map is written) of tile (ix, iy)."""
    return f"row {rows - tile[1]}, column {tile[0] + 1}"


def parse_map(text: str) -> FloorPlan:
    """Parses and checks a map; a bad map is a ValueError naming the row and column at fault."""
    if not isinstance(text, str):
        raise ValueError(f"map must be a string of map lines, got {type(text).__name__}")
    lines = textwrap.dedent(text.expandtabs()).split("\n")
    while lines and not lines[0].strip():
        lines.pop(0)
    while lines and not lines[-1].strip():
        lines.pop()
    lines = [line.rstrip() for line in lines]
    if not lines:
        raise ValueError("map is empty; draw the room with '.', 'd', 'B', '#', 'o' and spaces")
    rows, cols = len(lines), max(len(line) for line in lines)
    kinds = {c: set() for c in CHARACTERS}
    bases = []
    for r, line in enumerate(lines):
        for c, char in enumerate(line.ljust(cols)):
            tile = (c, rows - 1 - r)
            if char not in kinds:
                raise ValueError(f"map row {r + 1}, column {c + 1}: unknown character {char!r}; use '.' clean, "
                                 "'d' dirty, 'B' base, '#' wall, 'o' obstacle or a space for outside")
            kinds[char].add(tile)
            if char == BASE:
                bases.append(tile)
    plan = FloorPlan(rows, cols, frozenset(kinds[DIRT]), frozenset(kinds[OBSTACLE]), frozenset(kinds[WALL]),
                     frozenset(kinds[OUTSIDE]), tuple(bases))
    _check(plan)
    return plan


def _check(plan: FloorPlan) -> None:
    walkable = plan.walkable
    if not walkable.any():
        raise ValueError("map has no floor: draw at least one '.', 'd' or 'B' tile")
    for ix, iy in sorted(zip(*np.nonzero(walkable)), key=lambda t: (-t[1], t[0])):
        for dx, dy in STEPS.values():
            if (ix + dx, iy + dy) in plan.outside:
                raise ValueError(f"map {where((ix, iy), plan.rows)}: floor touches the outside (a space); "
                                 "close the room with '#' walls")
    for base in plan.bases:
        if base_heading(base, walkable) is None:
            raise ValueError(f"map {where(base, plan.rows)}: a base must lie on the room's edge, with a wall "
                             "(or the arena's border) on one side and floor on the opposite side")
    reached = reachable(walkable, plan.bases or [_first(walkable)])
    for tile in sorted(plan.dirt, key=lambda t: (-t[1], t[0])):
        if not reached[tile]:
            raise ValueError(f"map {where(tile, plan.rows)}: this dirt cannot be reached from "
                             f"{'the base' if plan.bases else 'the rest of the floor'}; open a way to it")


def _first(walkable: np.ndarray) -> Tile:
    """The first walkable tile in reading order (top line first)."""
    cols, rows = walkable.shape
    return next((ix, iy) for iy in reversed(range(rows)) for ix in range(cols) if walkable[ix, iy])


def base_heading(tile: Tile, walkable: np.ndarray) -> int | None:
    """Heading (degrees) from a blocked side of ``tile`` into the room, or None when it is not on an edge.

    Blocked: a wall, obstacle, outside tile or the arena's border behind, a walkable tile in front.
    """
    cols, rows = walkable.shape

    def open_(ix, iy):
        return 0 <= ix < cols and 0 <= iy < rows and walkable[ix, iy]

    for heading, (dx, dy) in STEPS.items():
        if not open_(tile[0] - dx, tile[1] - dy) and open_(tile[0] + dx, tile[1] + dy):
            return heading
    return None


def reachable(walkable: np.ndarray, starts) -> np.ndarray:
    """Bool [ix, iy]: walkable tiles connected (4-neighbours) to any of ``starts``."""
    return path_lengths(walkable, starts) >= 0


def path_lengths(walkable: np.ndarray, starts) -> np.ndarray:
    """Int [ix, iy]: fewest tile moves from the nearest of ``starts`` over walkable tiles; -1 if unreachable."""
    cols, rows = walkable.shape
    distance = np.full((cols, rows), -1, dtype=np.int64)
    frontier = collections.deque()
    for tile in starts:
        distance[tile] = 0
        frontier.append(tile)
    while frontier:
        x, y = frontier.popleft()
        for dx, dy in STEPS.values():
            nx, ny = x + dx, y + dy
            if 0 <= nx < cols and 0 <= ny < rows and walkable[nx, ny] and distance[nx, ny] < 0:
                distance[nx, ny] = distance[x, y] + 1
                frontier.append((nx, ny))
    return distance


def merged_rectangles(mask: np.ndarray) -> list[tuple[int, int, int, int]]:
    """A few rectangles (ix0, iy0, ix1, iy1), ends exclusive, that exactly cover the True cells of ``mask``.

    Greedy: runs along x in each row, then each run grows along +y while the rows above repeat it.
    A wall of any shape becomes a handful of boxes instead of one box per tile.
    """
    remaining = np.array(mask, dtype=bool)
    cols, rows = remaining.shape
    rectangles = []
    for iy in range(rows):
        ix = 0
        while ix < cols:
            if not remaining[ix, iy]:
                ix += 1
                continue
            end = ix
            while end < cols and remaining[end, iy]:
                end += 1
            top = iy + 1
            while top < rows and remaining[ix:end, top].all():
                top += 1
            remaining[ix:end, iy:top] = False
            rectangles.append((ix, iy, end, top))
            ix = end
    return rectangles
