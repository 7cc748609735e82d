"""BlockedSensor: whether the robot's last motion was stopped by a contact, as its wheel odometry tells it.

A robot driving into a wall, an obstacle or another robot stays on its tile, and its IR and map
readings can be the same as before: a memoryless policy then repeats the move, and two robots that
meet head-on can push against each other for the rest of the episode. The e-puck's wheel encoders
tell it whether a primitive completed; ``blocked`` makes that one number of the observation: 1.0
when the robot's last step touched the outer wall, an obstacle or a robot (the contacts the
``collision`` and ``out_of_bounds`` rewards pay for), else 0.0 (and 0.0 at an episode's start). It
uses no radio and no randomness.
"""

from __future__ import annotations

import numpy as np
from dm_env import specs

from swarm_clean.task.entries import ObservationEntry
from swarm_clean.task.feature import Feature, FeatureSetup


class BlockedSensor(Feature):
    """Adds ``blocked`` (1,): 1.0 where the robot's last step ended in a contact."""

    name = "blocked"
    config = bool  # make_env(blocked=True)
    entries = (ObservationEntry("blocked"),)

    def __init__(self, n_robots: int):
        self._blocked = np.zeros(n_robots)

    @classmethod
    def build(cls, setting: bool, setup: FeatureSetup) -> "BlockedSensor":
        return cls(setup.n_robots)

    def episode_start(self, task, physics) -> None:
        self._blocked[:] = 0.0

    def after_motion(self, task, physics) -> None:
        events = task.step_events
        self._blocked = np.array([float(a or b or c) for a, b, c in zip(events.wall, events.obstacle, events.robot)])

    def observation_spec(self, task) -> dict:
        return {"blocked": specs.BoundedArray((1,), np.float64, 0.0, 1.0, name="blocked")}

    def observe(self, task, physics, robot: int) -> dict[str, np.ndarray]:
        return {"blocked": self._blocked[robot:robot + 1].copy()}
