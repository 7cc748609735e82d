"""StepTracker: follows the robots through a step's motion and says what happened to each.

During the motion the action mode calls ``track`` with the robots' poses after every control
period: a robot whose centre crossed into another tile enters it (cleaning it, counting a first
visit; ``TileMaps.enter``), and an IR reading above the proximity threshold is noted. At the
step's end ``end_step`` adds what needs the whole step (consecutive steps on one tile, contacts,
shared tiles, the floor finished) and gives the ``StepEvents`` the rewards are scored from.
"""

from __future__ import annotations

import math

import numpy as np

from swarm_clean.core import epuck
from swarm_clean.maps.arena import ArenaLayout
from swarm_clean.sim.physics import CleaningPhysics
from swarm_clean.task.rewards import RewardConfig, StepEvents
from swarm_clean.task.tilemaps import TileMaps


class StepTracker:
    """The tile under each robot's centre, this step's events and the episode's contact counts."""

    def __init__(self, layout: ArenaLayout, maps: TileMaps, reward: RewardConfig):
        self.maps = maps
        self.n_robots = maps.n_robots
        self._proximity = reward.proximity
        self._proximity_distance = epuck.ir_distance_for_raw(reward.proximity_threshold)
        self._half_floor = np.array(layout.size) / 2  # layout.tile_of, inlined on the hot path
        self._per_tile = 1.0 / layout.spec.tile_size

    def reset(self, tiles: list[tuple[int, int]]) -> None:
        """A new episode with the robots on ``tiles``: their start tiles count as entered, with no reward."""
        n = self.n_robots
        self.tiles = tiles
        self.collisions = np.zeros(n, dtype=np.int64)  # steps with a contact, per robot
        self.same_tile_steps = [0] * n
        self.start_step()
        self._enter(tiles)

    def start_step(self) -> None:
        """A step begins: no events yet."""
        self._step_start_tiles = self.tiles
        self.events = StepEvents.empty(self.n_robots)

    def track(self, physics: CleaningPhysics, poses: list) -> None:
        """The robots are at ``poses`` (x, y, yaw): enter the tiles they crossed into, note IR proximity."""
        hx, hy, k = self._half_floor[0], self._half_floor[1], self._per_tile
        tiles = [(math.floor((x + hx) * k), math.floor((y + hy) * k)) for x, y, _ in poses]
        if tiles != self.tiles:
            self.tiles = tiles
            self._enter(tiles)
        if self._proximity:
            d = physics.proximity_distances()
            for i in np.flatnonzero(((d >= 0) & (d < self._proximity_distance)).any(axis=1)):
                self.events.near[i] = True

    def end_step(self) -> StepEvents:
        """The step's events, completed with what needs the whole step."""
        events, tiles = self.events, self.tiles
        for i, tile in enumerate(tiles):
            self.same_tile_steps[i] = self.same_tile_steps[i] + 1 if tile == self._step_start_tiles[i] else 0
            self.collisions[i] += events.wall[i] or events.obstacle[i] or events.robot[i]
            events.shared_tile[i] = tiles.count(tile) > 1
        events.same_tile_steps = list(self.same_tile_steps)
        events.finished = self.maps.dirty_remaining == 0 and any(events.cleaned)
        return events

    def _enter(self, tiles: list) -> None:
        # Called whenever some robot's tile changed; TileMaps ignores a robot still on its tile.
        events = self.events
        for i, tile in enumerate(tiles):
            cleaned, new = self.maps.enter(i, tile)
            events.cleaned[i] += cleaned
            events.new_tiles[i] += new
