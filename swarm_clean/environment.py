"""make_env: the dm_env environment that runs a CleaningTask, one motion primitive per step."""

from __future__ import annotations

import dm_env
import numpy as np
from dm_control.rl import control
from dm_env import specs

from swarm_clean.arena import ArenaSpec
from swarm_clean.features import Feature
from swarm_clean.motion import MotionConfig
from swarm_clean.physics import CleaningPhysics
from swarm_clean.rewards import RewardConfig
from swarm_clean.task import ACTION_MODES, OBSERVATIONS, CleaningTask
from swarm_clean.tilemaps import PERCEPTION


class CleaningEnvironment(control.Environment):
    """A dm_env environment: every robot acts at once; one step runs one primitive per robot.

    Episodes end (discount 0) when no dirt is left and are truncated (discount 1) at ``max_steps``.
    """

    def __init__(self, physics: CleaningPhysics, task: CleaningTask, max_steps: int):
        super().__init__(physics, task)
        self.max_steps = max_steps

    def step(self, action, *, on_tick=None, tick_steps: int = 5) -> dm_env.TimeStep:
        """Runs one primitive (or one wheel period) for every robot; returns the next TimeStep.

        ``on_tick(physics)``, if given, is called after every ``tick_steps`` physics steps of
        the motion (a renderer takes its frames there); it changes nothing in the rollout.
        """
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

    @property
    def n_robots(self) -> int:
        """Number of robots in the arena."""
        return self._task.n_robots


def _validate_start_poses(start_poses, layout, n_robots):
    if start_poses is None:
        return None
    poses = [tuple(p) for p in start_poses]
    if len(poses) != n_robots:
        raise ValueError(f"start_poses has {len(poses)} entries but n_robots={n_robots}")
    seen = set()
    for ix, iy, heading in poses:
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
             patch_radius: int = 2, perception: str = "cross", marks=None, features=()) -> CleaningEnvironment:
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
      seed: seeds every random choice (start poses, sensor noise, radio); ``env.task.reseed``
        restarts them all.
      perception: the tiles a robot perceives around its own: "cross" (its tile and the 4
        adjacent ones) or "tile" (its own tile only).
      marks: None (no marks) or a ``swarm_clean.marks.MarkConfig`` (marks on the floor, read on
        the perceived tiles; see ``swarm_clean.marks``), or a mapping of its fields.
      features: extra ``swarm_clean.features.Feature`` instances (your own sensors, channels,
        reward terms), run after the built-in ones (the radio, then the marks).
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
    if not wheel_period > 0:
        raise ValueError(f"wheel_period must be positive seconds, got {wheel_period!r}")
    if isinstance(patch_radius, bool) or not isinstance(patch_radius, int) or patch_radius < 0:
        raise ValueError(f"patch_radius must be a non-negative integer, got {patch_radius!r}")
    if perception not in PERCEPTION:
        raise ValueError(f"perception={perception!r} is not one of {list(PERCEPTION)}")
    layout = arena.layout()
    n_free = len(layout.free_tiles())
    if n_robots > n_free:
        raise ValueError(f"n_robots={n_robots} is more than the {n_free} free tiles of the arena")
    poses = _validate_start_poses(start_poses, layout, n_robots)
    extra = tuple(features)
    for feature in extra:
        if not isinstance(feature, Feature):
            raise ValueError(f"features must be swarm_clean.features.Feature instances, got {type(feature).__name__}")
    features = []
    if comm is not None:
        from swarm_clean.comm import make_channel

        features.append(make_channel(comm, n_robots, layout))
    if marks is not None:
        from swarm_clean.marks import make_marks

        features.append(make_marks(marks, n_robots, layout.shape, perception, patch_radius))
    physics = CleaningPhysics.from_layout(layout, n_robots)
    task = CleaningTask(layout, n_robots, action_mode=action_mode, observation=observation,
                        reward=reward or RewardConfig(), motion=motion or MotionConfig(),
                        wheel_period=wheel_period, patch_radius=patch_radius, perception=perception,
                        start_poses=poses, features=tuple(features) + extra)
    task.reseed(seed)
    return CleaningEnvironment(physics, task, int(max_steps))
