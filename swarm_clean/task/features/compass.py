"""TargetCompass: a whole-map summary observation, the way to the nearest tile a robot believes unfinished.

The local patch shows a robot only the 5 x 5 tiles around it; once its neighbourhood is clean it
has nothing to steer by, and the last dirty tiles of a floor are found by chance. The compass
adds one observation entry, ``nearest_target``, computed from the robot's own private map: the
nearest tile (Manhattan distance between tiles, ignoring obstacles) that the robot believes
DIRTY or whose dirt it has never sensed (UNKNOWN, or FREE: seen by a LiDAR), as four numbers:

- ``forward``, ``left``: the offset to that tile in the robot's frame (metres along its heading
  and to its left), divided by the floor's larger side;
- ``distance``: the Manhattan distance in tiles, divided by cols + rows;
- ``found``: 1.0, or all four 0.0 when the robot believes every tile is done.

With ``observation="portable"`` nothing may depend on the floor's size: the offsets are then in
units of ``PORTABLE_TILES`` (10) tiles and the distance in twice that, each clipped to [-1, 1] —
on a 10 x 10 floor the same numbers as the floor-scaled compass.

Ties are broken by the lowest (ix, iy). It uses no radio and no randomness.
"""

from __future__ import annotations

import math

import numpy as np
from dm_env import specs

from swarm_clean.task.entries import ObservationEntry
from swarm_clean.task.feature import Feature, FeatureSetup
from swarm_clean.task.tilemaps import TileState


PORTABLE_TILES = 10  # the portable compass's unit: the reference floor's side, in tiles


def scales(layout, observation: str) -> tuple[float, float]:
    """(length scale in metres, distance scale in tiles) of the compass for this floor and observation mode."""
    if observation == "portable":
        return PORTABLE_TILES * layout.spec.tile_size, 2.0 * PORTABLE_TILES
    return float(max(layout.size)), float(sum(layout.shape))


class TargetCompass(Feature):
    """Adds ``nearest_target`` (forward, left, distance, found) to every robot's observation."""

    name = "compass"
    config = bool  # make_env(compass=True)
    entries = (ObservationEntry("nearest_target"),)

    def __init__(self, layout, observation: str = "local"):
        cols, rows = layout.shape
        ix, iy = np.meshgrid(np.arange(cols), np.arange(rows), indexing="ij")
        self._ix, self._iy = ix.ravel(), iy.ravel()
        self._tile_size = layout.spec.tile_size
        self._length_scale, self._distance_scale = scales(layout, observation)

    @classmethod
    def build(cls, setting: bool, setup: FeatureSetup) -> "TargetCompass":
        """The compass ``make_env(compass=True)`` installs (in tiles with the portable observation)."""
        return cls(setup.layout, setup.observation)

    def observation_spec(self, task) -> dict:
        """One (4,) float entry; offsets lie in [-1, 1], distance and found in [0, 1]."""
        return {"nearest_target": specs.BoundedArray((4,), np.float64, -1.0, 1.0, name="nearest_target")}

    def observe(self, task, physics, robot: int) -> dict[str, np.ndarray]:
        """The compass reading of robot ``robot`` from its private map."""
        knowledge = task.maps.knowledge[robot].ravel()
        targets = np.flatnonzero((knowledge == TileState.DIRTY) | (knowledge == TileState.UNKNOWN)
                                 | (knowledge == TileState.FREE))
        if targets.size == 0:
            return {"nearest_target": np.zeros(4)}
        tx, ty = task.tile_list[robot]
        dx, dy = self._ix[targets] - tx, self._iy[targets] - ty
        distance = np.abs(dx) + np.abs(dy)
        k = int(np.argmin(distance))  # flat order is (ix, iy)-lexicographic: the lowest tile wins ties
        yaw = physics.robot_pose(robot)[2]
        ox, oy = dx[k] * self._tile_size, dy[k] * self._tile_size
        forward = (math.cos(yaw) * ox + math.sin(yaw) * oy) / self._length_scale
        left = (-math.sin(yaw) * ox + math.cos(yaw) * oy) / self._length_scale
        reading = np.array([forward, left, distance[k] / self._distance_scale, 1.0])
        return {"nearest_target": np.clip(reading, -1.0, 1.0)}
