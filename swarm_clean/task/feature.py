"""Feature: an optional part of the cleaning task (a radio, marks, a battery, a LiDAR, your own sensor).

The task runs a generic step -- start the motion, drive it, perceive, score -- and calls every
feature it was built with at a few fixed points, in the order the features were given:

- ``start_poses()``: where the robots start when ``make_env`` is given no ``start_poses`` (a
  battery puts them on their bases); the first feature that says wins.
- ``episode_start(task, physics)``: the episode was reset (robots placed, maps cleared).
- ``halted(task)``: before the motion starts: which robots' actions have no effect this step
  (they stand still: a depleted battery). Any feature may halt a robot.
- ``after_motion(task, physics)``: this step's motion is done, the robots have perceived the
  tiles around them; the feature updates its own state (the radio exchanges maps here).
- ``observe(task, physics, robot)``: entries it adds to robot ``robot``'s observation, by key,
  matching ``observation_spec(task)`` (in the same order).
- ``reward(task, events)``: reward components it adds, by name (those in ``components``), each an (n_robots,) array;
  they are summed into the robots' rewards and reported with the core components.
- ``terminates(task)``: after scoring: True ends the episode now, False keeps it going past the
  core rule (no dirt left: a vacuum must still return to its base), None has no opinion. The
  episode ends when any feature says True, or when none says False and no dirt is left.
- ``stats()``: its episode statistics, shown as ``stats()[name]``.
- ``global_state(task)``: its part of the global state a centralised critic reads (the floor's
  marks), after the tiles and poses (``swarm_clean.task.observations.global_state``).
- ``reseed(seed)``: restart its random stream from ``seed`` (``None``: fresh entropy).

A feature class describes itself, so nothing else is edited to add one:

- ``name``: its stats namespace and, for a built-in, its ``make_env`` keyword and YAML key.
- ``config``: the type of its setting (a dataclass read from a mapping of its fields, ``bool``
  for an on/off feature, None for none); ``setting`` parses a value, ``build`` makes the feature.
- ``entries``: an ``ObservationEntry`` per observation key it adds: how a learner flattens and
  scales it (declared when the class is defined; see ``swarm_clean.task.entries``).
- ``components``: the reward components it returns.
- ``stream``: the name of its random stream (its ``name`` when None); see ``stream_key``.

Every hook has a do-nothing default. The built-ins are listed in ``swarm_clean.task.features.registry``.
"""

from __future__ import annotations

import hashlib
from typing import TYPE_CHECKING, Any, Mapping, NamedTuple, Protocol, Sequence

import numpy as np

from swarm_clean.core.plain import from_mapping
from swarm_clean.maps.arena import ArenaLayout
from swarm_clean.task.entries import ObservationEntry, declare
from swarm_clean.task.tilemaps import TileMaps

if TYPE_CHECKING:  # only for annotations
    from swarm_clean.sim.physics import CleaningPhysics
    from swarm_clean.task.rewards import StepEvents

# The built-ins' streams keep the numbers they were drawn from before streams had names, so seeded
# runs replay as they did; every other name gets its hash (``stream_key``).
_NUMBERED_STREAMS = {"comm": 1, "battery": 2, "lidar": 3, "marks": 4}


def stream_key(name: str) -> int:
    """The number k of the random stream called ``name``: a feature draws from SeedSequence([env seed, k]).

    The built-ins' names keep their old numbers (comm 1, battery 2, lidar 3, marks 4); any other name
    is the first 8 bytes of its UTF-8 SHA-256 digest as a little-endian integer, the same on every
    machine and run, so turning one feature on leaves the others' draws as they were.
    """
    if name in _NUMBERED_STREAMS:
        return _NUMBERED_STREAMS[name]
    return int.from_bytes(hashlib.sha256(name.encode()).digest()[:8], "little")


class FeatureSetup(NamedTuple):
    """What a feature is built for (``Feature.build``): the team, the floor and the robots' perception."""

    n_robots: int
    layout: ArenaLayout
    perception: str  # "cross" or "tile" (swarm_clean.task.tilemaps.PERCEPTION)
    patch_radius: int  # the local map patch is (2r+1) x (2r+1) tiles
    observation: str = "local"  # the observation mode (swarm_clean.task.observing); "portable": no floor-size scales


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

    @property
    def step_events(self) -> "StepEvents":
        """What happened to each robot in the step under way (its contacts once the motion has run)."""


class Feature:
    """Base class of the task's optional parts; ``name`` keys its stats and must be unique."""

    name: str = "feature"
    config: type | None = None  # the type of its setting: a dataclass, bool (on/off) or None (no setting)
    entries: tuple[ObservationEntry, ...] = ()  # how a learner flattens each observation key it adds
    components: tuple[str, ...] = ()  # the reward components ``reward`` returns
    stream: str | None = None  # its random stream's name (None: its name); see stream_key

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        declare(cls.entries, cls.__qualname__)

    @classmethod
    def setting(cls, value: Any, owner: str) -> Any:
        """``value`` as this feature's setting: a ``config`` instance, a bool, or None (no setting; a built-in is off).

        A mapping is read as the config's fields; anything else is a ValueError naming ``owner.name``.
        """
        where = f"{owner}.{cls.name}"
        if cls.config is bool:
            if not isinstance(value, (bool, np.bool_)):
                raise ValueError(f"{where} must be true or false, got {value!r}")
            return value
        if value is None:
            return None
        if cls.config is None:
            if isinstance(value, Mapping) and not value:
                return None
            raise ValueError(f"{where} takes no settings (its class declares no config), got {value!r}")
        if isinstance(value, cls.config):
            return value
        if isinstance(value, Mapping):
            if hasattr(cls.config, "from_dict"):
                return cls.config.from_dict(value)
            return from_mapping(cls.config, value, cls.name)
        raise ValueError(f"{where} must be a {cls.config.__name__}, a mapping of its fields, or None; "
                         f"got {type(value).__name__}")

    @classmethod
    def build(cls, setting: Any, setup: FeatureSetup) -> "Feature":
        """The feature for one env from its parsed ``setting`` (never off): ``cls(setting)``, or ``cls()``
        without a config type. Override it where the feature needs the team or the floor (``setup``)."""
        return cls() if cls.config is None else cls(setting)

    def start_poses(self) -> list[tuple[int, int, float]] | None:
        """(ix, iy, heading_deg) per robot where the robots start when ``make_env`` is given none; None: random."""
        return None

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
        """Entries added to robot ``robot``'s observation, in ``observation_spec``'s order."""
        return {}

    def reward(self, task: TaskView, events: "StepEvents") -> dict[str, np.ndarray]:
        """Reward components added this step, by name, each (n_robots,)."""
        return {}

    def stats(self) -> dict[str, Any]:
        """This feature's statistics for the episode so far (plain data)."""
        return {}

    def global_state(self, task: TaskView) -> np.ndarray | None:
        """Its part of the global state: a flat array of values in [0, 1], the same size from the env's
        construction on; None: none."""
        return None

    def reseed(self, seed: int | np.random.SeedSequence | None) -> None:
        """Restarts the feature's random stream (features without randomness ignore it)."""
