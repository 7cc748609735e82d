"""What a robot observes of itself and the floor: the two observation modes, each a small strategy.

- ``LocalObservation`` ("local"): the tile (ix, iy), position (m), heading as (sin, cos), the 8
  raw IR readings (with the e-puck's noise, unless ``ir_noise`` is off) and its private map,
  whole and as a (2r+1)^2 patch ``[dx, dy]`` around it (off-grid: OBSTACLE).
- ``PortableObservation`` ("portable"): the local mode without the position, so that no entry
  depends on the floor's size and a policy runs unchanged on a larger floor; the compass then
  measures in tiles too (``features.compass``).
- ``PaperObservation`` ("paper"): the reference's normalised grid position, tile / (shape - 1).

A mode declares its observation entries (how a learner flattens and scales them, see
``swarm_clean.task.entries``), gives the dm_env specs of one robot's observation and builds every
robot's; the task's features add their entries after these.
"""

from __future__ import annotations

import collections

import numpy as np
from dm_env import specs

from swarm_clean.core import epuck
from swarm_clean.task.entries import ObservationEntry, declare
from swarm_clean.task.tilemaps import TileMaps, TileState

_STATE_MAX = max(int(state) for state in TileState)  # FREE (a LiDAR's free cells) is the largest value


class ObservationMode:
    """Base of the observation modes; a subclass's ``entries`` are declared when it is defined."""

    mode: str
    entries: tuple[ObservationEntry, ...] = ()

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        declare(cls.entries, cls.__qualname__)


class LocalObservation(ObservationMode):
    """What the robot senses and knows around it (the default)."""

    mode = "local"
    ir_noise = True  # make_env(ir_noise=False) turns it off on the instance: noiseless IR, no draws from the stream
    # The integer tile repeats the position and the private map grows with the arena: both stay out
    # of a learner's vector. local_map: 1/3 puts the first four TileStates in [0, 1] as trained
    # policies saw them; FREE (4) reads 4/3.
    entries = (ObservationEntry("tile", flat=False), ObservationEntry("position"), ObservationEntry("heading"),
               ObservationEntry("proximity", scale=1.0 / epuck.IR_MAX_RAW),
               ObservationEntry("local_map", scale=1.0 / 3.0), ObservationEntry("private_map", flat=False))

    def spec(self, maps: TileMaps) -> collections.OrderedDict:
        """One robot's specs: tile, position, heading, proximity, local_map, private_map."""
        layout = maps.layout
        side = 2 * maps.patch_radius + 1
        w, h = layout.size
        return collections.OrderedDict(
            tile=specs.BoundedArray((2,), np.int32, 0, max(layout.shape) - 1, name="tile"),
            position=specs.BoundedArray((2,), np.float64, -max(w, h) / 2, max(w, h) / 2, name="position"),
            heading=specs.BoundedArray((2,), np.float64, -1.0, 1.0, name="heading"),
            proximity=specs.BoundedArray((8,), np.float64, 0.0, epuck.IR_MAX_RAW, name="proximity"),
            local_map=specs.BoundedArray((side, side), np.int8, 0, _STATE_MAX, name="local_map"),
            private_map=specs.BoundedArray(layout.shape, np.int8, 0, _STATE_MAX, name="private_map"),
        )

    def observe(self, physics, tiles: list[tuple[int, int]], maps: TileMaps,
                random: np.random.RandomState) -> list[collections.OrderedDict]:
        """Every robot's observation; the IR noise (unless ``ir_noise`` is off) draws from ``random``."""
        poses = physics.robot_poses()
        proximity = epuck.ir_raw(physics.proximity_distances(), random if self.ir_noise else None)
        observations = []
        for i, tile in enumerate(tiles):
            obs = collections.OrderedDict()
            obs["tile"] = np.array(tile, dtype=np.int32)
            obs["position"] = poses[i, :2].copy()
            obs["heading"] = np.array([np.sin(poses[i, 2]), np.cos(poses[i, 2])])
            obs["proximity"] = proximity[i]
            obs["local_map"] = maps.local_patch(i, tile)
            obs["private_map"] = maps.private_map(i)
            observations.append(obs)
        return observations


class PortableObservation(LocalObservation):
    """The local mode less the position (metres from the floor's centre, which grows with the floor)."""

    mode = "portable"

    def spec(self, maps: TileMaps) -> collections.OrderedDict:
        """One robot's specs: tile, heading, proximity, local_map, private_map."""
        spec = super().spec(maps)
        del spec["position"]
        return spec

    def observe(self, physics, tiles: list[tuple[int, int]], maps: TileMaps,
                random: np.random.RandomState) -> list[collections.OrderedDict]:
        """The local mode's observations (the same IR draws) without the position."""
        observations = super().observe(physics, tiles, maps, random)
        for obs in observations:
            del obs["position"]
        return observations


class PaperObservation(ObservationMode):
    """The reference's observation: where the robot is on the grid, in [0, 1] per axis."""

    mode = "paper"
    entries = (ObservationEntry("grid_position"),)

    def spec(self, maps: TileMaps) -> collections.OrderedDict:
        """One robot's specs: grid_position (2,) in [0, 1]."""
        return collections.OrderedDict(grid_position=specs.BoundedArray((2,), np.float32, 0.0, 1.0,
                                                                        name="grid_position"))

    def observe(self, physics, tiles: list[tuple[int, int]], maps: TileMaps,
                random: np.random.RandomState) -> list[collections.OrderedDict]:
        """Every robot's grid position, tile / (shape - 1)."""
        scale = np.maximum(np.array(maps.layout.shape) - 1, 1)
        return [collections.OrderedDict(grid_position=(np.array(tile) / scale).astype(np.float32)) for tile in tiles]


OBSERVATIONS: dict[str, type[ObservationMode]] = {mode.mode: mode for mode in (LocalObservation, PortableObservation,
                                                                               PaperObservation)}
