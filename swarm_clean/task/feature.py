"""Feature: an optional part of the cleaning task (the radio today; marks, a battery, a LiDAR next).

The task runs a generic step -- start the motion, drive it, perceive, score -- and calls every
feature it was built with at a few fixed points, in the order the features were given:

- ``episode_start(task, physics)``: the episode was reset (robots placed, maps cleared).
- ``halted(task)``: before the motion starts: which robots' actions have no effect this step
  (they stand still: a depleted battery). Any feature may halt a robot.
- ``after_motion(task, physics)``: this step's motion is done, the robots have perceived the
  tiles around them; the feature updates its own state (the radio exchanges maps here).
- ``observe(task, physics, robot)``: entries it adds to robot ``robot``'s observation, by key,
  matching ``observation_spec(task)``.
- ``reward(task, events)``: reward components it adds, by name (those in ``components``), each an (n_robots,) array;
  they are summed into the robots' rewards and reported with the core components.
- ``terminates(task)``: after scoring: True ends the episode now, False keeps it going past the
  core rule (no dirt left: a vacuum must still return to its base), None has no opinion. The
  episode ends when any feature says True, or when none says False and no dirt is left.
- ``stats()``: its episode statistics, shown as ``stats()[name]``.
- ``reseed(seed)``: restart its random stream from ``seed`` (``None``: fresh entropy).

A new capability is one module with one Feature subclass and one config dataclass that
``make_env`` turns into the feature. Every hook has a do-nothing default.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Protocol, Sequence

import numpy as np

from swarm_clean.task.tilemaps import TileMaps

if TYPE_CHECKING:  # only for annotations
    from swarm_clean.sim.physics import CleaningPhysics
    from swarm_clean.task.rewards import StepEvents


class TaskView(Protocol):
    """What a feature reads of the task it is part of (a ``CleaningTask`` is one); nothing else."""

    n_robots: int
    maps: TileMaps  # ground truth, private maps, visits
    step_index: int  # env steps done this episode
    reward_config: Any  # the task's RewardConfig

    @property
    def tiles(self) -> np.ndarray:
        """(n, 2) int array: the tile under each robot's centre."""

    @property
    def tile_list(self) -> list[tuple[int, int]]:
        """The tile under each robot's centre, as plain tuples."""

    def feature(self, name: str) -> "Feature | None":
        """The task's feature called ``name``, or None."""


class Feature:
    """Base class of the task's optional parts; ``name`` keys its stats and must be unique."""

    name: str = "feature"
    components: tuple[str, ...] = ()  # the reward components ``reward`` returns
    stream: int = 0  # its random stream is SeedSequence([env seed, stream]); distinct per feature kind

    def episode_start(self, task: TaskView, physics: "CleaningPhysics") -> None:
        """Called after every reset of the episode."""

    def halted(self, task: TaskView) -> Sequence[bool] | None:
        """(n_robots,) True for robots whose actions have no effect this step; None: no robot."""
        return None

    def terminates(self, task: TaskView) -> bool | None:
        """True: the episode ends now; False: it goes on even with no dirt left; None: no opinion."""
        return None

    def after_motion(self, task: TaskView, physics: "CleaningPhysics") -> None:
        """Called once per env step, after the motion and the robots' perception."""

    def observation_spec(self, task: TaskView) -> dict[str, Any]:
        """dm_env specs of the entries ``observe`` adds to each robot's observation."""
        return {}

    def observe(self, task: TaskView, physics: "CleaningPhysics", robot: int) -> dict[str, np.ndarray]:
        """Entries added to robot ``robot``'s observation."""
        return {}

    def reward(self, task: TaskView, events: "StepEvents") -> dict[str, np.ndarray]:
        """Reward components added this step, by name, each (n_robots,)."""
        return {}

    def stats(self) -> dict[str, Any]:
        """This feature's statistics for the episode so far (plain data)."""
        return {}

    def reseed(self, seed: int | np.random.SeedSequence | None) -> None:
        """Restarts the feature's random stream (features without randomness ignore it)."""
