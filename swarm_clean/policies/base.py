"""The Policy protocol every controller implements, and the EnvSpec it is given."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

from swarm_clean.maps.arena import ArenaLayout


@dataclass(frozen=True)
class EnvSpec:
    """What a policy may know about the environment before it acts."""

    n_robots: int
    action_mode: str  # "discrete" or "wheels"
    observation: str  # "local", "portable" or "paper"
    layout: ArenaLayout
    max_steps: int
    observation_spec: Any  # one robot's OrderedDict of dm_env specs
    action_spec: Any  # the whole team's dm_env BoundedArray
    seed: int | None = None  # the episode's seed, for policies that draw random numbers
    marks: Any = None  # the env's swarm_clean.task.features.marks.MarkConfig, None without marks

    @classmethod
    def from_env(cls, env, seed: int | None = None) -> "EnvSpec":
        """The spec of a ``make_env`` environment; ``seed`` seeds the policies' own randomness."""
        task = env.task
        marks = task.feature("marks")
        return cls(n_robots=task.n_robots, action_mode=task.action_mode, observation=task.observation_mode,
                   layout=task.layout, max_steps=env.max_steps,
                   observation_spec=env.observation_spec()[0], action_spec=env.action_spec(), seed=seed,
                   marks=None if marks is None else marks.config)


@runtime_checkable
class Policy(Protocol):
    """A controller for one robot.

    ``reset`` is called at the start of every episode; ``act`` maps that robot's observation dict
    to its action: an int in {0 FORWARD, 1 TURN_LEFT, 2 TURN_RIGHT} in discrete mode, or
    [left, right] wheel speeds in rad/s in wheels mode. Learners may also define
    ``update(observation, action, reward, next_observation, done)``.

    A class may declare ``action_mode = "wheels"`` (default "discrete") and ``observation =
    "paper"`` (default "local"); the evaluation harness builds the environment to match.
    """

    def reset(self, robot_id: int, env_spec: EnvSpec) -> None: ...

    def act(self, observation: dict) -> Any: ...
