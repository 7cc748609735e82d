"""RewardConfig: the reference experiment's reward table, one named component each."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, Mapping

from swarm_clean.configs import check_number, from_mapping, to_dict

COMPONENTS = ("step", "out_of_bounds", "collision", "cleaned", "new_tile", "stuck", "shared_tile", "proximity")


@dataclass(frozen=True)
class RewardConfig:
    """Per-robot rewards (REFERENCE.md §1, paper Table II); every component is reported apart.

    ``collision`` is paid when a move is blocked by an obstacle or another robot (a real contact),
    ``out_of_bounds`` when it is blocked by the outer wall. ``stuck`` is paid every step from the
    ``stuck_steps``-th consecutive step on the same tile. ``proximity`` (0 = off) is paid in a
    step where any IR reading rose above ``proximity_threshold`` raw units.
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

    def __post_init__(self):
        for f in dataclasses.fields(self):
            check_number("RewardConfig", f.name, getattr(self, f.name), integer=f.name == "stuck_steps")
        if self.stuck_steps < 1:
            raise ValueError(f"RewardConfig.stuck_steps must be >= 1, got {self.stuck_steps}")
        if not 0 < self.proximity_threshold <= 4095:
            raise ValueError(f"RewardConfig.proximity_threshold must lie in (0, 4095] raw IR units, "
                             f"got {self.proximity_threshold}")

    @classmethod
    def from_dict(cls, values: Mapping[str, Any]) -> "RewardConfig":
        """Builds a config from a mapping; an unknown key is a ValueError naming it."""
        return from_mapping(cls, values, "reward")

    def to_dict(self) -> dict[str, Any]:
        """The config as plain data (YAML/JSON friendly)."""
        return to_dict(self)
