"""Marks on the floor: indirect communication (stigmergy) between robots, at no radio cost.

After every step's motion each robot deposits a mark on the tile its centre is on, and every
mark on the floor loses ``decay`` of its strength (linearly: a mark of strength ``s`` is gone
after ``ceil(s / decay)`` steps; ``decay=0`` keeps marks for the whole episode). A deposit sets
the tile's mark to ``strength`` (it refreshes, it does not add up) and overwrites what the mark
says. Within a step, old marks decay first, then the robots read the floor as they find it,
then they deposit, in robot order: a robot reads what others left on its tile before it
overwrites it (it never reads its own fresh mark), and when two robots share a tile the higher
robot id's mark is the one left.

Kinds, by what the mark says:

- ``"visited"``: only that someone was here (a pheromone); the payload is empty.
- ``"target"``: the tile the robot is heading for, as the indirect-communication seed writes the
  nearest landmark, so others can leave that tile to it. A policy that defines ``target()``
  (returning a tile (ix, iy) or None) gets it written: the evaluation loop hands it to
  ``Marks.intend`` before each step (``evaluate.run_episode``; the planners ``grassfire`` and
  ``cep`` define it). For a robot whose policy declared nothing that step (a learner behind
  the Gymnasium/PettingZoo adapters, say) the target is the tile ahead of it, where its next
  FORWARD would drive.
- ``"dirt_seen"``: the nearest tile (Manhattan distance from the robot) its private map shows
  DIRTY, left for others; a robot that knows no dirty tile deposits nothing.

Each mark also records the writer's robot id (so a planner can tell its own marks from others').
Robots read marks only on the tiles of their perception footprint (``TileMaps.perception``):
the observation entry ``marks`` is the (2r+1)^2 window around the robot, ``[dx, dy]`` as
``local_map``, holding the strength of each perceived mark (0 elsewhere and off the grid), and
``mark_writers`` (2r+1, 2r+1), the writer's id (-1 where none); kinds with a payload add
``mark_tiles`` (2r+1, 2r+1, 2), the tile each perceived mark names (-1 where none).

The rules are written once, in ``MarkFloor``: arrays with a leading arena axis, and the targets
(``tiles_ahead``, ``nearest_dirt``) likewise. The feature ``Marks`` runs one floor (B = 1); the
batch of tile arenas (``swarm_clean.task.batch.BatchEnv``) runs B floors with the same code. Only
the declared targets (``Marks.intend``) are the single feature's alone: in a batch no policy
declares one, so a batch's "target" marks name the tile ahead, as a single env's do for a learner.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np
from dm_env import specs

from swarm_clean.core.plain import check_number, from_mapping, to_dict
from swarm_clean.task.entries import ObservationEntry
from swarm_clean.task.feature import Feature, FeatureSetup
from swarm_clean.task.tilemaps import PERCEPTION, TileState

KINDS = ("visited", "target", "dirt_seen")


@dataclass(frozen=True)
class MarkConfig:
    """Marks on the floor (see the module docstring).

    Args:
      kind: "visited", "target" or "dirt_seen": what a mark says.
      decay: strength a mark loses per env step (linear, >= 0; 0 keeps marks all episode).
      strength: strength of a fresh mark (> 0).
    """

    kind: str = "visited"
    decay: float = 0.01
    strength: float = 1.0

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ValueError(f"MarkConfig.kind={self.kind!r} is not one of {list(KINDS)}")
        check_number("MarkConfig", "decay", self.decay, minimum=0)  # strength lost per step
        check_number("MarkConfig", "strength", self.strength, minimum=0, exclusive_minimum=True)

    @property
    def lifetime(self) -> float:
        """Steps a fresh mark lasts (math.inf when it never decays)."""
        return math.inf if self.decay == 0 else math.ceil(self.strength / self.decay - 1e-9)

    @classmethod
    def from_dict(cls, values: Mapping[str, Any]) -> "MarkConfig":
        """Builds a config from a mapping (e.g. YAML); an unknown key is a ValueError naming it."""
        return from_mapping(cls, values, "marks")

    def to_dict(self) -> dict[str, Any]:
        """The config as plain data (YAML/JSON friendly)."""
        return to_dict(self)


class Marks(Feature):
    """The floor's marks for one episode: deposit, decay, read; ``stats()["marks"]``.

    ``grid()`` is the floor's state of marks (for a global ``state()`` and the renderer). The rules are
    ``MarkFloor``'s, on one floor (B = 1).
    """

    name = "marks"
    config = MarkConfig
    # who wrote a mark and the tile it names are left out of a learner's vector
    entries = (ObservationEntry("marks"), ObservationEntry("mark_writers", flat=False),
               ObservationEntry("mark_tiles", flat=False))

    def __init__(self, config: MarkConfig, n_robots: int, shape: tuple[int, int], perception: str = "cross",
                 patch_radius: int = 2):
        self.floor = MarkFloor(config, 1, shape, perception, patch_radius)
        self.config = config
        self.n_robots = n_robots
        self.shape = tuple(shape)
        self.patch_radius = patch_radius
        self.has_payload = self.floor.has_payload
        self.reset()

    @classmethod
    def build(cls, setting: MarkConfig, setup: FeatureSetup) -> "Marks":
        """The marks ``make_env(marks=...)`` installs, read on the robots' perception footprint."""
        return cls(setting, setup.n_robots, setup.layout.shape, setup.perception, setup.patch_radius)

    # --- task feature hooks --------------------------------------------------------------------
    def episode_start(self, task, physics) -> None:
        """A new episode: a bare floor and zero counters."""
        self.reset()

    def after_motion(self, task, physics) -> None:
        """Decays every mark, lets each robot read its footprint, then each deposits on its tile."""
        tiles = np.asarray(task.tiles, dtype=np.int64)[None]
        quarters = np.round(physics.robot_poses()[:, 2] / (np.pi / 2)).astype(np.int64)[None] % 4
        targets = self.floor.targets(tiles, quarters, task.maps.knowledge[None])
        if self.config.kind == "target":
            for robot, tile in self._intent.items():  # the targets the robots' policies declared
                targets[0, robot] = (-1, -1) if tile is None else tile
        self._intent = {}
        self.floor.step(tiles, targets)
        self._windows = None

    def observation_spec(self, task) -> dict[str, Any]:
        """``marks`` and ``mark_writers`` (and, with a payload, ``mark_tiles``) windows."""
        side = 2 * self.patch_radius + 1
        out = {"marks": specs.BoundedArray((side, side), np.float32, 0.0, float(self.config.strength), name="marks"),
               "mark_writers": specs.BoundedArray((side, side), np.int32, -1, self.n_robots - 1, name="mark_writers")}
        if self.has_payload:
            out["mark_tiles"] = specs.BoundedArray((side, side, 2), np.int32, -1, max(self.shape) - 1,
                                                   name="mark_tiles")
        return out

    def observe(self, task, physics, robot: int) -> dict[str, np.ndarray]:
        """The marks robot ``robot`` read this step (the floor before this step's deposits), around its tile."""
        if self._windows is None:  # every robot's, once a step
            self._windows = self.floor.window(np.asarray(task.tiles, dtype=np.int64)[None])
        return {key: value[0, robot] for key, value in self._windows.items()}

    def global_state(self, task) -> np.ndarray:
        """Every tile's mark strength / ``MarkConfig.strength``, flattened [ix, iy] as the tiles are."""
        return self.floor.state()[0]

    def stats(self) -> dict:
        """deposits (marks laid), reads (perceived tiles holding a mark, summed over robots and
        steps), tiles_marked (tiles holding a mark now) and tiles_ever_marked."""
        return self.floor.stats(0)

    # --- the floor ----------------------------------------------------------------------------
    def reset(self) -> None:
        """Clears every mark and counter."""
        self.floor.reset()
        self._intent: dict[int, tuple[int, int] | None] = {}
        self._windows: dict[str, np.ndarray] | None = None  # what the robots read, (1, n, ...) per key

    def intend(self, robot: int, tile) -> None:
        """Robot ``robot``'s policy heads for ``tile`` (ix, iy) (None: nowhere); "target" marks write it."""
        if not 0 <= robot < self.n_robots:
            raise ValueError(f"robot must be in 0..{self.n_robots - 1}, got {robot}")
        if tile is not None:
            tile = (int(tile[0]), int(tile[1]))
            if not (0 <= tile[0] < self.shape[0] and 0 <= tile[1] < self.shape[1]):
                raise ValueError(f"target tile {tile} lies outside the {self.shape[0]}x{self.shape[1]} grid")
        self._intent[robot] = tile

    def step(self, tiles: list[tuple[int, int]], targets: list | None = None) -> None:
        """One step on the floor: decay, the robots on ``tiles`` (one per robot) read, then they deposit.

        ``targets``: the tile each robot's mark names (kinds with a payload; None entries deposit nothing).
        """
        named = None
        if targets is not None:
            named = np.array([(-1, -1) if tile is None else tile for tile in targets], dtype=np.int64)[None]
        self.floor.step(np.asarray(tiles, dtype=np.int64).reshape(1, -1, 2), named)
        self._windows = None

    def grid(self) -> dict[str, np.ndarray]:
        """The floor's marks now, [ix, iy]: ``strength`` (float32), ``writer`` (int32, -1 none) and,
        with a payload, ``tiles`` (int32 (cols, rows, 2), the tile each mark names, -1 none)."""
        out = {"strength": self.floor.strength[0].copy(), "writer": self.floor.writer[0].copy()}
        if self.has_payload:
            out["tiles"] = self.floor.payload[0].copy()
        return out


class MarkFloor:
    """The marks on B floors at once, arrays with a leading arena axis ([arena, ix, iy]): the rules of the
    module docstring, written once. ``Marks`` holds one with B = 1; the batch (``task.batch.BatchEnv``) one with B.

    ``strength`` (B, cols, rows) float32, ``writer`` int32 (-1 none), ``payload`` (B, cols, rows, 2)
    int32 (-1 none): the floor now; ``read_*`` the floor as the robots read it in the last step
    (before its deposits); ``deposits`` and ``reads`` (B,) the episode's counters.
    """

    def __init__(self, config: MarkConfig, n_arenas: int, shape: tuple[int, int], perception: str = "cross",
                 patch_radius: int = 2):
        if perception not in PERCEPTION:
            raise ValueError(f"perception={perception!r} is not one of {list(PERCEPTION)}")
        self.config, self.n_arenas, self.shape, self.patch_radius = config, n_arenas, tuple(shape), patch_radius
        self.has_payload = config.kind != "visited"
        self._footprint = np.array(PERCEPTION[perception], dtype=np.int64).reshape(-1, 2)
        # the footprint cells inside the observation window (a radius below 1 hides the neighbours), and
        # where each lies in the flattened window
        inside = (np.abs(self._footprint) <= patch_radius).all(axis=1)
        self._window_offsets = self._footprint[inside]
        side = 2 * patch_radius + 1
        dx, dy = self._window_offsets[:, 0] + patch_radius, self._window_offsets[:, 1] + patch_radius
        self._window_slots = dx * side + dy
        grid = (n_arenas,) + self.shape
        self.strength = np.zeros(grid, dtype=np.float32)
        self.payload = np.full(grid + (2,), -1, dtype=np.int32)
        self.writer = np.full(grid, -1, dtype=np.int32)
        self.ever = np.zeros(grid, dtype=bool)
        self.read_strength, self.read_payload, self.read_writer = \
            self.strength.copy(), self.payload.copy(), self.writer.copy()
        self.deposits = np.zeros(n_arenas, np.int64)
        self.reads = np.zeros(n_arenas, np.int64)
        self._first_cells = np.arange(n_arenas) * (self.shape[0] * self.shape[1])  # each arena's first flat index

    @property
    def _flat(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Flat views of the grids, one row per tile (made at each use: a copy or pickle keeps no stale view)."""
        return self.strength.reshape(-1), self.writer.reshape(-1), self.payload.reshape(-1, 2)

    @property
    def _flat_read(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return self.read_strength.reshape(-1), self.read_writer.reshape(-1), self.read_payload.reshape(-1, 2)

    def reset(self, arenas=slice(None)) -> None:
        """Clears every mark and counter of ``arenas`` (an index, a mask or a slice; default all)."""
        for grid in (self.strength, self.read_strength):
            grid[arenas] = 0.0
        for grid in (self.payload, self.writer, self.read_payload, self.read_writer):
            grid[arenas] = -1
        self.ever[arenas] = False
        self.deposits[arenas] = 0
        self.reads[arenas] = 0

    def step(self, tiles: np.ndarray, targets: np.ndarray | None = None, live: np.ndarray | None = None) -> None:
        """One step of the ``live`` arenas (default all): decay, the robots on ``tiles`` (B, n, 2) read, then
        they deposit in robot order. ``targets`` (B, n, 2): the tile each robot's mark names (kinds with a
        payload; -1 deposits nothing)."""
        live = np.ones(self.n_arenas, bool) if live is None else np.asarray(live, bool)
        here = live[:, None, None]
        stepping = True if live.all() else here  # the arenas that step (numpy is far faster given True than all True)
        strength, writer, payload = self._flat
        if self.config.decay > 0:
            np.subtract(self.strength, self.config.decay, out=self.strength, where=stepping)
            np.maximum(self.strength, 0.0, out=self.strength)
            # the marks that fade out now (a tile without a mark has no writer and names no tile already)
            gone = np.flatnonzero((self.strength <= 1e-6) & (self.writer >= 0) & here)
            strength[gone] = 0.0
            writer[gone] = -1
            payload[gone] = -1
        # what the robots read: the floor before it is marked
        np.copyto(self.read_strength, self.strength, where=stepping)
        np.copyto(self.read_writer, self.writer, where=stepping)
        if self.has_payload:
            np.copyto(self.read_payload, self.payload, where=True if stepping is True else here[..., None])
        self.reads += self._count_reads(tiles) * live
        cell, lays = self._cells(tiles, _HERE)
        cell, lays = cell[..., 0], lays[..., 0] & live[:, None]
        if self.has_payload:
            lays &= targets is not None and targets[..., 0] >= 0
        cells, robots = cell[lays], np.nonzero(lays)[1].astype(np.int32)
        strength[cells] = self.config.strength
        self.ever.reshape(-1)[cells] = True
        # robots deposit in robot order: where several share a tile, the highest id's mark is left
        writer[cells] = -1
        np.maximum.at(writer, cells, robots)
        if self.has_payload:
            last = writer[cells] == robots
            payload[cells[last]] = targets[lays][last]
        self.deposits += lays.sum(axis=1)

    def window(self, tiles: np.ndarray, arenas: np.ndarray | None = None) -> dict[str, np.ndarray]:
        """What the robots on ``tiles`` (len(arenas), n, 2) of ``arenas`` (default all) read, their windows
        [dx, dy] (len(arenas), n, 2r+1, 2r+1): ``marks``, ``mark_writers`` and, with a payload, ``mark_tiles``."""
        side = 2 * self.patch_radius + 1
        shape = tiles.shape[:2] + (side * side,)
        read_strength, read_writer, read_payload = self._flat_read
        cell, inside = self._cells(tiles, self._window_offsets, arenas)  # (len(arenas), n, window footprint)
        seen = read_strength.take(cell)
        marked = inside & (seen > 0)
        strength = np.zeros(shape, dtype=np.float32)
        strength[..., self._window_slots] = np.where(marked, seen, 0)
        writers = np.full(shape, -1, dtype=np.int32)
        writers[..., self._window_slots] = np.where(marked, read_writer.take(cell), -1)
        out = {"marks": strength.reshape(shape[:2] + (side, side)),
               "mark_writers": writers.reshape(shape[:2] + (side, side))}
        if self.has_payload:
            named = np.full(shape + (2,), -1, dtype=np.int32)
            named[..., self._window_slots, :] = np.where(marked[..., None], read_payload.take(cell, axis=0), -1)
            out["mark_tiles"] = named.reshape(shape[:2] + (side, side, 2))
        return out

    def targets(self, tiles: np.ndarray, quarters: np.ndarray, knowledge: np.ndarray) -> np.ndarray | None:
        """(B, n, 2) the tile each robot's mark names, by the kind, for robots on ``tiles`` (B, n, 2) heading
        ``quarters`` (B, n) with the private maps ``knowledge`` (B, n, cols, rows): the tile ahead ("target",
        for a robot whose policy declares none), the nearest it knows DIRTY ("dirt_seen"); None ("visited")."""
        if self.config.kind == "target":
            return tiles_ahead(tiles, quarters, self.shape)
        if self.config.kind == "dirt_seen":
            return nearest_dirt(knowledge, tiles)
        return None

    def stats(self, arena: int = 0) -> dict:
        """Arena ``arena``'s ``Marks.stats()``."""
        return {"deposits": int(self.deposits[arena]), "reads": int(self.reads[arena]),
                "tiles_marked": int((self.strength[arena] > 0).sum()), "tiles_ever_marked": int(self.ever[arena].sum())}

    def state(self) -> np.ndarray:
        """(B, cols * rows): every tile's mark strength / ``MarkConfig.strength``, flattened [ix, iy]."""
        return self.strength.reshape(self.n_arenas, -1) / self.config.strength

    def _cells(self, tiles: np.ndarray, offsets: np.ndarray, arenas: np.ndarray | None = None):
        """The tiles ``offsets`` (F, 2) away from each robot on ``tiles`` (len(arenas), n, 2) of ``arenas``
        (default all): (len(arenas), n, F) flat indices into the (B, cols, rows) grids (clipped onto the
        grid), and whether each lies on the grid."""
        cols, rows = self.shape
        x, y = tiles[..., 0, None] + offsets[:, 0], tiles[..., 1, None] + offsets[:, 1]
        inside = (x >= 0) & (x < cols) & (y >= 0) & (y < rows)
        first = self._first_cells if arenas is None else np.asarray(arenas) * (cols * rows)
        np.minimum(np.maximum(x, 0, out=x), cols - 1, out=x)
        np.minimum(np.maximum(y, 0, out=y), rows - 1, out=y)
        x *= rows
        x += y
        x += first[:, None, None]
        return x, inside

    def _count_reads(self, tiles: np.ndarray) -> np.ndarray:
        """(B,) the perceived tiles holding a mark, summed over each arena's robots."""
        cell, inside = self._cells(tiles, self._footprint)
        return (inside & (self._flat_read[0].take(cell) > 0)).sum(axis=(1, 2))


_HERE = np.zeros((1, 2), dtype=np.int64)  # the offset of a robot's own tile
_AHEAD = np.array([(1, 0), (0, 1), (-1, 0), (0, -1)], dtype=np.int64)  # the tile ahead per heading quarter


def tiles_ahead(tiles: np.ndarray, quarters: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """(B, n, 2) the tile ahead of each robot on ``tiles`` (B, n, 2) heading ``quarters`` (B, n; 0 is +x,
    counter-clockwise), where its next FORWARD would drive; -1 where that is off the grid."""
    ahead = tiles + _AHEAD[quarters]
    off = (ahead[..., 0] < 0) | (ahead[..., 0] >= shape[0]) | (ahead[..., 1] < 0) | (ahead[..., 1] >= shape[1])
    ahead[off] = -1
    return ahead


def nearest_dirt(knowledge: np.ndarray, tiles: np.ndarray) -> np.ndarray:
    """(B, n, 2) each robot's nearest (Manhattan, ties: lowest ix then iy) tile its map ``knowledge`` (B, n, cols,
    rows) shows DIRTY, from ``tiles`` (B, n, 2); -1 for a robot that knows no dirty tile."""
    cols, rows = knowledge.shape[-2:]
    size = cols * rows
    far = (cols + rows) * size  # beyond every dirty tile's key
    kind = np.int32 if far < 2 ** 30 else np.int64
    # one key per tile, distance * size + flat index, so the smallest is the nearest and, among those, the first
    key = (knowledge != int(TileState.DIRTY)) * kind(far)
    key += (np.abs(np.arange(cols, dtype=kind) - tiles[..., 0, None].astype(kind)) * kind(size))[..., :, None]
    key += (np.abs(np.arange(rows, dtype=kind) - tiles[..., 1, None].astype(kind)) * kind(size))[..., None, :]
    key += np.arange(size, dtype=kind).reshape(cols, rows)
    best = key.reshape(tiles.shape[:2] + (-1,)).min(axis=-1)
    flat = (best % size).astype(np.int64)
    out = np.stack([flat // rows, flat % rows], axis=-1)
    out[best >= far] = -1
    return out
