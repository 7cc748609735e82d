"""make_env: the dm_env environment that runs a CleaningTask, one motion primitive per step."""

from __future__ import annotations

from typing import Mapping

import dm_env
import numpy as np
from dm_control.rl import control

from swarm_clean.arena import ArenaSpec
from swarm_clean.configs import check_number
from swarm_clean.motion import MotionConfig
from swarm_clean.physics import CleaningPhysics
from swarm_clean.rewards import RewardConfig
from swarm_clean.task import ACTION_MODES, OBSERVATIONS, CleaningTask


class CleaningEnvironment(control.Environment):
    """A dm_env environment: every robot acts at once; one step runs one primitive per robot.

    Episodes end (discount 0) when no dirt is left and are truncated (discount 1) at ``max_steps``.
    """

    def __init__(self, physics: CleaningPhysics, task: CleaningTask, max_steps: int):
        super().__init__(physics, task)
        self.max_steps = max_steps

    def step(self, action) -> dm_env.TimeStep:
        """Runs one primitive (or one wheel period) for every robot; returns the next TimeStep."""
        if self._reset_next_step:
            return self.reset()
        self._task.before_step(action, self._physics)
        self._task.run_motion(self._physics)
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

    @property
    def n_robots(self) -> int:
        """Number of robots in the arena."""
        return self._task.n_robots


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
        if (ix, iy) in layout.obstacles:
            raise ValueError(f"start_poses tile ({ix}, {iy}) is an obstacle tile")
        if (ix, iy) in seen:
            raise ValueError(f"start_poses puts two robots on tile ({ix}, {iy})")
        if heading % 90 != 0:
            raise ValueError(f"start_poses heading {heading} must be a multiple of 90 degrees")
        seen.add((ix, iy))
    return [(int(ix), int(iy), float(h)) for ix, iy, h in poses]


def make_env(arena: ArenaSpec | None = None, n_robots: int = 1, *, action_mode: str = "discrete",
             observation: str = "local", reward: RewardConfig | None = None, comm=None,
             max_steps: int = 1000, start_poses=None, seed: int | None = None,
             motion: MotionConfig | None = None, wheel_period: float = 0.1,
             patch_radius: int = 2) -> CleaningEnvironment:
    """Builds the cleaning environment.

    Args:
      arena: the floor (default: the reference 10 x 10 arena).
      n_robots: e-pucks, placed on distinct free tiles.
      action_mode: "discrete" (0 FORWARD, 1 TURN_LEFT, 2 TURN_RIGHT per robot) or "wheels"
        ((n, 2) wheel speeds in rad/s held for ``wheel_period`` seconds).
      observation: "local" (tile, position, heading, IR, private-map patch) or "paper" (the
        reference's normalised grid position).
      comm: None (no radio) or a ``swarm_clean.comm.CommConfig``.
      start_poses: [(ix, iy, heading_deg), ...] or None for random free tiles and headings.
      seed: seeds every random choice (start poses, sensor noise, radio).
    """
    arena = ArenaSpec() if arena is None else arena
    if not isinstance(arena, ArenaSpec):
        raise ValueError(f"arena must be an ArenaSpec, got {type(arena).__name__}")
    if action_mode not in ACTION_MODES:
        raise ValueError(f"action_mode={action_mode!r} is not one of {list(ACTION_MODES)}")
    if observation not in OBSERVATIONS:
        raise ValueError(f"observation={observation!r} is not one of {list(OBSERVATIONS)}")
    if isinstance(n_robots, bool) or not isinstance(n_robots, (int, np.integer)) or n_robots < 1:
        raise ValueError(f"n_robots must be a positive integer, got {n_robots!r}")
    if isinstance(max_steps, bool) or not isinstance(max_steps, (int, np.integer)) or max_steps < 1:
        raise ValueError(f"max_steps must be a positive integer, got {max_steps!r}")
    check_number("make_env", "wheel_period", wheel_period, minimum=0, exclusive_minimum=True, maximum=60)
    if seed is not None:
        check_number("make_env", "seed", seed, minimum=0, maximum=2 ** 32 - 1, integer=True)
    if isinstance(reward, Mapping):
        reward = RewardConfig.from_dict(reward)
    if reward is not None and not isinstance(reward, RewardConfig):
        raise ValueError(f"reward must be a RewardConfig, a mapping of its fields, or None; got {reward!r}")
    if isinstance(patch_radius, bool) or not isinstance(patch_radius, int) or patch_radius < 0:
        raise ValueError(f"patch_radius must be a non-negative integer, got {patch_radius!r}")
    layout = arena.layout()
    n_free = len(layout.free_tiles())
    if n_robots > n_free:
        raise ValueError(f"n_robots={n_robots} is more than the {n_free} free tiles of the arena")
    poses = _validate_start_poses(start_poses, layout, n_robots)
    random = np.random.RandomState(seed)
    channel = None
    if comm is not None:
        from swarm_clean.comm import make_channel

        # The radio draws from its own stream, so turning it on leaves start poses and sensor noise as they were.
        radio_seed = np.random.SeedSequence(None if seed is None else [seed, 1])
        channel = make_channel(comm, n_robots, layout, np.random.RandomState(np.random.MT19937(radio_seed)))
    physics = CleaningPhysics.from_layout(layout, n_robots)
    task = CleaningTask(layout, n_robots, action_mode=action_mode, observation=observation,
                        reward=reward or RewardConfig(), motion=motion or MotionConfig(),
                        wheel_period=wheel_period, patch_radius=patch_radius, start_poses=poses,
                        channel=channel, random=random)
    return CleaningEnvironment(physics, task, int(max_steps))
