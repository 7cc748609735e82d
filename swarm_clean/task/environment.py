"""make_env: the dm_env environment that runs a CleaningTask, one motion primitive per step."""

from __future__ import annotations

from collections.abc import Mapping

import dm_env
import numpy as np
from dm_control.rl import control
from dm_env import specs

from swarm_clean.core.plain import check_number
from swarm_clean.maps.arena import ArenaSpec
from swarm_clean.sim.motion import MotionConfig
from swarm_clean.sim.physics import CleaningPhysics
from swarm_clean.sim.tile_physics import TilePhysics
from swarm_clean.task.actions import ACTION_MODES
from swarm_clean.task.cleaning import CleaningTask
from swarm_clean.task.feature import FeatureSetup
from swarm_clean.task.features.registry import build_features
from swarm_clean.task.observing import OBSERVATIONS
from swarm_clean.task.rewards import RewardConfig
from swarm_clean.task.tilemaps import PERCEPTION

# What the bound physics keeps besides its MjData (views into it); close() drops them with the data.
_PHYSICS_VIEWS = ("_raw_model", "_raw_data", "_option", "_qpos", "_ctrl", "_sensordata")


class ClosedEnvironmentError(RuntimeError):
    """The environment was closed; its physics is gone."""


class CleaningEnvironment(control.Environment):
    """A dm_env environment: every robot acts at once; one step runs one primitive per robot.

    Episodes end (discount 0) when no dirt is left and are truncated (discount 1) at ``max_steps``.
    ``pickle`` and ``copy.deepcopy`` copy the whole current state (physics, task, random streams,
    features such as the radio): the copy carries on the episode.
    """

    def __init__(self, physics: CleaningPhysics, task: CleaningTask, max_steps: int):
        super().__init__(physics, task)
        self.max_steps = max_steps
        self.closed = False

    def reset(self) -> dm_env.TimeStep:
        """Starts an episode; returns its FIRST TimeStep."""
        self._check_open()
        return super().reset()

    def step(self, action, *, on_tick=None, tick_steps: int = 5) -> dm_env.TimeStep:
        """Runs one primitive (or one wheel period) for every robot; returns the next TimeStep.

        ``on_tick(physics)``, if given, is called after every ``tick_steps`` physics steps of
        the motion (a renderer takes its frames there); it changes nothing in the rollout.
        """
        self._check_open()
        if self._reset_next_step:
            return self.reset()
        self._task.before_step(action, self._physics)
        self._task.run_motion(self._physics, on_tick, tick_steps)
        self._task.after_step(self._physics)
        reward = self._task.get_reward(self._physics)
        observation = self._task.get_observation(self._physics)
        self._step_count += 1
        discount = self._task.get_termination(self._physics)
        if discount is None and self._step_count >= self.max_steps:
            discount = 1.0
        if discount is not None:
            self._reset_next_step = True
            return dm_env.TimeStep(dm_env.StepType.LAST, reward, discount, observation)
        return dm_env.TimeStep(dm_env.StepType.MID, reward, 1.0, observation)

    def reward_spec(self) -> specs.Array:
        """Rewards are individual: one float per robot, (n_robots,)."""
        return specs.Array((self._task.n_robots,), np.float64, name="reward")

    def close(self) -> None:
        """Frees the physics (MuJoCo model and data); stepping or resetting afterwards raises ClosedEnvironmentError."""
        if self.closed:
            return
        self.closed = True
        self._physics.free()
        for name in _PHYSICS_VIEWS:
            self._physics.__dict__.pop(name, None)

    def __getstate__(self) -> dict:
        self._check_open()  # a closed env has no physics left to copy
        return self.__dict__.copy()

    def __setstate__(self, state: dict) -> None:
        # dm_control pickles a Physics as its MjData alone: the named accessors are bound again here.
        self.__dict__.update(state)
        self._physics.bind(self._task.layout, self._task.n_robots)

    def _check_open(self) -> None:
        if self.closed:
            raise ClosedEnvironmentError("this environment was closed (close() frees its physics); "
                                         "build a new one with make_env(...)")

    @property
    def n_robots(self) -> int:
        """Number of robots in the arena."""
        return self._task.n_robots


class SingleAgentEnvironment(CleaningEnvironment):
    """One robot with plain specs, for dm_env converters (Shimmy, torchrl): ``make_env(single_agent=True)``.

    Observations are that robot's OrderedDict, rewards a float64 scalar, and actions an int in
    0..2 (a ``DiscreteArray``) or its two wheel speeds, shape (2,).
    """

    def reset(self) -> dm_env.TimeStep:
        """Starts an episode; returns its FIRST TimeStep."""
        return self._one(super().reset())

    def step(self, action, *, on_tick=None, tick_steps: int = 5) -> dm_env.TimeStep:
        """Runs the robot's primitive (or wheel period); returns the next TimeStep."""
        if self._reset_next_step:
            return self.reset()
        action = np.asarray(action)
        size = 1 if self._task.action_mode == "discrete" else 2
        if action.size != size:
            wanted = "one int in {0, 1, 2}" if size == 1 else "two wheel speeds [left, right] in rad/s"
            raise ValueError(f"the single robot's action must be {wanted}, got {action.tolist()!r}")
        team = action.reshape((1,) if size == 1 else (1, 2))
        return self._one(super().step(team, on_tick=on_tick, tick_steps=tick_steps))

    def action_spec(self):
        """Discrete: a DiscreteArray of 3 primitives. Wheels: (2,) rad/s within the e-puck's limit."""
        return _robot_action_spec(super().action_spec(), self._task.action_mode)

    def observation_spec(self):
        """The robot's OrderedDict of specs."""
        return super().observation_spec()[0]

    def reward_spec(self) -> specs.Array:
        """A float64 scalar."""
        return specs.Array((), np.float64, name="reward")

    @staticmethod
    def _one(timestep: dm_env.TimeStep) -> dm_env.TimeStep:
        reward = None if timestep.reward is None else np.float64(timestep.reward[0])
        return timestep._replace(observation=timestep.observation[0], reward=reward)


class PerRobotEnvironment(CleaningEnvironment):
    """The team in dm_control's multi-agent convention (``dm_control.locomotion.soccer``'s): actions,
    rewards and observations each a list with one entry per robot; ``make_env(per_robot_specs=True)``.

    ``action_spec()`` and ``reward_spec()`` are lists of per-robot specs (a ``DiscreteArray`` of 3
    primitives or two wheel speeds; a float64 scalar), actions a list of per-robot actions and
    rewards a list of float64 scalars. Shimmy's ``DmControlMultiAgentCompatibilityV0`` wraps it as a
    PettingZoo ParallelEnv: it seeds by assigning ``_random_state`` (as for a composer environment),
    which here restarts every random stream from a seed drawn from it.
    """

    def step(self, action, *, on_tick=None, tick_steps: int = 5) -> dm_env.TimeStep:
        """Runs one primitive (or wheel period) per robot, ``action[i]`` robot i's; returns the next TimeStep."""
        if self._reset_next_step:
            return self.reset()
        if len(action) != self._task.n_robots:
            raise ValueError(f"actions must be a list with one action per robot ({self._task.n_robots}), "
                             f"got {len(action)}")
        timestep = super().step(np.asarray(action), on_tick=on_tick, tick_steps=tick_steps)
        return timestep._replace(reward=[np.float64(r) for r in timestep.reward])

    def action_spec(self) -> list:
        """One spec per robot: a DiscreteArray of 3 primitives, or (2,) rad/s within the e-puck's limit."""
        return [_robot_action_spec(super().action_spec(), self._task.action_mode)] * self._task.n_robots

    def reward_spec(self) -> list:
        """One float64 scalar per robot."""
        return [specs.Array((), np.float64, name="reward")] * self._task.n_robots

    @property
    def _random_state(self) -> np.random.RandomState:
        return self._task.random

    @_random_state.setter
    def _random_state(self, state: np.random.RandomState) -> None:
        self._task.reseed(int(state.randint(2 ** 32)))


def _robot_action_spec(team: specs.BoundedArray, action_mode: str):
    """One robot's share of the team's action spec."""
    if action_mode == "discrete":
        return specs.DiscreteArray(3, dtype=np.int64, name=team.name)
    minimum, maximum = (np.broadcast_to(bound, team.shape)[0] for bound in (team.minimum, team.maximum))
    return specs.BoundedArray((2,), team.dtype, minimum, maximum, name=team.name)


def _validate_start_poses(start_poses, layout, n_robots):
    if start_poses is None:
        return None
    try:
        poses = [tuple(p) for p in start_poses]
    except TypeError:
        raise ValueError(f"start_poses must be a list of (ix, iy, heading_deg), got {start_poses!r}") from None
    if len(poses) != n_robots:
        raise ValueError(f"start_poses has {len(poses)} entries but n_robots={n_robots}")
    seen = set()
    for pose in poses:
        if len(pose) != 3:
            raise ValueError(f"start_poses entry {pose!r} must be (ix, iy, heading_deg)")
        ix, iy, heading = pose
        check_number("start_poses", "ix", ix, integer=True)
        check_number("start_poses", "iy", iy, integer=True)
        check_number("start_poses", "heading", heading)
        if not layout.in_grid(int(ix), int(iy)):
            raise ValueError(f"start_poses tile ({ix}, {iy}) lies outside the "
                             f"{layout.spec.cols}x{layout.spec.rows} grid")
        if (ix, iy) in layout.blocked:
            raise ValueError(f"start_poses tile ({ix}, {iy}) is an obstacle, wall or outside tile")
        if (ix, iy) in seen:
            raise ValueError(f"start_poses puts two robots on tile ({ix}, {iy})")
        if heading % 90 != 0:
            raise ValueError(f"start_poses heading {heading} must be a multiple of 90 degrees")
        seen.add((ix, iy))
    return [(int(ix), int(iy), float(h)) for ix, iy, h in poses]


BACKENDS = {"physics": CleaningPhysics, "tiles": TilePhysics}


def check_backend(owner: str, backend, action_mode) -> None:
    """A ValueError naming ``owner.backend`` unless it is a backend that runs ``action_mode``."""
    if backend not in BACKENDS:
        raise ValueError(f"{owner}.backend={backend!r} is not one of {list(BACKENDS)}")
    if backend == "tiles" and action_mode not in (None, "discrete"):
        raise ValueError(f"backend='tiles' runs discrete actions only (motion primitives); action_mode={action_mode!r} "
                         "needs backend='physics'")


def check_settings(owner: str, *, arena, n_robots, action_mode, observation, max_steps, wheel_period,
                   patch_radius, perception):
    """The arena's layout, once every environment setting but the features' is valid; else a ValueError
    naming ``owner.<field>``.

    The one check behind ``make_env`` and ``EnvSettings`` (the features' settings are each feature's
    ``Feature.setting``); ``action_mode``/``observation`` None are allowed (the defaults).
    """
    if not isinstance(arena, ArenaSpec):
        raise ValueError(f"{owner}.arena must be an ArenaSpec, got {type(arena).__name__}")
    if action_mode is not None and action_mode not in ACTION_MODES:
        raise ValueError(f"action_mode={action_mode!r} is not one of {list(ACTION_MODES)}")
    if observation is not None and observation not in OBSERVATIONS:
        raise ValueError(f"observation={observation!r} is not one of {list(OBSERVATIONS)}")
    check_number(owner, "n_robots", n_robots, minimum=1, integer=True)
    check_number(owner, "max_steps", max_steps, minimum=1, integer=True)
    check_number(owner, "wheel_period", wheel_period, minimum=0, exclusive_minimum=True, maximum=60)
    check_number(owner, "patch_radius", patch_radius, minimum=0, integer=True)
    if perception not in PERCEPTION:
        raise ValueError(f"perception={perception!r} is not one of {list(PERCEPTION)}")
    layout = arena.layout()
    layout.check_team(n_robots)
    return layout


def make_env(arena: ArenaSpec | None = None, n_robots: int = 1, *, action_mode: str = "discrete",
             observation: str = "local", reward: RewardConfig | None = None, max_steps: int = 1000,
             start_poses=None, seed: int | None = None, motion: MotionConfig | None = None,
             wheel_period: float = 0.1, patch_radius: int = 2, perception: str = "cross", features=(),
             single_agent: bool = False, per_robot_specs: bool = False, backend: str = "physics",
             ir_noise: bool = True, **built_in) -> CleaningEnvironment:
    """Builds the cleaning environment.

    Args:
      arena: the floor (default: the reference 10 x 10 arena).
      n_robots: e-pucks, placed on distinct free tiles.
      action_mode: "discrete" (0 FORWARD, 1 TURN_LEFT, 2 TURN_RIGHT per robot) or "wheels"
        ((n, 2) wheel speeds in rad/s held for ``wheel_period`` seconds; speeds beyond the
        e-puck's limit are clipped to it, with one warning per env).
      observation: "local" (tile, position, heading, IR, private-map patch), "portable" (the same
        without the position: nothing that grows with the floor, for policies meant for any floor
        size) or "paper" (the reference's normalised grid position).
      start_poses: [(ix, iy, heading_deg), ...] or None for random free tiles and headings (or where
        a feature puts them: a battery starts the robots on their bases, facing into the room).
      seed: seeds every random choice (start poses, sensor noise, each feature's stream);
        ``env.task.reseed`` restarts them all.
      perception: the tiles a robot perceives around its own: "cross" (its tile and the 4
        adjacent ones) or "tile" (its own tile only).
      features: your own ``swarm_clean.task.feature.Feature`` instances (sensors, channels,
        reward terms), or their classes named as for ``FeatureSpec`` ('module:Class',
        'path/file.py:Class', {class: ..., config: {...}}), run after the built-in ones.
      single_agent: with n_robots=1, a ``SingleAgentEnvironment``: plain dict specs, scalar
        reward, for dm_control converters (Shimmy, torchrl).
      per_robot_specs: a ``PerRobotEnvironment``: dm_control's multi-agent convention, lists of
        per-robot action and reward specs, actions and rewards (Shimmy's multi-agent wrapper). The
        default keeps the team's actions and rewards as one (n,) array each, what numpy code and the
        Gymnasium/PettingZoo adapters use.
      backend: "physics" (MuJoCo, the default and the judge) or "tiles" (the same task on tile
        kinematics, ``swarm_clean.sim.tile_physics``; discrete actions only, no rendering).
      ir_noise: false reads the IR noiselessly (and draws nothing for it from the task's stream), so
        two backends can be compared reading for reading; the default adds the e-puck's noise.
      **built_in: one keyword per built-in feature (``swarm_clean.task.features.registry.FEATURES``),
        its config or a mapping of its fields, None (or false) for off:
        ``comm`` the radio (``features.radio.CommConfig``); ``marks`` marks on the floor, read on the
        perceived tiles (``features.marks.MarkConfig``); ``battery`` the robot vacuum's battery and
        base (``features.battery.BatteryConfig``; the arena needs a base, 'B'); ``lidar`` a LiDAR
        ring per robot that also maps what it sees into the robot's private map
        (``features.lidar.LidarConfig``); ``compass`` true adds the ``nearest_target`` observation,
        the way to the nearest tile the robot believes dirty or unknown (``features.compass``).
    """
    arena = ArenaSpec() if arena is None else arena
    layout = check_settings("make_env", arena=arena, n_robots=n_robots, action_mode=action_mode,
                            observation=observation, max_steps=max_steps, wheel_period=wheel_period,
                            patch_radius=patch_radius, perception=perception)
    if seed is not None:
        check_number("make_env", "seed", seed, minimum=0, maximum=2 ** 32 - 1, integer=True)
    if isinstance(reward, Mapping):
        reward = RewardConfig.from_dict(reward)
    if reward is not None and not isinstance(reward, RewardConfig):
        raise ValueError(f"reward must be a RewardConfig, a mapping of its fields, or None; got {reward!r}")
    if single_agent not in (True, False):
        raise ValueError(f"single_agent must be true or false, got {single_agent!r}")
    if single_agent and n_robots != 1:
        raise ValueError(f"single_agent=True drives one robot; got n_robots={n_robots} "
                         "(leave single_agent out for a team)")
    if per_robot_specs not in (True, False):
        raise ValueError(f"per_robot_specs must be true or false, got {per_robot_specs!r}")
    if single_agent and per_robot_specs:
        raise ValueError("single_agent=True gives one robot's plain specs and per_robot_specs=True a list per robot; "
                         "give one of them")
    check_backend("make_env", backend, action_mode)
    if ir_noise not in (True, False):
        raise ValueError(f"ir_noise must be true or false, got {ir_noise!r}")
    setup = FeatureSetup(n_robots, layout, perception, patch_radius, observation)
    built = build_features(built_in, features, setup, "make_env")
    if start_poses is None:
        start_poses = next((poses for f in built if (poses := f.start_poses()) is not None), None)
    physics = BACKENDS[backend].from_layout(layout, n_robots)
    task = CleaningTask(layout, n_robots, action_mode=action_mode, observation=observation,
                        reward=reward or RewardConfig(), motion=motion or MotionConfig(),
                        wheel_period=wheel_period, patch_radius=patch_radius, perception=perception,
                        start_poses=_validate_start_poses(start_poses, layout, n_robots), features=tuple(built))
    task.observing.ir_noise = ir_noise
    task.reseed(seed)
    kind = SingleAgentEnvironment if single_agent else PerRobotEnvironment if per_robot_specs else CleaningEnvironment
    return kind(physics, task, int(max_steps))
