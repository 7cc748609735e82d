"""A LiDAR ring on every robot, and the occupancy mapping it feeds into the robot's private map.

``beams`` rays, evenly spread over 360 degrees, beam 0 straight ahead and counter-clockwise from
there, cast with MuJoCo's ``mj_ray`` once per env step (after the motion, not every physics
step) at ``HEIGHT`` above the floor: below the top of the 0.04 m obstacles, so the ring sees
walls, obstacles and other robots; horizontal rays never meet the floor. A reading is the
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

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Mapping

import mujoco
import numpy as np
from dm_env import specs

from swarm_clean import epuck
from swarm_clean.arena import ArenaLayout
from swarm_clean.features import Feature
from swarm_clean.tilemaps import TileState

HEIGHT = 0.033  # m, the IR ring's height: under the obstacles' 0.04 m tops
_START = epuck.BODY_RADIUS + 0.002  # rays start just outside the shell, so they never hit their own robot


@dataclass(frozen=True)
class LidarConfig:
    """The LiDAR ring: number of beams, range (m), Gaussian noise (m); ``mapping`` feeds the private maps."""

    beams: int = 36
    range: float = 2.0
    noise: float = 0.01
    mapping: bool = True

    def __post_init__(self):
        if isinstance(self.beams, bool) or not isinstance(self.beams, (int, np.integer)) or self.beams < 1:
            raise ValueError(f"LidarConfig.beams must be a positive integer, got {self.beams!r}")
        for name in ("range", "noise"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) \
                    or value < 0:
                raise ValueError(f"LidarConfig.{name} must be a finite number >= 0 (metres), got {value!r}")
        if not self.range > _START:
            raise ValueError(f"LidarConfig.range must exceed the robot's radius ({_START:.3f} m), got {self.range}")
        if not isinstance(self.mapping, (bool, np.bool_)):
            raise ValueError(f"LidarConfig.mapping must be true or false, got {self.mapping!r}")

    @classmethod
    def from_dict(cls, values: Mapping[str, Any]) -> "LidarConfig":
        """Builds a config from a mapping (e.g. YAML); an unknown key is a ValueError naming it."""
        if not isinstance(values, Mapping):
            raise ValueError(f"lidar config must be a mapping of LidarConfig fields, got {type(values).__name__}")
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(values) - known)
        if unknown:
            raise ValueError(f"unknown lidar key(s) {unknown}; valid keys are {sorted(known)}")
        return cls(**values)

    def to_dict(self) -> dict[str, Any]:
        """The config as plain data."""
        return dataclasses.asdict(self)


class Lidar(Feature):
    """Every robot's LiDAR readings, and the tiles they map."""

    name = "lidar"
    stream = 3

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
        self.distances = np.full((n_robots, config.beams), float(config.range))
        self.hit_static = np.zeros((n_robots, config.beams), dtype=bool)
        self.normals = np.zeros((n_robots, config.beams, 2))

    # --- task feature hooks --------------------------------------------------------------------
    def episode_start(self, task, physics) -> None:
        """Clears the counters; the robots take their first scan where they stand."""
        self.mapped = np.zeros((self.n_robots,) + self.layout.shape, dtype=bool)
        self.cells_mapped = np.zeros(self.n_robots, dtype=np.int64)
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
        return {"cells_mapped": self.cells_mapped.tolist(), "mapping_accuracy": accuracy}

    # --- the scan ------------------------------------------------------------------------------
    def scan(self, physics) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(n, beams) noisy distances (m) from each robot's centre, (n, beams) True where a wall or
        obstacle was hit, and (n, beams, 2) the surface normals (x, y) there."""
        config = self.config
        model, data = physics.model.ptr, physics.data.ptr
        geom_body = model.geom_bodyid
        distances = np.full((self.n_robots, config.beams), float(config.range))
        static = np.zeros((self.n_robots, config.beams), dtype=bool)
        normals = np.zeros((self.n_robots, config.beams, 2))
        geomid = np.zeros(1, dtype=np.int32)
        reach = config.range - _START
        point, direction, normal = np.zeros(3), np.zeros(3), np.zeros(3)
        point[2] = HEIGHT
        for i, (x, y, yaw) in enumerate(physics.pose_list()):
            for k, angle in enumerate((self.angles + yaw).tolist()):
                c, s = math.cos(angle), math.sin(angle)
                point[0], point[1] = x + _START * c, y + _START * s
                direction[0], direction[1] = c, s
                found = mujoco.mj_ray(model, data, point, direction, None, 1, -1, geomid, normal)
                if 0.0 <= found <= reach:
                    distances[i, k] = _START + found
                    if geom_body[geomid[0]] == 0:  # world-body geoms: walls and obstacles
                        static[i, k] = True
                        normals[i, k] = normal[0], normal[1]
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
        maps, step = task.maps, task.step_index
        knowledge, learned_at = maps.knowledge, maps.learned_at
        cols, rows = self.layout.shape
        half = np.array(self.layout.size) / 2
        per_tile = 1.0 / self.layout.spec.tile_size
        unknown, free, obstacle = int(TileState.UNKNOWN), int(TileState.FREE), int(TileState.OBSTACLE)
        for i, (x, y, yaw) in enumerate(poses):
            angles = self.angles + yaw
            dirs = np.stack([np.cos(angles), np.sin(angles)], axis=1)  # (beams, 2)
            reach = self.distances[i]
            along = self._samples[None, :]  # (1, samples)
            open_ = along <= (reach - self.margin)[:, None]  # (beams, samples)
            points = np.array([x, y]) + dirs[:, None, :] * along[..., None]  # (beams, samples, 2)
            cells = np.floor((points[open_] + half) * per_tile).astype(np.int64)
            hit = self.hit_static[i]
            ends = np.array([x, y]) + dirs[hit] * reach[hit][:, None] - self.margin * self.normals[i, hit]
            hit_cells = np.floor((ends + half) * per_tile).astype(np.int64)
            own, stamp, marked = knowledge[i], learned_at[i], self.mapped[i]
            for group, new_state, overwrite in ((cells, free, (unknown,)), (hit_cells, obstacle, (unknown, free))):
                inside = (group[:, 0] >= 0) & (group[:, 0] < cols) & (group[:, 1] >= 0) & (group[:, 1] < rows)
                ix, iy = group[inside, 0], group[inside, 1]
                change = np.isin(own[ix, iy], overwrite)
                ix, iy = ix[change], iy[change]
                if ix.size:
                    own[ix, iy] = new_state
                    stamp[ix, iy] = step
                    fresh = ~marked[ix, iy]
                    marked[ix, iy] = True
                    self.cells_mapped[i] += int(np.unique(ix[fresh] * rows + iy[fresh]).size)


def make_lidar(config: LidarConfig | Mapping[str, Any], n_robots: int, layout: ArenaLayout) -> Lidar:
    """The LiDAR ``make_env(lidar=...)`` installs; ``config`` may be a LidarConfig or its mapping."""
    if isinstance(config, Mapping):
        config = LidarConfig.from_dict(config)
    if not isinstance(config, LidarConfig):
        raise ValueError(f"lidar must be a LidarConfig, a mapping of its fields, or None; got {type(config).__name__}")
    return Lidar(config, n_robots, layout)
