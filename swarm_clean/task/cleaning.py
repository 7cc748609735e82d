"""CleaningTask: the tile-cleaning task on e-pucks, in dm_control's Task lifecycle.

The task only runs the lifecycle: place the robots, start and drive each step's motion, let the
robots perceive, let the optional features act, score the step by name, build the observations.
How robots act is their action mode (``actions``), what they observe of themselves their
observation mode (``observing``); what they know lives in ``tilemaps`` (ground truth, private
maps, perception), the reward terms in ``rewards``, the optional parts in ``features`` as
``feature.Feature``.
"""

from __future__ import annotations

import numpy as np
from dm_control.suite import base

from swarm_clean.maps.arena import ArenaLayout
from swarm_clean.sim.motion import MotionConfig
from swarm_clean.sim.physics import CleaningPhysics
from swarm_clean.task.actions import ACTION_MODES
from swarm_clean.task.feature import Feature, stream_key
from swarm_clean.task.observing import OBSERVATIONS
from swarm_clean.task.rewards import RewardConfig, RewardLedger
from swarm_clean.task.stats import EpisodeStats
from swarm_clean.task.tilemaps import TileMaps
from swarm_clean.task.tracking import StepTracker


class CleaningTask(base.Task):
    """N e-pucks clean the dirty tiles of one arena; rewards are individual.

    ``random`` (dm_control's ``task.random``) draws the start poses and the IR sensor noise;
    each feature has its own stream, all restarted together by ``reseed``.
    """

    def __init__(self, layout: ArenaLayout, n_robots: int, *, action_mode: str = "discrete",
                 observation: str = "local", reward: RewardConfig = RewardConfig(),
                 motion: MotionConfig = MotionConfig(), wheel_period: float = 0.1, patch_radius: int = 2,
                 perception: str = "cross", start_poses=None, features: tuple[Feature, ...] = (),
                 random: np.random.RandomState | int | None = None):
        super().__init__(random=random)
        self.layout, self.n_robots, self.start_poses, self.motion = layout, n_robots, start_poses, motion
        self.action_mode, self.observation_mode, self.reward_config = action_mode, observation, reward
        self.actions = ACTION_MODES[action_mode](n_robots, motion, wheel_period)
        self.observing = OBSERVATIONS[observation]()
        self.features = tuple(features)
        if len({f.name for f in self.features}) != len(self.features):
            raise ValueError(f"features must have distinct names, got {[f.name for f in self.features]}")
        self.maps = TileMaps(layout, n_robots, perception=perception, patch_radius=patch_radius)
        self.rewards = RewardLedger(reward, self.features, n_robots)
        self._halting_features = [f for f in self.features if type(f).halted is not Feature.halted]
        self._ending_features = [f for f in self.features if type(f).terminates is not Feature.terminates]
        self.tracker = StepTracker(layout, self.maps, reward)
        self.step_index = 0

    # --- lifecycle --------------------------------------------------------------------------
    def initialize_episode(self, physics: CleaningPhysics) -> None:
        """Places the robots and resets the maps, counters and features."""
        n = self.n_robots
        poses = (random_start_poses(self.layout, self.maps, n, self.random) if self.start_poses is None
                 else [(ix, iy, np.radians(heading)) for ix, iy, heading in self.start_poses])
        for i, (ix, iy, yaw) in enumerate(poses):
            physics.place_robot(i, *self.layout.tile_center(ix, iy), yaw)
        physics.set_wheel_speeds(np.zeros((n, 2)))
        self.maps.reset()
        self.rewards.reset()
        self.step_index = 0
        physics.forward()
        self.tracker.reset([tuple(t) for t in physics.robot_tiles().tolist()])
        self.maps.perceive(self.tracker.tiles, self.step_index)
        for feature in self.features:
            feature.episode_start(self, physics)

    def before_step(self, action, physics: CleaningPhysics) -> None:
        """Checks the actions and starts this step's motion; robots a feature halts stand still."""
        self.tracker.start_step()
        self.actions.start(action, physics, self.layout, self.tracker.tiles)
        halted = []
        for feature in self._halting_features:
            mask = feature.halted(self)
            halted.extend([] if mask is None else np.flatnonzero(mask).tolist())
        self.actions.hold(halted, physics)

    def run_motion(self, physics: CleaningPhysics, on_tick=None, tick_steps: int = 5) -> None:
        """Steps the physics through this step's motion, tracking tiles and contacts as it goes.

        ``on_tick(physics)``, if given, is called after every ``tick_steps`` physics steps (a
        renderer takes frames there); splitting the steps changes nothing in the rollout.
        """
        advance = physics.advance if on_tick is None else _ticking(physics, on_tick, tick_steps)
        self.actions.run(physics, advance, self.tracker.events, self.tracker.track)

    def after_step(self, physics: CleaningPhysics) -> None:
        """Updates the private maps, runs the features and scores the step by name."""
        self.step_index += 1
        self.maps.perceive(self.tracker.tiles, self.step_index)
        for feature in self.features:
            feature.after_motion(self, physics)
        self.rewards.score(self, self.tracker.end_step())

    def get_observation(self, physics: CleaningPhysics) -> list:
        """One OrderedDict per robot (see ``observation_spec``); the features' entries come last."""
        observations = self.observing.observe(physics, self.tracker.tiles, self.maps, self.random)
        for feature in self.features:
            for i, obs in enumerate(observations):
                obs.update(feature.observe(self, physics, i))
        return observations

    def get_reward(self, physics: CleaningPhysics) -> np.ndarray:
        """(n_robots,) individual rewards of the last step."""
        return self.rewards.reward.copy()

    def get_termination(self, physics: CleaningPhysics):
        """0.0 (a terminal discount) when a feature ends the episode, or once no dirt is left unless
        a feature keeps it going (``Feature.terminates``); else None."""
        votes = [f.terminates(self) for f in self._ending_features]
        return 0.0 if True in votes or (False not in votes and not self.maps.dirty_remaining) else None

    def action_spec(self, physics: CleaningPhysics):
        """Discrete: (n,) ints in 0..2. Wheels: (n, 2) rad/s within the e-puck's limit."""
        return self.actions.spec()

    def observation_spec(self, physics: CleaningPhysics) -> list:
        """A list with one OrderedDict of specs per robot: the observation mode's, then each feature's."""
        one = self.observing.spec(self.maps)
        for feature in self.features:
            one.update(feature.observation_spec(self))
        return [one] * self.n_robots

    # --- queries ------------------------------------------------------------------------------
    step_events = property(lambda self: self.tracker.events, doc="This step's StepEvents so far (contacts once moved).")

    @property
    def tiles(self) -> np.ndarray:
        """(n, 2) int array: the tile (ix, iy) under each robot's centre."""
        return np.array(self.tracker.tiles)

    @property
    def tile_list(self) -> list[tuple[int, int]]:
        """The tile (ix, iy) under each robot's centre, as plain tuples."""
        return list(self.tracker.tiles)

    def private_map(self, i: int) -> np.ndarray:
        """Robot ``i``'s knowledge, an int8 array indexed [ix, iy] of TileState values."""
        return self.maps.private_map(i)

    def tile_states(self) -> np.ndarray:
        """Ground truth [ix, iy]: DIRTY, CLEAN (free, no dirt) or OBSTACLE."""
        return self.maps.tile_states()

    def visit_counts(self) -> np.ndarray:
        """How often any robot's centre entered each tile this episode, [ix, iy]."""
        return self.maps.visit_counts()

    def feature(self, name: str) -> Feature | None:
        """The feature called ``name`` (``"comm"``: the radio), or None when the task has none."""
        return next((f for f in self.features if f.name == name), None)

    def reseed(self, seed: int | None) -> None:
        """Restarts every random stream from ``seed``: start poses and IR noise, and each feature's own
        (``SeedSequence([seed, stream_key(its stream)])``, so turning one on leaves the others' draws)."""
        self._random = np.random.RandomState(seed)
        for feature in self.features:
            feature.reseed(None if seed is None else [seed, stream_key(feature.stream or feature.name)])

    def episode_stats(self) -> EpisodeStats:
        """The episode so far as a typed record."""
        maps, rewards, collisions = self.maps, self.rewards, self.tracker.collisions
        return EpisodeStats(
            steps=self.step_index, dirty_initial=maps.dirty_initial, dirty_remaining=maps.dirty_remaining,
            cleaned_per_robot=tuple(maps.cleaned.tolist()), collisions_per_robot=tuple(collisions.tolist()),
            coverage=maps.coverage(), reward_per_robot=tuple(rewards.per_robot().tolist()),
            reward_components={name: tuple(v.tolist()) for name, v in rewards.totals.items()},
            features={f.name: f.stats() for f in self.features if f.stats()})

    def stats(self) -> dict:
        """``episode_stats()`` as plain data (per-robot lists and team figures)."""
        return self.episode_stats().as_dict()


def random_start_poses(layout: ArenaLayout, maps: TileMaps, n_robots: int,
                       random: np.random.RandomState) -> list[tuple[int, int, float]]:
    """(ix, iy, yaw in radians) per robot: distinct free tiles (clean ones while there are enough), random headings."""
    free = layout.free_tiles()
    clean_free = [t for t in free if not maps.initial_dirt[t]]
    pool = clean_free if len(clean_free) >= n_robots else free
    picks = random.choice(len(pool), size=n_robots, replace=False)
    headings = random.randint(0, 4, size=n_robots) * (np.pi / 2)
    return [(pool[p][0], pool[p][1], float(h)) for p, h in zip(picks, headings)]


def _ticking(physics: CleaningPhysics, on_tick, tick_steps: int):
    """``physics.advance`` in chunks of ``tick_steps`` physics steps with ``on_tick(physics)`` after each."""
    chunk_max = max(1, int(tick_steps))

    def advance(nstep: int) -> None:
        done = 0
        while done < nstep:
            chunk = min(chunk_max, nstep - done)
            physics.advance(chunk)
            done += chunk
            on_tick(physics)

    return advance
