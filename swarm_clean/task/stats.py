"""EpisodeStats: the figures of one episode so far, as a typed record built on demand."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, Mapping


@dataclass(frozen=True)
class EpisodeStats:
    """One episode's statistics; per-robot figures are tuples indexed by robot.

    ``features`` holds each optional feature's own statistics under its name (``"comm"`` for the
    radio); ``as_dict`` puts them at the top level, next to the core figures.
    """

    steps: int
    dirty_initial: int
    dirty_remaining: int
    cleaned_per_robot: tuple[int, ...]
    collisions_per_robot: tuple[int, ...]
    coverage: float  # share of the free tiles some robot has entered
    reward_per_robot: tuple[float, ...]
    reward_components: Mapping[str, tuple[float, ...]]
    features: Mapping[str, dict] = dataclasses.field(default_factory=dict)

    @property
    def cleaned_fraction(self) -> float:
        """Share of the initially dirty tiles that is clean (1 when there was no dirt)."""
        return 1.0 - self.dirty_remaining / self.dirty_initial if self.dirty_initial else 1.0

    def as_dict(self) -> dict[str, Any]:
        """Plain data (lists, floats), JSON friendly: the core figures plus one entry per feature."""
        out = {
            "steps": self.steps,
            "dirty_initial": self.dirty_initial,
            "dirty_remaining": self.dirty_remaining,
            "cleaned_per_robot": list(self.cleaned_per_robot),
            "collisions_per_robot": list(self.collisions_per_robot),
            "coverage": self.coverage,
            "reward_per_robot": list(self.reward_per_robot),
            "reward_components": {name: list(values) for name, values in self.reward_components.items()},
        }
        out.update({name: dict(values) for name, values in self.features.items()})
        return out


CORE_STATS = tuple(f.name for f in dataclasses.fields(EpisodeStats) if f.name != "features")  # as_dict's own keys
