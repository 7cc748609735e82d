"""Adapters: one robot as a Gymnasium env, the team as a PettingZoo ParallelEnv (and AEC env).

Both wrap ``make_env`` unchanged. Observations are flattened to float32 vectors by
``flatten_observation``: position (m), heading, IR and the local map patch, scaled to about
[-1, 1], and with a battery or LiDAR on, the battery, the base offset, docked and the beams. The integer tile repeats the position and the private map grows with the arena, so both
are left out; the patch carries what the robot knows around it. With marks on the floor their
strength patch (``marks``, in [0, strength]) comes last; who wrote a mark and the tile it names
(``mark_writers``, ``mark_tiles``) are left out.

Importing this module registers the Gymnasium ids in ``GYM_IDS`` (``gymnasium.make(
"swarm_clean/Clean-v0", arena=..., reward=..., render_mode="rgb_array")``); ``arena``, ``reward``
and ``comm`` may be given as configs or as mappings of their fields. ``render_mode="rgb_array"``
frames come from ``swarm_clean.render.FloorRenderer`` (top camera, with the overlay), one per env
step, played at ``RENDER_FPS``; the renderer and its GL context are made at the first ``render()``.
Copies (``pickle``, ``copy.deepcopy``) continue the current episode; the copy makes its own
renderer when it renders.
"""

from __future__ import annotations

from collections.abc import Mapping

import gymnasium
import numpy as np
from gymnasium import spaces
from gymnasium.error import ResetNeeded
from pettingzoo import ParallelEnv
from pettingzoo.utils.conversions import parallel_to_aec

from swarm_clean import epuck
from swarm_clean.arena import ArenaSpec
from swarm_clean.environment import make_env
from swarm_clean.rewards import RewardConfig
from swarm_clean.tilemaps import TileState

FLAT_KEYS = ("grid_position", "position", "heading", "proximity", "local_map", "nearest_target",
             "battery", "base", "docked", "lidar", "marks")
# LiDAR and base distances are metres within a room of a few metres: halved, they stay near [0, 1].
# local_map: 1/3 puts the first four TileStates in [0, 1] as trained policies saw them; FREE (4) reads 4/3.
_SCALE = {"proximity": 1.0 / epuck.IR_MAX_RAW, "local_map": 1.0 / 3.0, "base": 0.5, "lidar": 0.5}
RENDER_FPS = 4  # one frame per env step (a primitive takes about a second of simulated time)
RENDER_SIZE = (320, 240)
# Registered Gymnasium ids and the make_env settings each one stands for (gym.make kwargs override them).
GYM_IDS = {
    "swarm_clean/Clean-v0": {},
    "swarm_clean/CleanWheels-v0": {"action_mode": "wheels"},
    "swarm_clean/CleanPaper-v0": {"observation": "paper"},
}


def flatten_observation(observation: dict) -> np.ndarray:
    """One robot's observation dict as a float32 vector (IR and map values scaled to [0, 1])."""
    parts = [np.asarray(observation[k], dtype=np.float32).ravel() * _SCALE.get(k, 1.0)
             for k in FLAT_KEYS if k in observation]
    return np.concatenate(parts)


def observation_layout(observation_spec) -> list[tuple[str, tuple[int, ...], int]]:
    """(key, shape, offset) of each entry of ``flatten_observation``'s vector, in order, for one robot's spec dict."""
    layout, offset = [], 0
    for key in FLAT_KEYS:
        if key in observation_spec:
            shape = tuple(int(n) for n in observation_spec[key].shape)
            layout.append((key, shape, offset))
            offset += int(np.prod(shape))
    return layout


def flat_observation_space(env) -> spaces.Box:
    """The Box space of ``flatten_observation`` vectors for one robot of ``env``."""
    spec = env.observation_spec()[0]
    low, high = [], []
    for key in FLAT_KEYS:
        if key not in spec:
            continue
        s = spec[key]
        scale = _SCALE.get(key, 1.0)
        size = int(np.prod(s.shape))
        low.append(np.full(size, np.min(s.minimum) * scale, dtype=np.float32))
        high.append(np.full(size, np.max(s.maximum) * scale, dtype=np.float32))
    return spaces.Box(np.concatenate(low), np.concatenate(high), dtype=np.float32)


def robot_action_space(env) -> spaces.Space:
    """One robot's action space: Discrete(3) or a Box of two wheel speeds (rad/s)."""
    if env.task.action_mode == "discrete":
        return spaces.Discrete(3)
    limit = np.float32(epuck.MAX_WHEEL_SPEED)
    return spaces.Box(-limit, limit, shape=(2,), dtype=np.float32)


def state_space(env) -> spaces.Box:
    """The Box of ``global_state`` vectors: cols*rows tile values in [0, 1], then 4 pose values per
    robot, then (with marks) cols*rows mark strengths in [0, 1]."""
    n_tiles = int(np.prod(env.task.layout.shape))
    marks = np.zeros(n_tiles if env.task.feature("marks") is not None else 0)
    low = np.concatenate([np.zeros(n_tiles), np.full(4 * env.n_robots, -1.0), marks]).astype(np.float32)
    return spaces.Box(low, np.ones_like(low), dtype=np.float32)


def global_state(env) -> np.ndarray:
    """The ground truth a centralised critic needs, as float32.

    First the tile states ``task.tile_states()`` flattened [ix, iy] (index ix * rows + iy) as
    TileState / 3: 1/3 dirty, 2/3 clean, 1 obstacle; then per robot x / (width / 2),
    y / (height / 2), sin(yaw), cos(yaw); then, with marks on the floor, every tile's mark strength
    / ``MarkConfig.strength`` (``Marks.grid()``), flattened the same way.
    """
    task = env.task
    poses = env.physics.robot_poses()
    half = np.array(task.layout.size) / 2
    pose_part = np.column_stack([poses[:, 0] / half[0], poses[:, 1] / half[1], np.sin(poses[:, 2]),
                                 np.cos(poses[:, 2])])
    tiles = task.tile_states().ravel() / float(TileState.OBSTACLE)
    parts = [tiles, pose_part.ravel()]
    marks = task.feature("marks")
    if marks is not None:
        parts.append(marks.grid()["strength"].ravel() / marks.config.strength)
    return np.clip(np.concatenate(parts), -1.0, 1.0).astype(np.float32)


def _team_action(env, actions: list) -> np.ndarray:
    if env.task.action_mode == "discrete":
        checked = []
        for action in actions:
            value = np.asarray(action)
            if value.size != 1 or not np.issubdtype(value.dtype, np.integer) and not (
                    np.issubdtype(value.dtype, np.floating) and float(value.item()).is_integer()):
                raise ValueError(f"action {action!r} must be one int: 0 FORWARD, 1 TURN_LEFT or 2 TURN_RIGHT")
            checked.append(int(value.item()))
        return np.array(checked, dtype=np.int64)
    return np.array([np.asarray(a).reshape(2) for a in actions])


def _make_env_settings(settings: dict) -> dict:
    """``make_env`` keyword arguments, with ``arena``/``reward`` mappings turned into their configs."""
    settings = dict(settings)
    if isinstance(settings.get("arena"), Mapping):
        settings["arena"] = ArenaSpec.from_dict(settings["arena"])
    if isinstance(settings.get("reward"), Mapping):
        settings["reward"] = RewardConfig.from_dict(settings["reward"])
    return settings


class _Rendered:
    """render_mode, render() and close() over ``self.env``, with the renderer made on first use."""

    def _start_rendering(self, render_mode, render_size) -> None:
        modes = self.metadata["render_modes"]
        if render_mode is not None and render_mode not in modes:
            raise ValueError(f"render_mode={render_mode!r} is not supported; use one of {modes} or None")
        if render_mode is not None:
            from swarm_clean.render import parse_size

            render_size = parse_size(render_size)
        self.render_mode = render_mode
        self.render_size = render_size
        self._renderer = None
        self._started = False

    def render(self):
        """The floor now as a (height, width, 3) uint8 RGB frame ("rgb_array"); None without a render_mode."""
        if self.render_mode is None:
            gymnasium.logger.warn("render() was called without a render_mode; "
                                  "build the env with render_mode='rgb_array' to get frames")
            return None
        if not self._started:
            raise ResetNeeded("call reset() before render(): there is no episode to show yet")
        if self._renderer is None:
            from swarm_clean.render import FloorRenderer

            self._renderer = FloorRenderer(self.env, self.render_size)
        return self._renderer.frame()

    def close(self) -> None:
        """Frees the renderer (GL context) and the physics; using the env afterwards raises ClosedEnvironmentError."""
        if getattr(self, "_renderer", None) is not None:
            self._renderer.close()
            self._renderer = None
        self.env.close()

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        state["_renderer"] = None  # a GL context cannot be copied; the copy makes its own
        return state


class CleaningGymEnv(_Rendered, gymnasium.Env):
    """A single e-puck as a Gymnasium env (``make_env`` with n_robots=1).

    Args:
      render_mode: None or "rgb_array" (frames from the floor renderer).
      render_size: (width, height) of the frames, or "WxH".
      **make_env_kwargs: as for ``make_env``; ``arena`` and ``reward`` may be mappings.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": RENDER_FPS}

    def __init__(self, render_mode: str | None = None, render_size=RENDER_SIZE, **make_env_kwargs):
        make_env_kwargs = _make_env_settings(make_env_kwargs)
        make_env_kwargs.setdefault("n_robots", 1)
        if make_env_kwargs["n_robots"] != 1:
            raise ValueError("gym_env drives one robot; use parallel_env for a team "
                             f"(got n_robots={make_env_kwargs['n_robots']})")
        self.env = make_env(**make_env_kwargs)
        self.observation_space = flat_observation_space(self.env)
        self.action_space = robot_action_space(self.env)
        self._start_rendering(render_mode, render_size)
        self._episode_over = True

    def reset(self, *, seed=None, options=None):
        """Starts an episode; a seed rebuilds every random stream of the env from that seed."""
        super().reset(seed=seed)
        if seed is not None:
            self.env.task.reseed(seed)
        timestep = self.env.reset()
        self._started, self._episode_over = True, False
        return flatten_observation(timestep.observation[0]), {}

    def step(self, action):
        """One motion primitive; ``terminated`` when the floor is clean, ``truncated`` at max_steps."""
        if self._episode_over:
            raise ResetNeeded("the episode has ended (or never started): call reset() before step()")
        timestep = self.env.step(_team_action(self.env, [action]))
        terminated = timestep.last() and timestep.discount == 0.0
        truncated = timestep.last() and not terminated
        self._episode_over = timestep.last()
        info = {"stats": self.env.task.stats()} if timestep.last() else {}
        return (flatten_observation(timestep.observation[0]), float(timestep.reward[0]),
                terminated, truncated, info)


class CleaningParallelEnv(_Rendered, ParallelEnv):
    """The team as a PettingZoo ParallelEnv; agents are "robot_0", "robot_1", ...

    Every agent has its own space objects in ``observation_spaces`` and ``action_spaces``.
    ``state()`` is the global state (see ``global_state``) in ``state_space``.

    Args:
      render_mode: None or "rgb_array".
      render_size: (width, height) of the frames, or "WxH".
      max_cycles: PettingZoo's name for ``max_steps``.
      **make_env_kwargs: as for ``make_env``; ``arena`` and ``reward`` may be mappings.
    """

    metadata = {"render_modes": ["rgb_array"], "name": "swarm_clean_v0", "render_fps": RENDER_FPS,
                "is_parallelizable": True}

    def __init__(self, render_mode: str | None = None, render_size=RENDER_SIZE, max_cycles: int | None = None,
                 **make_env_kwargs):
        make_env_kwargs = _make_env_settings(make_env_kwargs)
        if max_cycles is not None:
            if make_env_kwargs.setdefault("max_steps", max_cycles) != max_cycles:
                raise ValueError(f"max_cycles={max_cycles} and max_steps={make_env_kwargs['max_steps']} "
                                 "disagree; give one of them (max_cycles is PettingZoo's name for max_steps)")
        self.env = make_env(**make_env_kwargs)
        self.possible_agents = [f"robot_{i}" for i in range(self.env.n_robots)]
        self.agents = []
        self.observation_spaces = {a: flat_observation_space(self.env) for a in self.possible_agents}
        self.action_spaces = {a: robot_action_space(self.env) for a in self.possible_agents}
        self.state_space = state_space(self.env)
        self._start_rendering(render_mode, render_size)

    def observation_space(self, agent):
        """The observation space of ``agent``."""
        return self.observation_spaces[self._known(agent)]

    def action_space(self, agent):
        """The action space of ``agent``."""
        return self.action_spaces[self._known(agent)]

    def state(self) -> np.ndarray:
        """The global state now (``global_state``): ground-truth tiles, then every robot's pose."""
        if not self._started:
            raise ResetNeeded("call reset() before state(): there is no episode yet")
        return global_state(self.env)

    def reset(self, seed=None, options=None):
        """Starts an episode for every robot; a seed rebuilds every random stream (task, IR noise, radio)."""
        if seed is not None:
            self.env.task.reseed(seed)
        timestep = self.env.reset()
        self._started = True
        self.agents = list(self.possible_agents)
        observations = {a: flatten_observation(o) for a, o in zip(self.agents, timestep.observation)}
        return observations, {a: {} for a in self.agents}

    def step(self, actions):
        """Every robot acts at once; all agents finish together when the episode ends."""
        if not self.agents:
            raise ResetNeeded("the episode has ended (or never started): call reset() before step()")
        if not isinstance(actions, Mapping):
            raise ValueError(f"actions must be a dict of agent -> action, got {type(actions).__name__}")
        unknown = [a for a in actions if a not in self.possible_agents]
        if unknown:
            raise ValueError(f"actions has unknown agent key(s) {unknown}; the agents are {self.possible_agents}")
        missing = [a for a in self.agents if a not in actions]
        if missing:
            raise ValueError(f"actions has no entry for agent(s) {missing}; give one action per agent in env.agents")
        timestep = self.env.step(_team_action(self.env, [actions[a] for a in self.possible_agents]))
        done = timestep.last()
        terminated = done and timestep.discount == 0.0
        observations = {a: flatten_observation(o) for a, o in zip(self.possible_agents, timestep.observation)}
        rewards = {a: float(r) for a, r in zip(self.possible_agents, timestep.reward)}
        terminations = {a: terminated for a in self.possible_agents}
        truncations = {a: done and not terminated for a in self.possible_agents}
        infos = {a: {} for a in self.possible_agents}
        if done:
            self.agents = []
        return observations, rewards, terminations, truncations, infos

    def _known(self, agent):
        if agent not in self.observation_spaces:
            raise ValueError(f"unknown agent {agent!r}; the agents are {self.possible_agents}")
        return agent


def gym_env(**kwargs) -> CleaningGymEnv:
    """One robot as a Gymnasium env; keyword arguments as for ``CleaningGymEnv``."""
    return CleaningGymEnv(**kwargs)


def parallel_env(**kwargs) -> CleaningParallelEnv:
    """The team as a PettingZoo ParallelEnv; keyword arguments as for ``CleaningParallelEnv``."""
    return CleaningParallelEnv(**kwargs)


def env(**kwargs):
    """The team as a PettingZoo AEC env (``parallel_to_aec`` of ``parallel_env``); robots act in turn, the
    physics steps once all have chosen."""
    return parallel_to_aec(CleaningParallelEnv(**kwargs))


for _id, _settings in GYM_IDS.items():
    if _id not in gymnasium.registry:
        gymnasium.register(_id, entry_point="swarm_clean.adapters:CleaningGymEnv", kwargs=_settings)
