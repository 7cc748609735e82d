"""Scoring by name: the reward table (RewardConfig) and one function per component over a step's events.

Adding a reward term means adding a field to ``RewardConfig`` and one entry to ``TERMS``; the task
sums whatever ``score`` returns and reports every component by name. Optional features (the radio,
marks, a battery) add their own named components through their ``reward`` hook.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, Callable



@dataclass(frozen=True)
class RewardConfig:
    """Per-robot rewards (REFERENCE.md §1, paper Table II); every component is reported apart.

    ``collision`` is paid when a move is blocked by an obstacle or another robot (a real contact),
    ``out_of_bounds`` when it is blocked by the outer wall. ``stuck`` is paid every step from the
    ``stuck_steps``-th consecutive step on the same tile. ``proximity`` (0 = off) is paid in a
    step where any IR reading rose above ``proximity_threshold`` raw units. ``finish`` (0 = off,
    as in the reference) is paid to every robot in the step the last dirty tile is cleaned.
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

    def __post_init__(self):
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ValueError(f"RewardConfig.{f.name} must be a number, got {value!r}")
        if self.stuck_steps < 1:
            raise ValueError(f"RewardConfig.stuck_steps must be >= 1, got {self.stuck_steps}")
        if not 0 < self.proximity_threshold <= 4095:
            raise ValueError(f"RewardConfig.proximity_threshold must lie in (0, 4095] raw IR units, "
                             f"got {self.proximity_threshold}")

    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> "RewardConfig":
        """Builds a config from a mapping; an unknown key is a ValueError naming it."""
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(values) - known)
        if unknown:
            raise ValueError(f"unknown reward key(s) {unknown}; valid keys are {sorted(known)}")
        return cls(**values)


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


def _paid(flags: list[bool], value: float) -> list[float]:
    return [value if flag else 0.0 for flag in flags]


# name -> (config, events) -> one reward per robot. The order is the order components are reported in.
# Plain lists of floats: the task turns all components into one array at once (cheaper than one per term).
TERMS: dict[str, Callable[[RewardConfig, StepEvents], list[float]]] = {
    "step": lambda c, e: [c.step] * len(e.wall),
    "out_of_bounds": lambda c, e: _paid(e.wall, c.out_of_bounds),
    "collision": lambda c, e: _paid([(o or r) and not w for w, o, r in zip(e.wall, e.obstacle, e.robot)],
                                    c.collision),
    "cleaned": lambda c, e: [c.cleaned * k for k in e.cleaned],
    "new_tile": lambda c, e: [c.new_tile * k for k in e.new_tiles],
    "stuck": lambda c, e: _paid([s >= c.stuck_steps for s in e.same_tile_steps], c.stuck),
    "shared_tile": lambda c, e: _paid(e.shared_tile, c.shared_tile),
    "proximity": lambda c, e: _paid(e.near, c.proximity),
    "finish": lambda c, e: [c.finish if e.finished else 0.0] * len(e.wall),
}
COMPONENTS = tuple(TERMS)


def score(config: RewardConfig, events: StepEvents) -> dict[str, list[float]]:
    """Every reward component of one step by name, each one float per robot."""
    return {name: term(config, events) for name, term in TERMS.items()}
