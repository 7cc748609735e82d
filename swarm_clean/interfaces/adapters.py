"""Adapters: one robot as a Gymnasium env, the team as a PettingZoo ParallelEnv (and AEC env).

Both wrap ``make_env`` unchanged. Observations are flattened to float32 vectors by the task's
``flatten_observation`` (``swarm_clean.task.observations``), the vector every learner of the
package reads: each entry as its owner declared it (``ObservationEntry``), scaled to about
[-1, 1], a feature's entries after the robot's own; your own Feature's entries included
(``features=[...]``).

``import swarm_clean`` registers the Gymnasium ids of ``gym_ids.GYM_IDS`` (``gymnasium.make(
"swarm_clean/Clean-v0", arena=..., reward=..., render_mode="rgb_array")``); ``arena``, ``reward``
and the built-in features (``comm``, ``marks`` …) may be given as configs or as mappings of their
fields, your own features as instances or by class ('module:Class'). ``render_mode="rgb_array"``
frames come from ``swarm_clean.analysis.render.FloorRenderer`` (top camera, with the overlay), one per env
step, played at ``RENDER_FPS``; the renderer and its GL context are made at the first ``render()``.
``render_mode="human"`` shows the env in MuJoCo's viewer (``swarm_clean.analysis.viewer.LiveViewer``,
the window of ``swarm-clean view``), opened at the first ``reset()`` and refreshed after every
``reset()`` and ``step()`` (``render()`` refreshes it too and returns None); ``close()`` closes it.
It needs a display: without one the env warns once that it shows nothing, and runs on.
Copies (``pickle``, ``copy.deepcopy``) continue the current episode; the copy makes its own
renderer when it renders.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping

import gymnasium
import numpy as np
from gymnasium.error import ResetNeeded
from pettingzoo import ParallelEnv
from pettingzoo.utils.conversions import parallel_to_aec

from swarm_clean.interfaces.gym_ids import GYM_IDS  # noqa: F401  (the ids, registered at the package's import)
from swarm_clean.maps.arena import ArenaSpec
from swarm_clean.task.environment import make_env
from swarm_clean.task.observations import (
    flat_observation_space,
    flatten_observation,
    global_state,
    robot_action_space,
    state_space,
)
from swarm_clean.task.rewards import RewardConfig

RENDER_FPS = 4  # one frame per env step (a primitive takes about a second of simulated time)
RENDER_SIZE = (320, 240)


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
            from swarm_clean.analysis.render import parse_size

            render_size = parse_size(render_size)
        self.render_mode = render_mode
        self.render_size = render_size
        self._renderer = None
        self._viewer = None
        self._no_window = False  # "human" without a display: warned once, nothing shown
        self._started = False

    def render(self):
        """The floor now as a (height, width, 3) uint8 RGB frame ("rgb_array"); None otherwise ("human": the
        window shows the env as it is now)."""
        if self.render_mode is None:
            gymnasium.logger.warn("render() was called without a render_mode; "
                                  "build the env with render_mode='rgb_array' to get frames")
            return None
        if not self._started:
            raise ResetNeeded("call reset() before render(): there is no episode to show yet")
        if self.render_mode == "human":
            if self._viewer is None and not self._no_window:
                from swarm_clean.analysis.viewer import LiveViewer

                try:
                    self._viewer = LiveViewer(self.env, speed=None)  # the caller's loop sets the pace
                except ValueError as error:
                    # Gymnasium's check_env and PettingZoo's render_test build every declared mode, also
                    # where there is no display: a window that cannot open is a warning, not an error.
                    warnings.warn(f"render_mode='human' shows nothing: {error}", stacklevel=2)
                    self._no_window = True
            if self._viewer is not None:
                self._viewer.refresh()
            return None
        if self._renderer is None:
            from swarm_clean.analysis.render import FloorRenderer

            self._renderer = FloorRenderer(self.env, self.render_size)
        return self._renderer.frame()

    def _show(self) -> None:
        """Refreshes the window after reset() and step() with render_mode="human"."""
        if self.render_mode == "human":
            self.render()

    def close(self) -> None:
        """Closes the window, frees the renderer (GL context) and the physics; using the env afterwards raises
        ClosedEnvironmentError."""
        if getattr(self, "_viewer", None) is not None:  # first: the window reads the physics until it closes
            self._viewer.close()
            self._viewer = None
        if getattr(self, "_renderer", None) is not None:
            self._renderer.close()
            self._renderer = None
        self.env.close()

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        state["_renderer"] = None  # a GL context cannot be copied; the copy makes its own
        state["_viewer"] = None  # nor can a window: the copy opens its own when it renders
        return state


class CleaningGymEnv(_Rendered, gymnasium.Env):
    """A single e-puck as a Gymnasium env (``make_env`` with n_robots=1).

    Args:
      render_mode: None, "rgb_array" (frames from the floor renderer) or "human" (MuJoCo's viewer).
      render_size: (width, height) of the frames, or "WxH".
      **make_env_kwargs: as for ``make_env``; ``arena`` and ``reward`` may be mappings.
    """

    metadata = {"render_modes": ["rgb_array", "human"], "render_fps": RENDER_FPS}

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
        self._show()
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
        self._show()
        return (flatten_observation(timestep.observation[0]), float(timestep.reward[0]),
                terminated, truncated, info)


class CleaningParallelEnv(_Rendered, ParallelEnv):
    """The team as a PettingZoo ParallelEnv; agents are "robot_0", "robot_1", ...

    Every agent has its own space objects in ``observation_spaces`` and ``action_spaces``.
    ``state()`` is the global state (see ``global_state``) in ``state_space``.

    Args:
      render_mode: None, "rgb_array" or "human".
      render_size: (width, height) of the frames, or "WxH".
      max_cycles: PettingZoo's name for ``max_steps``.
      **make_env_kwargs: as for ``make_env``; ``arena`` and ``reward`` may be mappings.
    """

    metadata = {"render_modes": ["rgb_array", "human"], "name": "swarm_clean_v0", "render_fps": RENDER_FPS,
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
        self._show()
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
        self._show()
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

