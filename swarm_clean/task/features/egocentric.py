"""EgoMap: the robot's private-map patch turned to its heading, so that ahead is always the same cells.

The local observation's ``local_map`` is the (2r+1)^2 window of the robot's private map in the
floor's frame (``[dx, dy]``); a network must combine it with the heading to know what lies ahead.
``ego_map`` is the same window in the robot's frame: ``ego_map[r + f, r + l]`` is the tile ``f``
tiles ahead and ``l`` tiles to the left of the robot (negative: behind, to the right), read from
the private map (off-grid: OBSTACLE), with the heading taken as the nearest of the four cardinal
ones (the discrete primitives keep a robot within 1.5 degrees of one). ``ego_map[r + 1, r]`` is
the tile a FORWARD drives into. Same values and scale as ``local_map`` (TileState, times 1/3 in a
learner's vector). It uses no radio and no randomness.
"""

from __future__ import annotations

import math

import numpy as np
from dm_env import specs

from swarm_clean.task.entries import ObservationEntry
from swarm_clean.task.feature import Feature, FeatureSetup
from swarm_clean.task.tilemaps import TileState, window

_STATE_MAX = max(int(state) for state in TileState)
# Per heading quarter (yaw = q * pi / 2): the unit step ahead and the unit step to the left, in tiles.
AHEAD = np.array([(1, 0), (0, 1), (-1, 0), (0, -1)], dtype=np.int64)
LEFT = np.array([(0, 1), (-1, 0), (0, -1), (1, 0)], dtype=np.int64)


def ego_indices(radius: int) -> np.ndarray:
    """(4, 2, side, side) ints: for heading quarter q, the world patch's [dx, dy] of each ego cell [f, l]."""
    offsets = np.arange(-radius, radius + 1)
    f, l = np.meshgrid(offsets, offsets, indexing="ij")
    out = np.empty((4, 2) + f.shape, np.int64)
    for q in range(4):
        out[q, 0] = radius + f * AHEAD[q, 0] + l * LEFT[q, 0]
        out[q, 1] = radius + f * AHEAD[q, 1] + l * LEFT[q, 1]
    return out


def quarter(yaw: float) -> int:
    """The cardinal heading nearest ``yaw`` (radians) as a quarter 0..3 (0: +x, 1: +y, ...)."""
    return round(yaw / (math.pi / 2)) % 4


class EgoMap(Feature):
    """Adds ``ego_map``, the private-map patch in the robot's frame, to every robot's observation."""

    name = "ego_map"
    config = bool  # make_env(ego_map=True)
    entries = (ObservationEntry("ego_map", scale=1.0 / 3.0),)

    def __init__(self, radius: int):
        self.radius = radius
        self._index = ego_indices(radius)

    @classmethod
    def build(cls, setting: bool, setup: FeatureSetup) -> "EgoMap":
        """The egocentric patch, as large as the local map's (``patch_radius``)."""
        return cls(setup.patch_radius)

    def observation_spec(self, task) -> dict:
        side = 2 * self.radius + 1
        return {"ego_map": specs.BoundedArray((side, side), np.int8, 0, _STATE_MAX, name="ego_map")}

    def observe(self, task, physics, robot: int) -> dict[str, np.ndarray]:
        """Robot ``robot``'s private-map window turned to its heading."""
        patch = window(task.maps.knowledge[robot], task.tile_list[robot], self.radius, TileState.OBSTACLE)
        ix, iy = self._index[quarter(float(physics.robot_pose(robot)[2]))]
        return {"ego_map": patch[ix, iy]}
