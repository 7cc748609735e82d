"""A LiDAR ring on every robot, and the occupancy mapping it feeds into the robot's private map.

``beams`` rays, evenly spread over 360 degrees, beam 0 straight ahead and counter-clockwise from
there, cast from the robot's centre once per env step (after the motion, not every physics
step) at ``HEIGHT`` above the floor: below the top of the 0.04 m obstacles, so the ring sees
walls, obstacles and other robots; horizontal rays never meet the floor. Walls and obstacles
(the arena's geom group 0) are found by MuJoCo's ``mj_multiRay``, one call per robot; other
robots by the exact intersection of the ray with their shells' circles (the robot's own wheels
would shadow rays cast from its centre through MuJoCo, and these are the same cylinders). A reading is the
distance from the robot's centre to the first surface, plus Gaussian noise of ``noise`` metres
from the feature's own seeded stream, clipped to [0, range]; nothing within range reads ``range``.

Occupancy mapping (the seed's chapter 3.4.3): along each beam, tiles the robot's private map
holds as UNKNOWN become ``TileState.FREE`` (floor, dirt not yet seen) up to ``margin`` before the
reading; the tile ``margin`` beyond a reading that hit a wall or an obstacle becomes OBSTACLE
unless the robot's own ground sensing has seen it as floor. Hits on robots mark nothing: they
move. Entries are stamped with the env step, like perception. The tile of a hit is found by
stepping ``margin`` from the measured point into the surface, along its normal (MuJoCo reports
it; a real robot estimates it from neighbouring beams): a beam that clips a box's corner then
still marks the box, not the floor beside it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np
from dm_env import specs

from swarm_clean.core import epuck
from swarm_clean.core.plain import check_number, from_mapping, to_dict
from swarm_clean.maps.arena import ArenaLayout
from swarm_clean.task.entries import ObservationEntry
from swarm_clean.task.feature import Feature, FeatureSetup
from swarm_clean.task.tilemaps import TileState

HEIGHT = 0.033  # m, the IR ring's height: under the obstacles' 0.04 m tops


@dataclass(frozen=True)
class LidarConfig:
    """The LiDAR ring: number of beams, range (m), Gaussian noise (m); ``mapping`` feeds the private maps."""

    beams: int = 36
    range: float = 2.0
    noise: float = 0.01
    mapping: bool = True

    def __post_init__(self):
        check_number("LidarConfig", "beams", self.beams, minimum=1, integer=True)
        check_number("LidarConfig", "range", self.range, minimum=0)  # metres
        check_number("LidarConfig", "noise", self.noise, minimum=0)  # metres
        if not self.range > epuck.BODY_RADIUS:
            raise ValueError(f"LidarConfig.range must exceed the robot's radius ({epuck.BODY_RADIUS} m), "
                             f"got {self.range}")
        if not isinstance(self.mapping, (bool, np.bool_)):
            raise ValueError(f"LidarConfig.mapping must be true or false, got {self.mapping!r}")

    @classmethod
    def from_dict(cls, values: Mapping[str, Any]) -> "LidarConfig":
        """Builds a config from a mapping (e.g. YAML); an unknown key is a ValueError naming it."""
        return from_mapping(cls, values, "lidar")

    def to_dict(self) -> dict[str, Any]:
        """The config as plain data."""
        return to_dict(self)


class Lidar(Feature):
    """Every robot's LiDAR readings, and the tiles they map."""

    name = "lidar"
    config = LidarConfig
    entries = (ObservationEntry("lidar", scale=0.5),)  # metres within a room of a few metres: halved, near [0, 1]

    def __init__(self, config: LidarConfig, n_robots: int, layout: ArenaLayout,
                 random: np.random.RandomState | None = None):
        self.config = config
        self.n_robots = n_robots
        self.layout = layout
        self.random = random if random is not None else np.random.RandomState()
        self.angles = 2 * np.pi * np.arange(config.beams) / config.beams
        self.margin = layout.spec.tile_size / 4
        # Sample points along a beam for the free cells: 4 per tile side.
        self._samples = np.arange(0.0, config.range, layout.spec.tile_size / 4)
        self._truth_blocked = layout.obstacle_mask()
        self._beam_robot = np.repeat(np.arange(n_robots), config.beams).reshape(n_robots, config.beams)
        self._sample_robot = np.repeat(self._beam_robot[:, :, None], self._samples.size, axis=2)
        self.distances = np.full((n_robots, config.beams), float(config.range))
        self.hit_static = np.zeros((n_robots, config.beams), dtype=bool)
        self.normals = np.zeros((n_robots, config.beams, 2))

    @classmethod
    def build(cls, setting: LidarConfig, setup: FeatureSetup) -> "Lidar":
        """The LiDAR ``make_env(lidar=...)`` installs."""
        return cls(setting, setup.n_robots, setup.layout)

    # --- task feature hooks --------------------------------------------------------------------
    def episode_start(self, task, physics) -> None:
        """Clears the counters; the robots take their first scan where they stand."""
        self.mapped = np.zeros((self.n_robots,) + self.layout.shape, dtype=bool)
        self._scan_and_map(task, physics)

    def after_motion(self, task, physics) -> None:
        """One scan per robot after the motion; its readings update the robot's private map."""
        self._scan_and_map(task, physics)

    def reseed(self, seed) -> None:
        """Restarts the readings' noise stream."""
        self.random = np.random.RandomState(np.random.MT19937(np.random.SeedSequence(seed)))

    def observation_spec(self, task) -> dict[str, Any]:
        """lidar (beams,) metres; the private maps' bounds widen to hold FREE."""
        side = 2 * task.maps.patch_radius + 1
        top = int(max(TileState))
        return {
            "lidar": specs.BoundedArray((self.config.beams,), np.float64, 0.0, self.config.range, name="lidar"),
            "local_map": specs.BoundedArray((side, side), np.int8, 0, top, name="local_map"),
            "private_map": specs.BoundedArray(self.layout.shape, np.int8, 0, top, name="private_map"),
        }

    def observe(self, task, physics, robot: int) -> dict[str, np.ndarray]:
        """Robot ``robot``'s last readings, beam 0 ahead, counter-clockwise."""
        return {"lidar": self.distances[robot].copy()}

    def stats(self) -> dict:
        """Per robot: tiles the LiDAR mapped, and the share of them whose map entry (blocked or
        not) matches the ground truth now."""
        accuracy = []
        for i in range(self.n_robots):
            mapped = self.mapped[i]
            if not mapped.any():
                accuracy.append(1.0)
                continue
            believed = self._knowledge[i][mapped] == int(TileState.OBSTACLE)
            accuracy.append(float((believed == self._truth_blocked[mapped]).mean()))
        return {"cells_mapped": self.mapped.sum(axis=(1, 2)).tolist(), "mapping_accuracy": accuracy}

    # --- the scan ------------------------------------------------------------------------------
    def scan(self, physics) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(n, beams) noisy distances (m) from each robot's centre, (n, beams) True where a wall or
        obstacle was hit, and (n, beams, 2) the surface normals (x, y) there."""
        config, n, beams = self.config, self.n_robots, self.config.beams
        poses = np.array(physics.pose_list())
        angles = self.angles[None, :] + poses[:, 2:3]
        dirs = np.stack([np.cos(angles), np.sin(angles)], axis=2)  # (n, beams, 2)
        distances, normals = physics.cast_static_rays(poses, dirs, float(config.range), HEIGHT)
        static = distances < config.range
        if n > 1:  # other robots' shells: circles of BODY_RADIUS around their centres
            offsets = poses[None, :, :2] - poses[:, None, :2]  # (n, n, 2): robot j seen from robot i
            along = np.einsum("ibk,ijk->ibj", dirs, offsets)  # (n, beams, n)
            miss2 = (offsets ** 2).sum(axis=2)[:, None, :] - along ** 2
            inside = epuck.BODY_RADIUS ** 2 - miss2
            reach = np.where((inside >= 0) & (along > 0), along - np.sqrt(np.maximum(inside, 0.0)), np.inf)
            reach[np.arange(n), :, np.arange(n)] = np.inf  # not itself
            nearest = reach.min(axis=2)
            robot_first = nearest < distances
            distances = np.where(robot_first, nearest, distances)
            static &= ~robot_first
        if config.noise > 0:
            hit = distances < config.range
            distances[hit] += config.noise * self.random.standard_normal(int(hit.sum()))
            np.clip(distances, 0.0, config.range, out=distances)
        return distances, static, normals

    def _scan_and_map(self, task, physics) -> None:
        self.distances, self.hit_static, self.normals = self.scan(physics)
        self._knowledge = task.maps.knowledge
        if self.config.mapping:
            self._map(task, np.array(physics.pose_list()))

    def _map(self, task, poses: np.ndarray) -> None:
        """Marks FREE along every beam and OBSTACLE at wall/obstacle hits, in each robot's private map."""
        maps = task.maps
        cols, rows = self.layout.shape
        per_tile = 1.0 / self.layout.spec.tile_size
        angles = self.angles[None, :] + poses[:, 2:3]
        dirs = np.stack([np.cos(angles), np.sin(angles)], axis=2)  # (n, beams, 2)
        origin = (poses[:, None, :2] + np.array(self.layout.size) / 2) * per_tile  # in tiles
        # Free: points along each beam up to margin before its reading; hits: margin into the surface.
        open_ = self._samples[None, None, :] <= (self.distances - self.margin)[:, :, None]  # (n, beams, samples)
        along = origin[:, :, None, :] + dirs[:, :, None, :] * (self._samples * per_tile)[None, None, :, None]
        hit = self.hit_static
        ends = origin + (dirs * self.distances[:, :, None] - self.margin * self.normals) * per_tile
        n_free = int(open_.sum())
        tiles = np.floor(np.concatenate([along[open_], ends[hit]])).astype(np.int64)
        robots = np.concatenate([self._sample_robot[open_], self._beam_robot[hit]])
        inside = (tiles[:, 0] >= 0) & (tiles[:, 0] < cols) & (tiles[:, 1] >= 0) & (tiles[:, 1] < rows)
        cells = (robots * cols + tiles[:, 0]) * rows + tiles[:, 1]
        knowledge, learned_at, mapped = maps.knowledge.reshape(-1), maps.learned_at.reshape(-1), self.mapped.reshape(-1)
        free_cells, hit_cells = cells[:n_free][inside[:n_free]], cells[n_free:][inside[n_free:]]
        free_cells = free_cells[knowledge[free_cells] == int(TileState.UNKNOWN)]
        knowledge[free_cells] = int(TileState.FREE)
        current = knowledge[hit_cells]
        hit_cells = hit_cells[(current == int(TileState.UNKNOWN)) | (current == int(TileState.FREE))]
        knowledge[hit_cells] = int(TileState.OBSTACLE)
        for changed in (free_cells, hit_cells):
            learned_at[changed] = task.step_index
            mapped[changed] = True
