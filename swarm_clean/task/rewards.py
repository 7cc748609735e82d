"""Scoring by name: the reward table (RewardConfig) and one function per component over a step's events.

Adding a reward term means adding a field to ``RewardConfig`` and one entry to ``TERMS``; the task
sums whatever ``score`` returns and reports every component by name. Optional features (the radio,
marks, a battery) add their own named components through their ``reward`` hook. ``RewardLedger``
keeps one episode's components and sums.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from swarm_clean.core.plain import check_number, from_mapping, to_dict


@dataclass(frozen=True)
class RewardConfig:
    """Per-robot rewards ("Single-Agent to Swarm: PPO-Based Reinforcement Learning for Autonomous Tile Cleaning", Table II); every component is reported apart.

    ``collision`` is paid when a move is blocked by an obstacle or another robot (a real contact),
    ``out_of_bounds`` when it is blocked by the outer wall. ``stuck`` is paid every step from the
    ``stuck_steps``-th consecutive step on the same tile. ``proximity`` (0 = off) is paid in a
    step where any IR reading rose above ``proximity_threshold`` raw units. ``finish`` (0 = off,
    as in the reference) is paid to every robot in the step the last dirty tile is cleaned.

    The last five are the robot vacuum's terms (the seed's chapter 5.3), scored by the battery
    feature (``swarm_clean.task.features.battery``) and 0 unless set (``vacuum()`` sets them): ``return_bonus``
    x the clean fraction once a robot is back on its base with the work done or its battery low;
    ``base_nudge`` x the tiles it came closer to its base (``base_nudge_low_battery`` when the
    battery is critical) while it should head home; ``linger`` every step it should be home and
    is not; ``depletion`` when its battery runs out.
    """

    step: float = -0.1
    out_of_bounds: float = -5.0
    collision: float = -2.0
    cleaned: float = 5.0
    new_tile: float = 0.2
    stuck: float = -0.5
    stuck_steps: int = 5
    shared_tile: float = -1.0
    proximity: float = 0.0
    proximity_threshold: float = 1500.0
    finish: float = 0.0
    return_bonus: float = 0.0
    base_nudge: float = 0.0
    base_nudge_low_battery: float = 0.0
    linger: float = 0.0
    depletion: float = 0.0

    def __post_init__(self):
        for f in dataclasses.fields(self):
            check_number("RewardConfig", f.name, getattr(self, f.name), integer=f.name == "stuck_steps")
        if self.stuck_steps < 1:
            raise ValueError(f"RewardConfig.stuck_steps must be >= 1, got {self.stuck_steps}")
        if not 0 < self.proximity_threshold <= 4095:
            raise ValueError(f"RewardConfig.proximity_threshold must lie in (0, 4095] raw IR units, "
                             f"got {self.proximity_threshold}")

    @classmethod
    def vacuum(cls, **changes) -> "RewardConfig":
        """The seed's vacuum terms (+10 x clean fraction on return, +1 (+2 when critical) per tile
        nearer the base, -0.25 per step lingering, -10 on depletion) on the reference's table."""
        values = dict(return_bonus=10.0, base_nudge=1.0, base_nudge_low_battery=2.0, linger=-0.25, depletion=-10.0)
        values.update(changes)
        return cls(**values)

    @classmethod
    def from_dict(cls, values: Mapping[str, Any]) -> "RewardConfig":
        """Builds a config from a mapping; an unknown key is a ValueError naming it."""
        return from_mapping(cls, values, "reward")

    def to_dict(self) -> dict[str, Any]:
        """The config as plain data (YAML/JSON friendly)."""
        return to_dict(self)


@dataclass
class StepEvents:
    """What happened to each robot during one env step; every field has one entry per robot."""

    wall: list[bool]  # touched the outer wall (a move blocked by the arena's edge)
    obstacle: list[bool]  # touched an obstacle
    robot: list[bool]  # touched another robot
    cleaned: list[int]  # dirty tiles this robot cleaned
    new_tiles: list[int]  # tiles this robot entered for the first time
    same_tile_steps: list[int]  # consecutive steps that ended on the same tile, this one included
    shared_tile: list[bool]  # ended the step on a tile another robot is on
    near: list[bool]  # an IR reading rose above the proximity threshold
    finished: bool = False  # the last dirty tile was cleaned in this step (a team event)

    @classmethod
    def empty(cls, n_robots: int) -> "StepEvents":
        """No events yet for ``n_robots`` robots."""
        return cls([False] * n_robots, [False] * n_robots, [False] * n_robots, [0] * n_robots, [0] * n_robots,
                   [0] * n_robots, [False] * n_robots, [False] * n_robots)


def _paid(flags, value: float) -> np.ndarray:
    return np.where(flags, value, 0.0)


def _team(events: StepEvents, value) -> np.ndarray:
    """``value`` for every robot: per arena ``(B,)`` -> ``(B, n)``, a scalar -> ``(n,)``."""
    return np.broadcast_to(np.expand_dims(value, -1), np.shape(events.wall))


# name -> (config, events) -> one reward per robot. The order is the order components are reported in.
# The terms are numpy expressions over the events' fields, so they score one arena's lists of n
# entries and a batch's (B, n) arrays alike (``task.batch``): the rules are written once.
TERMS: dict[str, Callable[[RewardConfig, StepEvents], np.ndarray]] = {
    "step": lambda c, e: _team(e, c.step),
    "out_of_bounds": lambda c, e: _paid(e.wall, c.out_of_bounds),
    "collision": lambda c, e: _paid(np.logical_and(np.logical_or(e.obstacle, e.robot), np.logical_not(e.wall)),
                                    c.collision),
    "cleaned": lambda c, e: c.cleaned * np.asarray(e.cleaned),
    "new_tile": lambda c, e: c.new_tile * np.asarray(e.new_tiles),
    "stuck": lambda c, e: _paid(np.asarray(e.same_tile_steps) >= c.stuck_steps, c.stuck),
    "shared_tile": lambda c, e: _paid(e.shared_tile, c.shared_tile),
    "proximity": lambda c, e: _paid(e.near, c.proximity),
    "finish": lambda c, e: _team(e, np.where(e.finished, c.finish, 0.0)),
}
COMPONENTS = tuple(TERMS)


def score(config: RewardConfig, events: StepEvents) -> dict[str, np.ndarray]:
    """Every reward component of one step by name, each one float per robot (per arena and robot for a batch)."""
    return {name: term(config, events) for name, term in TERMS.items()}


class RewardLedger:
    """One episode's rewards by name: the last step's components and their episode sums, per robot.

    ``components`` are the core table's (``COMPONENTS``), then each scoring feature's, in order.
    """

    def __init__(self, config: RewardConfig, features: Sequence, n_robots: int):
        self.config = config
        self._features = [f for f in features if f.components]
        self.components = COMPONENTS + tuple(name for f in self._features for name in f.components)
        self.n_robots = n_robots
        self.reset()

    def __setstate__(self, state: dict) -> None:
        # A copy (pickle, deepcopy) gets its own arrays; totals must be views of its _totals again.
        self.__dict__.update(state)
        self.totals = dict(zip(self.components, self._totals))

    def reset(self) -> None:
        """A new episode: every sum back to zero."""
        n = self.n_robots
        self._totals = np.zeros((len(self.components), n))  # episode sums, one row per component
        self.totals = dict(zip(self.components, self._totals))  # rows of _totals, so they follow
        self.last_components = {name: np.zeros(n) for name in self.components}
        self.reward = np.zeros(n)  # (n_robots,) the last step's rewards

    def score(self, task, events: StepEvents) -> None:
        """Scores one step: the core terms over ``events``, then each feature's ``reward(task, events)``."""
        rows = list(score(self.config, events).values())
        for feature in self._features:
            extra = feature.reward(task, events)
            rows.extend(extra[name] for name in feature.components)
        values = np.array(rows, dtype=float)  # (components, robots)
        self._totals += values
        self.last_components = dict(zip(self.components, values))
        self.reward = values.sum(axis=0)

    def per_robot(self) -> np.ndarray:
        """(n_robots,) each robot's episode reward so far."""
        return self._totals.sum(axis=0)
