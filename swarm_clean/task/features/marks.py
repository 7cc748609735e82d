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

    ``grid()`` is the floor's state of marks (for a global ``state()`` and the renderer).
    """

    name = "marks"
    config = MarkConfig
    # who wrote a mark and the tile it names are left out of a learner's vector
    entries = (ObservationEntry("marks"), ObservationEntry("mark_writers", flat=False),
               ObservationEntry("mark_tiles", flat=False))

    def __init__(self, config: MarkConfig, n_robots: int, shape: tuple[int, int], perception: str = "cross",
                 patch_radius: int = 2):
        if perception not in PERCEPTION:
            raise ValueError(f"perception={perception!r} is not one of {list(PERCEPTION)}")
        self.config = config
        self.n_robots = n_robots
        self.shape = tuple(shape)
        self.patch_radius = patch_radius
        self._footprint = np.array(PERCEPTION[perception], dtype=np.int64)
        # the footprint cells inside the observation window (a radius below 1 hides the neighbours)
        self._window_footprint = [(int(dx), int(dy)) for dx, dy in PERCEPTION[perception]
                                  if abs(dx) <= patch_radius and abs(dy) <= patch_radius]
        self.has_payload = config.kind != "visited"
        ix, iy = np.meshgrid(np.arange(self.shape[0]), np.arange(self.shape[1]), indexing="ij")
        self._coords = np.stack([ix, iy], axis=-1)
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
        targets = None
        if self.config.kind == "target":
            targets = self._targets(task.tile_list, physics.robot_poses()[:, 2])
        elif self.config.kind == "dirt_seen":
            targets = self._nearest_dirt(task.tiles, task.maps.knowledge)
        self.step(task.tile_list, targets)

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
        ix, iy = task.tile_list[robot]
        r, side = self.patch_radius, 2 * self.patch_radius + 1
        cols, rows = self.shape
        strength = np.zeros((side, side), dtype=np.float32)
        tiles = np.full((side, side, 2), -1, dtype=np.int32) if self.has_payload else None
        writers = np.full((side, side), -1, dtype=np.int32)
        read_strength = self._read_strength
        for dx, dy in self._window_footprint:
            x, y = ix + dx, iy + dy
            if 0 <= x < cols and 0 <= y < rows and read_strength[x, y] > 0:
                strength[dx + r, dy + r] = read_strength[x, y]
                writers[dx + r, dy + r] = self._read_writer[x, y]
                if self.has_payload:
                    tiles[dx + r, dy + r] = self._read_payload[x, y]
        out = {"marks": strength, "mark_writers": writers}
        if self.has_payload:
            out["mark_tiles"] = tiles
        return out

    def global_state(self, task) -> np.ndarray:
        """Every tile's mark strength / ``MarkConfig.strength``, flattened [ix, iy] as the tiles are."""
        return self.strength.ravel() / self.config.strength

    def stats(self) -> dict:
        """deposits (marks laid), reads (perceived tiles holding a mark, summed over robots and
        steps), tiles_marked (tiles holding a mark now) and tiles_ever_marked."""
        return {"deposits": self._deposits, "reads": self._reads, "tiles_marked": int((self.strength > 0).sum()),
                "tiles_ever_marked": int(self._ever.sum())}

    # --- the floor ----------------------------------------------------------------------------
    def reset(self) -> None:
        """Clears every mark and counter."""
        self.strength = np.zeros(self.shape, dtype=np.float32)
        self.payload = np.full(self.shape + (2,), -1, dtype=np.int32)
        self.writer = np.full(self.shape, -1, dtype=np.int32)
        self._ever = np.zeros(self.shape, dtype=bool)
        self._read_strength = self.strength.copy()
        self._read_payload = self.payload.copy()
        self._read_writer = self.writer.copy()
        self._intent: dict[int, tuple[int, int] | None] = {}
        self._deposits = 0
        self._reads = 0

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
        if self.config.decay > 0:
            np.subtract(self.strength, self.config.decay, out=self.strength)
            np.maximum(self.strength, 0.0, out=self.strength)
            gone = self.strength <= 1e-6
            self.strength[gone] = 0.0
            self.writer[gone] = -1
            self.payload[gone] = -1
        self._read_strength[...] = self.strength  # what the robots read this step: the floor before it is marked
        self._read_writer[...] = self.writer
        if self.has_payload:
            self._read_payload[...] = self.payload
        self._reads += self._count_reads(tiles)
        cols, rows = self.shape
        for robot, (ix, iy) in enumerate(tiles):
            if not (0 <= ix < cols and 0 <= iy < rows):
                continue
            if self.has_payload:
                if targets is None or targets[robot] is None:
                    continue
                self.payload[ix, iy] = targets[robot]
            self.strength[ix, iy] = self.config.strength
            self.writer[ix, iy] = robot
            self._ever[ix, iy] = True
            self._deposits += 1

    def grid(self) -> dict[str, np.ndarray]:
        """The floor's marks now, [ix, iy]: ``strength`` (float32), ``writer`` (int32, -1 none) and,
        with a payload, ``tiles`` (int32 (cols, rows, 2), the tile each mark names, -1 none)."""
        out = {"strength": self.strength.copy(), "writer": self.writer.copy()}
        if self.has_payload:
            out["tiles"] = self.payload.copy()
        return out

    # --- internals ---------------------------------------------------------------------------
    def _count_reads(self, tiles) -> int:
        tiles = np.asarray(tiles, dtype=np.int64)
        cells = tiles[:, None, :] + self._footprint[None, :, :]  # (robots, footprint, 2)
        cols, rows = self.shape
        inside = (cells[..., 0] >= 0) & (cells[..., 0] < cols) & (cells[..., 1] >= 0) & (cells[..., 1] < rows)
        x, y = np.clip(cells[..., 0], 0, cols - 1), np.clip(cells[..., 1], 0, rows - 1)
        return int((inside & (self._read_strength[x, y] > 0)).sum())

    def _targets(self, tiles: list[tuple[int, int]], yaws: np.ndarray) -> list:
        """Each robot's declared target this step, else the tile ahead of it (None off the grid)."""
        out = []
        cols, rows = self.shape
        for robot, (ix, iy) in enumerate(tiles):
            if robot in self._intent:
                out.append(self._intent[robot])
                continue
            k = int(np.round(yaws[robot] / (np.pi / 2))) % 4
            dx, dy = ((1, 0), (0, 1), (-1, 0), (0, -1))[k]
            ahead = (ix + dx, iy + dy)
            out.append(ahead if 0 <= ahead[0] < cols and 0 <= ahead[1] < rows else None)
        self._intent = {}
        return out

    def _nearest_dirt(self, tiles: np.ndarray, knowledge: np.ndarray) -> list:
        """Each robot's nearest (Manhattan, ties: lowest ix then iy) tile its map shows DIRTY, or None."""
        out = []
        dirty = knowledge == int(TileState.DIRTY)
        for robot, tile in enumerate(tiles):
            if not dirty[robot].any():
                out.append(None)
                continue
            distance = np.abs(self._coords - tile).sum(axis=-1)
            distance = np.where(dirty[robot], distance, np.iinfo(np.int64).max)
            ix, iy = np.unravel_index(int(np.argmin(distance)), self.shape)
            out.append((int(ix), int(iy)))
        return out

