"""CleaningTask: the tile-cleaning task on e-pucks, in dm_control's Task lifecycle.

The task only runs the lifecycle: place the robots, start and drive each step's motion, let the
robots perceive, let the optional features act, score the step by name, build the observations.
What robots know lives in ``tilemaps`` (ground truth, private maps, perception), the reward terms
in ``rewards``, the optional parts (the radio, ...) in their own modules as ``features.Feature``.
"""

from __future__ import annotations

import collections
import math
import warnings

import numpy as np
from dm_control.suite import base
from dm_env import specs

from swarm_clean.core import epuck
from swarm_clean.maps.arena import ArenaLayout
from swarm_clean.sim.motion import MotionConfig, PrimitiveController
from swarm_clean.sim.physics import CleaningPhysics
from swarm_clean.task.feature import Feature
from swarm_clean.task.rewards import COMPONENTS, RewardConfig, StepEvents, score
from swarm_clean.task.stats import EpisodeStats
from swarm_clean.task.tilemaps import TileMaps, TileState

ACTION_MODES = ("discrete", "wheels")
_STATE_MAX = max(int(state) for state in TileState)  # FREE (a LiDAR's free cells) is the largest value
OBSERVATIONS = ("local", "paper")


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
        self.layout = layout
        self.n_robots = n_robots
        self.action_mode = action_mode
        self.observation_mode = observation
        self.reward_config = reward
        self.motion = motion
        self.wheel_period = wheel_period
        self.start_poses = start_poses
        self.features = tuple(features)
        names = [f.name for f in self.features]
        if len(set(names)) != len(names):
            raise ValueError(f"features must have distinct names, got {names}")
        self.maps = TileMaps(layout, n_robots, perception=perception, patch_radius=patch_radius)
        self._scoring_features = [f for f in self.features if f.components]
        self._halting_features = [f for f in self.features if type(f).halted is not Feature.halted]
        self._ending_features = [f for f in self.features if type(f).terminates is not Feature.terminates]
        # The reward components in reporting order: the core table's, then each feature's.
        self.components = COMPONENTS + tuple(name for f in self._scoring_features for name in f.components)
        self._controller = PrimitiveController(n_robots, motion)
        self._proximity_distance = epuck.ir_distance_for_raw(reward.proximity_threshold)
        self._half_floor = np.array(layout.size) / 2  # layout.tile_of, inlined on the hot path
        self._per_tile = 1.0 / layout.spec.tile_size
        self.step_index = 0
        self._warned_clip = False

    def __setstate__(self, state: dict) -> None:
        # A copy (pickle, deepcopy) gets its own arrays; reward_totals must be views of its _totals again.
        self.__dict__.update(state)
        if "_totals" in state:
            self.reward_totals = dict(zip(self.components, self._totals))

    # --- lifecycle --------------------------------------------------------------------------
    def initialize_episode(self, physics: CleaningPhysics) -> None:
        """Places the robots and resets the maps, counters and features."""
        n = self.n_robots
        for i, (ix, iy, yaw) in enumerate(self._start_poses()):
            x, y = self.layout.tile_center(ix, iy)
            physics.place_robot(i, x, y, yaw)
        physics.set_wheel_speeds(np.zeros((n, 2)))
        self.maps.reset()
        self.collisions = np.zeros(n, dtype=np.int64)
        self.same_tile_steps = [0] * n
        self._totals = np.zeros((len(self.components), n))  # episode sums, one row per component
        self.reward_totals = dict(zip(self.components, self._totals))  # rows of _totals, so they follow
        self.last_components = {name: np.zeros(n) for name in self.components}
        self._reward = np.zeros(n)
        self.step_index = 0
        physics.forward()
        self._tile_list = [tuple(t) for t in physics.robot_tiles().tolist()]
        self._events = StepEvents.empty(n)
        self._enter(self._tile_list)  # a start tile counts as visited (and cleaned), with no reward
        self.maps.perceive(self._tile_list, self.step_index)
        for feature in self.features:
            feature.episode_start(self, physics)

    def before_step(self, action, physics: CleaningPhysics) -> None:
        """Validates the actions and starts this step's motion."""
        n = self.n_robots
        self._step_start_tiles = self._tile_list
        self._events = StepEvents.empty(n)
        if self.action_mode == "discrete":
            actions = np.asarray(action)
            if actions.shape != (n,) or not set(actions.tolist()) <= {0, 1, 2}:
                raise ValueError(f"discrete actions must be {n} ints in {{0, 1, 2}} "
                                 f"(FORWARD, TURN_LEFT, TURN_RIGHT), got {action!r}")
            self._controller.start(actions, physics.robot_poses(), self.layout.tile_center, self._tile_list)
        else:
            if not np.isrealobj(action) or not np.issubdtype(np.asarray(action).dtype, np.number):
                raise ValueError(f"wheel actions must be real numbers of rad/s, got {action!r}")
            speeds = np.asarray(action, dtype=float)
            if speeds.shape != (self.n_robots, 2) or not np.isfinite(speeds).all():
                raise ValueError(f"wheel actions must be a finite ({self.n_robots}, 2) array of "
                                 f"[left, right] rad/s, got shape {speeds.shape}")
            # float32 action spaces round the limit up by ~1e-7: that much is not worth a warning.
            if not self._warned_clip and np.abs(speeds).max() > epuck.MAX_WHEEL_SPEED * (1 + 1e-6):
                self._warned_clip = True
                warnings.warn(f"wheel speeds beyond the e-puck's limit of {epuck.MAX_WHEEL_SPEED} rad/s are "
                              f"clipped to it (got {np.abs(speeds).max():.3g}); this warning is shown once per env",
                              UserWarning, stacklevel=3)
        halted = []
        for feature in self._halting_features:
            mask = feature.halted(self)
            halted.extend([] if mask is None else np.flatnonzero(mask).tolist())
        if self.action_mode == "discrete":
            self._controller.hold(halted)
        else:
            speeds[halted] = 0.0
            physics.set_wheel_speeds(speeds)

    def run_motion(self, physics: CleaningPhysics, on_tick=None, tick_steps: int = 5) -> None:
        """Steps the physics through this step's motion, tracking tiles and contacts as it goes.

        ``on_tick(physics)``, if given, is called after every ``tick_steps`` physics steps (a
        renderer takes frames there); splitting the steps changes nothing in the rollout.
        """
        nstep = max(1, int(round(self.motion.control_period / physics.timestep())))
        advance = physics.advance if on_tick is None else _ticking(physics, on_tick, tick_steps)
        events = self._events
        if self.action_mode == "wheels":
            periods = max(1, int(round(self.wheel_period / self.motion.control_period)))
            for _ in range(periods):
                advance(nstep)
                self._track(physics, physics.pose_list())
            physics.mark_contacts(events.wall, events.obstacle, events.robot)
            return
        controller = self._controller
        poses = physics.pose_list()
        while not controller.done:
            in_contact = physics.mark_contacts(events.wall, events.obstacle, events.robot)
            physics.set_wheel_speeds(controller.command(poses, in_contact))
            advance(nstep)
            poses = physics.pose_list()
            self._track(physics, poses)
        physics.set_wheel_speeds(np.zeros((self.n_robots, 2)))

    def after_step(self, physics: CleaningPhysics) -> None:
        """Updates the private maps, runs the features and scores the step by name."""
        self.step_index += 1
        self.maps.perceive(self._tile_list, self.step_index)
        for feature in self.features:
            feature.after_motion(self, physics)
        events, tiles = self._events, self._tile_list
        for i, tile in enumerate(tiles):
            self.same_tile_steps[i] = self.same_tile_steps[i] + 1 if tile == self._step_start_tiles[i] else 0
            self.collisions[i] += events.wall[i] or events.obstacle[i] or events.robot[i]
            events.shared_tile[i] = tiles.count(tile) > 1
        events.same_tile_steps = list(self.same_tile_steps)
        events.finished = self.maps.dirty_remaining == 0 and any(events.cleaned)
        rows = list(score(self.reward_config, events).values())
        for feature in self._scoring_features:
            extra = feature.reward(self, events)
            rows.extend(extra[name] for name in feature.components)
        values = np.array(rows, dtype=float)  # (components, robots)
        self._totals += values
        self.last_components = dict(zip(self.components, values))
        self._reward = values.sum(axis=0)

    def get_observation(self, physics: CleaningPhysics) -> list:
        """One OrderedDict per robot (see ``observation_spec``); the features' entries come last."""
        observations = []
        if self.observation_mode == "paper":
            scale = np.maximum(np.array(self.layout.shape) - 1, 1)
            for tile in self._tile_list:
                observations.append(collections.OrderedDict(grid_position=(np.array(tile) / scale).astype(np.float32)))
        else:
            poses = physics.robot_poses()
            proximity = epuck.ir_raw(physics.proximity_distances(), self.random)
            for i in range(self.n_robots):
                obs = collections.OrderedDict()
                obs["tile"] = np.array(self._tile_list[i], dtype=np.int32)
                obs["position"] = poses[i, :2].copy()
                obs["heading"] = np.array([np.sin(poses[i, 2]), np.cos(poses[i, 2])])
                obs["proximity"] = proximity[i]
                obs["local_map"] = self.maps.local_patch(i, self._tile_list[i])
                obs["private_map"] = self.maps.private_map(i)
                observations.append(obs)
        for feature in self.features:
            for i, obs in enumerate(observations):
                obs.update(feature.observe(self, physics, i))
        return observations

    def get_reward(self, physics: CleaningPhysics) -> np.ndarray:
        """(n_robots,) individual rewards of the last step."""
        return self._reward.copy()

    def get_termination(self, physics: CleaningPhysics):
        """0.0 (a terminal discount) when a feature ends the episode, or once no dirt is left unless
        a feature keeps it going (``Feature.terminates``); else None."""
        votes = [f.terminates(self) for f in self._ending_features]
        if True in votes or (False not in votes and not self.maps.dirty_remaining):
            return 0.0
        return None

    def action_spec(self, physics: CleaningPhysics):
        """Discrete: (n,) ints in 0..2. Wheels: (n, 2) rad/s within the e-puck's limit."""
        if self.action_mode == "discrete":
            return specs.BoundedArray((self.n_robots,), np.int64, 0, 2, name="primitive")
        limit = epuck.MAX_WHEEL_SPEED
        return specs.BoundedArray((self.n_robots, 2), np.float64, -limit, limit, name="wheel_speeds")

    def observation_spec(self, physics: CleaningPhysics) -> list:
        """A list with one OrderedDict of specs per robot."""
        if self.observation_mode == "paper":
            one = collections.OrderedDict(grid_position=specs.BoundedArray((2,), np.float32, 0.0, 1.0,
                                                                           name="grid_position"))
        else:
            side = 2 * self.maps.patch_radius + 1
            w, h = self.layout.size
            one = collections.OrderedDict(
                tile=specs.BoundedArray((2,), np.int32, 0, max(self.layout.shape) - 1, name="tile"),
                position=specs.BoundedArray((2,), np.float64, -max(w, h) / 2, max(w, h) / 2, name="position"),
                heading=specs.BoundedArray((2,), np.float64, -1.0, 1.0, name="heading"),
                proximity=specs.BoundedArray((8,), np.float64, 0.0, epuck.IR_MAX_RAW, name="proximity"),
                local_map=specs.BoundedArray((side, side), np.int8, 0, _STATE_MAX, name="local_map"),
                private_map=specs.BoundedArray(self.layout.shape, np.int8, 0, _STATE_MAX,
                                               name="private_map"),
            )
        for feature in self.features:
            one.update(feature.observation_spec(self))
        return [one] * self.n_robots

    # --- queries ------------------------------------------------------------------------------
    @property
    def tiles(self) -> np.ndarray:
        """(n, 2) int array: the tile (ix, iy) under each robot's centre."""
        return np.array(self._tile_list)

    @property
    def tile_list(self) -> list[tuple[int, int]]:
        """The tile (ix, iy) under each robot's centre, as plain tuples."""
        return list(self._tile_list)

    def private_map(self, i: int) -> np.ndarray:
        """Robot ``i``'s knowledge, an int8 array indexed [ix, iy] of TileState values."""
        return self.maps.private_map(i)

    def local_map(self, i: int) -> np.ndarray:
        """Robot ``i``'s private map in a (2r+1)^2 window around it, [dx, dy]; off-grid is OBSTACLE."""
        return self.maps.local_patch(i, self._tile_list[i])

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
        """Restarts every random stream from ``seed``: start poses and IR noise, and each feature's own.

        Feature k's stream is ``SeedSequence([seed, feature.stream])``, so turning one feature on
        leaves the others' draws as they were.
        """
        self._random = np.random.RandomState(seed)
        for feature in self.features:
            feature.reseed(None if seed is None else [seed, getattr(feature, "stream", 0)])

    def episode_stats(self) -> EpisodeStats:
        """The episode so far as a typed record."""
        maps = self.maps
        totals = self.reward_totals
        per_robot = self._totals.sum(axis=0)
        return EpisodeStats(
            steps=self.step_index, dirty_initial=maps.dirty_initial, dirty_remaining=maps.dirty_remaining,
            cleaned_per_robot=tuple(maps.cleaned.tolist()), collisions_per_robot=tuple(self.collisions.tolist()),
            coverage=maps.coverage(), reward_per_robot=tuple(per_robot.tolist()),
            reward_components={name: tuple(v.tolist()) for name, v in totals.items()},
            features={f.name: f.stats() for f in self.features if f.stats()})

    def stats(self) -> dict:
        """``episode_stats()`` as plain data (per-robot lists and team figures)."""
        return self.episode_stats().as_dict()

    # --- internals ---------------------------------------------------------------------------
    def _start_poses(self) -> list[tuple[int, int, float]]:
        if self.start_poses is not None:
            return [(ix, iy, np.radians(h)) for ix, iy, h in self.start_poses]
        free = self.layout.free_tiles()
        clean_free = [t for t in free if not self.maps.initial_dirt[t]]
        pool = clean_free if len(clean_free) >= self.n_robots else free
        picks = self.random.choice(len(pool), size=self.n_robots, replace=False)
        headings = self.random.randint(0, 4, size=self.n_robots) * (np.pi / 2)
        return [(pool[p][0], pool[p][1], float(h)) for p, h in zip(picks, headings)]

    def _track(self, physics: CleaningPhysics, poses: list) -> None:
        hx, hy, k = self._half_floor[0], self._half_floor[1], self._per_tile
        tiles = [(math.floor((x + hx) * k), math.floor((y + hy) * k)) for x, y, _ in poses]
        if tiles != self._tile_list:
            self._tile_list = tiles
            self._enter(tiles)
        if self.reward_config.proximity:
            d = physics.proximity_distances()
            for i in np.flatnonzero(((d >= 0) & (d < self._proximity_distance)).any(axis=1)):
                self._events.near[i] = True

    def _enter(self, tiles: list) -> None:
        # Called whenever some robot's tile changed; TileMaps ignores a robot still on its tile.
        events = self._events
        for i, tile in enumerate(tiles):
            cleaned, new = self.maps.enter(i, tile)
            events.cleaned[i] += cleaned
            events.new_tiles[i] += new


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
