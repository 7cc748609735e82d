"""make_batch_env: B arenas of the cleaning task stepped at once on the tile backend.

Arrays have a leading arena axis: observations ``(B, n_robots, ...)`` per entry, rewards
``(B, n_robots)``, ``terminated``/``truncated`` ``(B,)``. The motion and the sensors are the tile
backend's (``swarm_clean.sim.tiles``: ``resolve_step``, the measured IR table); the task's rules
are the single-arena task's, on arrays: the reward terms are the same functions
(``rewards.score`` over (B, n) events), the start poses the same draw (``random_start_poses``),
and tile entering, perception, patches and stats follow ``tracking``/``tilemaps`` step for step
(``tests/test_batch.py`` checks the batch against B separate ``make_env(backend="tiles")`` runs).

Seeds: arena b's k-th episode is the first episode of
``make_env(floor, n_robots, seed=episode_seed(seed, b, k), backend="tiles")`` (with
``new_floors=True`` on ``floor = floor_spec(arena, seed, b, k)``), so each is reproducible on its own.

Vectorised features:

- the compass (``compass=True``), the egocentric patch (``ego_map=True``) and the blocked sensor
  (``blocked=True``): ``kernels.nearest_target``, ``kernels.ego_map`` and the step's contacts;
- the marks (``marks=MarkConfig(...)``), the radio (``comm=CommConfig(...)``), the battery
  (``battery=BatteryConfig(...)``) and the LiDAR with its mapping (``lidar=LidarConfig(...)``): each
  feature's own rules over arrays with a leading arena axis (``features.marks.MarkFloor``,
  ``features.radio.Channels``, ``features.battery.Batteries``, ``features.lidar.LidarRings`` through
  ``batch_lidar``), which the single-arena feature runs with B = 1. With the radio the private maps
  keep each entry's ``learned_at``; the radio and the LiDAR draw from each arena's own streams, seeded
  as its single env's (``kernels.draw_uniforms``, ``kernels.draw_normals_counted``).

With a feature of your own the batch steps B single-arena tile envs in turn (``LoopedBatchEnv``), at their speed.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from swarm_clean.maps.arena import ArenaSpec
from swarm_clean.sim import tile_model, tiles
from swarm_clean.task import batch_kernels as kernels
from swarm_clean.task.batch_lidar import BatchLidar
from swarm_clean.task.cleaning import random_start_poses
from swarm_clean.task.feature import stream_key
from swarm_clean.task.features.battery import Batteries, Battery, BatteryConfig
from swarm_clean.task.features.compass import scales as compass_scales
from swarm_clean.task.features.egocentric import ego_indices
from swarm_clean.task.features.lidar import LidarConfig
from swarm_clean.task.features.marks import MarkConfig, MarkFloor
from swarm_clean.task.features.radio import Channels, CommConfig, RadioChannel, channel_random
from swarm_clean.task.rewards import COMPONENTS, RewardConfig, StepEvents, score
from swarm_clean.task.stats import EpisodeStats
from swarm_clean.task.tilemaps import PERCEPTION, TileState

_OBSTACLE, _DIRTY, _CLEAN = int(TileState.OBSTACLE), int(TileState.DIRTY), int(TileState.CLEAN)


def episode_seed(seed: int | None, arena: int, episode: int) -> int | None:
    """The seed of arena ``arena``'s ``episode``-th episode (start poses and IR noise)."""
    if seed is None:
        return None
    return int(np.random.SeedSequence([int(seed), int(arena), int(episode)]).generate_state(1)[0])


def floor_spec(arena: ArenaSpec, seed: int | None, index: int, episode: int) -> ArenaSpec:
    """With ``new_floors``: arena ``index``'s floor in its ``episode``-th episode (a map's floor never changes)."""
    if arena.map is not None:
        return arena
    floor_seed = np.random.SeedSequence([0 if seed is None else int(seed), int(index), int(episode), 1])
    return dataclasses.replace(arena, seed=int(floor_seed.generate_state(1)[0]))


class BatchEnv:
    """B arenas with ``n_robots`` each on the tile backend: the core task, the on/off features of ``FEATURES``,
    the marks (``marks``: a ``MarkConfig``, or None for none), the radio (``comm``: a ``CommConfig`` or None),
    the battery (``battery``: a ``BatteryConfig`` or None; the arena must have bases) and the LiDAR (``lidar``:
    a ``LidarConfig`` or None).

    ``reset()`` starts every arena and returns the observation dict; ``step(actions)`` takes
    ``(B, n)`` primitives and returns ``(observation, reward, terminated, truncated)``. An arena
    whose episode ended is reset by its next ``step`` (its actions are ignored then, its reward is 0;
    ``first`` marks it), as dm_env and Gymnasium's next-step autoreset do (``autoreset="off"``: it stands
    still, reward 0, until ``reset`` or ``begin`` starts it again); ``autoreset="same_step"``
    resets it in the step that ended it instead (Stable-Baselines3's way), keeping the last
    observation in ``final_observation``. ``stats(b)`` is arena b's episode so far (the one that
    just ended, before its reset) in ``task.stats()``'s form.
    """

    FEATURES = ("compass", "ego_map", "blocked")  # the built-in features it computes itself (``features=``)

    def __init__(self, arena: ArenaSpec, n_robots: int, n_arenas: int, *, seed: int | None = None,
                 observation: str = "local", reward: RewardConfig | None = None, max_steps: int = 1000,
                 patch_radius: int = 2, perception: str = "cross", new_floors: bool = False,
                 ir_noise: bool = True, autoreset: str = "next_step", start_poses=None, private_maps: bool = True,
                 features=(), marks: MarkConfig | None = None, comm: CommConfig | None = None,
                 battery: BatteryConfig | None = None, lidar: LidarConfig | None = None):
        self.arena, self.n_robots, self.n_arenas, self.seed = arena, n_robots, n_arenas, seed
        self.observation_mode, self.reward_config = observation, reward or RewardConfig()
        self.max_steps, self.patch_radius, self.new_floors = int(max_steps), patch_radius, new_floors
        self.ir_noise, self.autoreset, self.start_poses = ir_noise, autoreset, start_poses
        self.private_maps = private_maps  # False leaves the whole maps out of the observation (no learner reads them)
        self._footprint = np.array(PERCEPTION[perception], dtype=np.int64)
        self.model = tile_model.load()
        layout = arena.layout()
        self.shape = layout.shape
        unknown = set(features) - set(self.FEATURES)
        if unknown:
            raise ValueError(f"BatchEnv computes the features {list(self.FEATURES)}, not {sorted(unknown)}: "
                             "make_batch_env steps single envs for the others")
        self.features = frozenset(features)
        self._compass_scales = compass_scales(layout, observation)  # as TargetCompass scales it
        self._ego_index = ego_indices(patch_radius) if "ego_map" in self.features else None  # the ego cells
        self.tile_size = arena.tile_size
        self._half = np.array(layout.size) / 2
        B, n, (cols, rows), r = n_arenas, n_robots, self.shape, patch_radius
        self.layouts = [layout] * B
        self.grid = np.empty((B, cols + 2, rows + 2), np.int8)
        self.initial_dirt = np.empty((B, cols, rows), bool)
        self.dirt = np.zeros((B, cols, rows), bool)
        self.tiles = np.zeros((B, n, 2), np.int64)
        self.quarter = np.zeros((B, n), np.int64)
        # Private maps with a ring of OBSTACLE r wide, so a patch is a plain slice (off-grid reads OBSTACLE).
        self.knowledge = np.full((B, n, cols + 2 * r, rows + 2 * r), _OBSTACLE, np.int8)
        self.visits = np.zeros((B, n, cols, rows), np.int32)
        self.last_entered = np.full((B, n, 2), -1, np.int64)
        self.same_tile_steps = np.zeros((B, n), np.int64)
        self.collisions = np.zeros((B, n), np.int64)
        self.cleaned = np.zeros((B, n), np.int64)
        self.battery = None if battery is None else Batteries(battery, B, n, layout)
        self.component_names = COMPONENTS + (() if battery is None else Battery.components)  # the task's order
        self.totals = np.zeros((len(self.component_names), B, n))  # episode sums per component; (C, B, n) sums fast
        self._components = np.zeros((len(self.component_names), B, n))
        self.steps = np.zeros(B, np.int64)
        self.episodes = np.zeros(B, np.int64)
        self.dirty_initial = np.zeros(B, np.int64)
        self.dirty_remaining = np.zeros(B, np.int64)
        self.time = np.zeros(B)
        self.done = np.ones(B, bool)
        self._blocked = np.zeros((B, n))
        # Each arena's RandomState (start poses, then IR noise), its MT19937 state kept as arrays for the kernel.
        self._mt_key = np.zeros((B, 624), np.uint32)
        self._mt_pos = np.zeros(B, np.int64)
        self._has_gauss = np.zeros(B, np.bool_)
        self._gauss = np.zeros(B)
        self._arange_b = np.arange(B)
        self._raw_table, self._sigma_table = kernels.ir_tables(self.model)
        self.marks = None if marks is None else MarkFloor(marks, B, self.shape, perception, patch_radius)
        self.radio = None if comm is None else Channels(comm, B, n)
        # with the radio: the step each private-map entry was observed, and each arena's radio stream (MT19937)
        self.learned_at = None if comm is None else np.full((B, n, cols, rows), -1, np.int32)
        self._radio_key = np.zeros((B if comm else 0, 624), np.uint32)
        self._radio_pos = np.zeros(B if comm else 0, np.int64)
        self.lidar = None if lidar is None else BatchLidar(lidar, B, n, layout, _YAW)
        self._started = False

    # --- episodes ------------------------------------------------------------------------------
    def reset(self, mask: np.ndarray | None = None) -> dict:
        """Starts a new episode in every arena (or the arenas where ``mask`` is True); returns the observation."""
        which = np.arange(self.n_arenas) if mask is None else np.flatnonzero(mask)
        if self._started or mask is not None:
            self.episodes[which] += 1
        self._started = True
        for b in which.tolist():
            self._reset_arena(b)
        return self._observe()

    def begin(self, seeds) -> dict:
        """Starts every arena's episode from its own seed (``seeds[b]``, an int or None) instead of
        ``episode_seed``: arena b then plays ``make_env(..., seed=seeds[b])``'s first episode (a trainer's
        round of episodes); returns the observation."""
        if len(seeds) != self.n_arenas:
            raise ValueError(f"begin needs one seed per arena ({self.n_arenas}), got {len(seeds)}")
        self._started = True
        for b, seed in enumerate(seeds):
            self._reset_arena(b, seed=seed)
        return self._observe()

    def _reset_arena(self, b: int, seed="episode") -> None:
        k = int(self.episodes[b])
        if self.new_floors:
            self.layouts[b] = floor_spec(self.arena, self.seed, b, k).layout()
        layout = self.layouts[b]
        walls = layout.wall_mask()
        for t in layout.outside:
            walls[t] = True
        self.grid[b] = tiles.padded_grid(layout.obstacle_mask(), walls)
        self.initial_dirt[b] = layout.dirt_mask()
        self.dirt[b] = self.initial_dirt[b]
        self.dirty_initial[b] = self.dirty_remaining[b] = int(self.initial_dirt[b].sum())
        seed = episode_seed(self.seed, b, k) if seed == "episode" else seed
        rng = np.random.RandomState(seed)
        poses = (random_start_poses(layout, _Dirt(self.initial_dirt[b]), self.n_robots, rng)
                 if self.start_poses is None else [(ix, iy, np.radians(h)) for ix, iy, h in self.start_poses])
        for i, (ix, iy, yaw) in enumerate(poses):
            self.tiles[b, i] = ix, iy
            self.quarter[b, i] = round(yaw / (np.pi / 2)) % 4
        r = self.patch_radius
        self.knowledge[b] = _OBSTACLE
        self.knowledge[b, :, r:r + self.shape[0], r:r + self.shape[1]] = 0
        self.visits[b] = 0
        self.last_entered[b] = -1
        self.same_tile_steps[b] = self.collisions[b] = self.cleaned[b] = 0
        self.totals[:, b] = 0.0
        self.steps[b] = 0
        self.time[b] = 0.0
        self.done[b] = False
        self._blocked[b] = 0.0
        if self.marks is not None:
            self.marks.reset(b)
        if self.battery is not None:
            self.battery.start(b, self.tiles[b], self._poses(b), 0.0)
        if self.radio is not None:  # the stream its single env's radio draws from (``CleaningTask.reseed``)
            self.radio.reset(b)
            self.learned_at[b] = -1
            stream = channel_random(None if seed is None else [seed, stream_key(RadioChannel.stream or "comm")])
            _, self._radio_key[b], self._radio_pos[b], _, _ = stream.get_state()
        _, self._mt_key[b], self._mt_pos[b], self._has_gauss[b], self._gauss[b] = rng.get_state()
        scratch = np.zeros((self.n_arenas, self.n_robots), np.int64)  # the start tiles count no reward
        only = np.zeros(self.n_arenas, bool)
        only[b] = True
        self._enter(self.tiles, scratch, scratch.copy(), only)
        self._perceive(only)
        if self.lidar is not None:  # as in a task: the first scan after the first perception
            self.lidar.start(b, seed)
            self._scan(np.array([b]))

    # --- the step ------------------------------------------------------------------------------
    def step(self, actions) -> tuple[dict, np.ndarray, np.ndarray, np.ndarray]:
        """One primitive per robot in every arena: ``actions`` (B, n) ints in 0..2 (0 FORWARD, 1 LEFT, 2 RIGHT)."""
        actions = np.asarray(actions)
        B, n = self.n_arenas, self.n_robots
        if actions.shape != (B, n) or not np.issubdtype(actions.dtype, np.integer) or \
                (actions.size and (actions.min() < 0 or actions.max() > 2)):
            raise ValueError(f"actions must be a ({B}, {n}) array of ints in 0..2 (FORWARD, TURN_LEFT, TURN_RIGHT), "
                             f"got shape {actions.shape} dtype {actions.dtype}")
        if not self._started:
            raise RuntimeError("call reset() before step()")
        restart = self.done.copy()
        live = ~restart
        start_tiles = self.tiles.copy()
        new_tiles, new_quarter = np.empty_like(self.tiles), np.empty_like(self.quarter)
        contact, entered = np.empty((B, n), np.int8), np.empty_like(self.tiles)
        kind = np.empty((B, n), np.int8)
        halted = np.broadcast_to(restart[:, None], (B, n))
        if self.battery is not None:  # depleted and returned robots stand still
            halted = halted | self.battery.halted()
        tiles.resolve_step(self.grid, self.tiles, self.quarter, actions.astype(np.int64, copy=False),
                           np.ascontiguousarray(halted), new_tiles, new_quarter, contact, entered, kind)
        cleaned, new = np.zeros((B, n), np.int64), np.zeros((B, n), np.int64)
        crossed = entered[:, :, 0] >= 0
        if crossed.any():  # the centres that crossed into a robot's tile before backing up (TilePhysics)
            self._enter(np.where(crossed[:, :, None], entered, new_tiles), cleaned, new, live)
        self._enter(new_tiles, cleaned, new, live)
        self.tiles, self.quarter = new_tiles, new_quarter
        if "blocked" in self.features:  # the blocked feature's reading: the step ended in a contact
            self._blocked = ((contact != 0) & live[:, None]).astype(np.float64)
        wall, obstacle, robot = (contact & tiles.CONTACT_WALL) > 0, (contact & tiles.CONTACT_OBSTACLE) > 0, \
            (contact & tiles.CONTACT_ROBOT) > 0
        shared, near, finished = np.empty((B, n), bool), np.empty((B, n), bool), np.empty(B, bool)
        kernels.end_step(new_tiles, start_tiles, contact, live, self.same_tile_steps, self.collisions, shared, near,
                         self.dirty_remaining, cleaned, finished, kind, self.model.periods, self.model.control_period,
                         self.time)
        events = StepEvents(wall, obstacle, robot, cleaned, new, self.same_tile_steps, shared, near, finished)
        components = self._components
        terms = list(score(self.reward_config, events).values())
        if self.battery is not None:  # as in a task: the battery's step after the motion, its terms after the core's
            share = np.where(self.dirty_initial > 0, 1.0 - self.dirty_remaining / np.maximum(self.dirty_initial, 1), 1.0)
            self.battery.step(new_tiles, self._poses(), self.time, share, live)
            terms += self.battery.reward(self.reward_config, share).values()
        for k, term in enumerate(terms):
            components[k] = term  # (C, B, n)
        components[:, restart] = 0.0
        self.totals += components
        reward = components.sum(axis=0)
        self.steps += live
        self._perceive(live)
        if self.lidar is not None:  # as in a task: after perception, before the radio sends the maps
            self._scan(np.flatnonzero(live))
        r, (cols, rows) = self.patch_radius, self.shape
        knowledge = self.knowledge[:, :, r:r + cols, r:r + rows]
        if self.radio is not None:  # as in a task: after perception, before the marks read the maps
            self._exchange(knowledge, live)
        if self.marks is not None:  # as in a task, the marks' step comes after perception and reads the maps
            self.marks.step(self.tiles, self.marks.targets(self.tiles, self.quarter, knowledge), live)
        terminated = live & (self.dirty_remaining == 0 if self.battery is None else self.battery.finished())
        truncated = live & ~terminated & (self.steps >= self.max_steps)
        self.done = terminated | truncated
        if self.autoreset == "off":
            self.done |= restart  # an ended arena waits for reset() or begin()
        self.last_components = components  # overwritten by the next step
        if restart.any() and self.autoreset != "off":
            self.episodes[restart] += 1
            for b in np.flatnonzero(restart).tolist():
                self._reset_arena(b)
        self.first = restart
        observation = self._observe()
        if self.autoreset == "same_step" and self.done.any():
            ended = np.flatnonzero(self.done)
            self.first = self.done.copy()  # before the resets below clear ``done``
            self.final_observation = {key: value[ended] for key, value in observation.items()}
            self.final_stats = {b: self.stats(b) for b in ended.tolist()}
            self.episodes[ended] += 1
            for b in ended.tolist():
                self._reset_arena(b)
            for key, value in self._observe(ended).items():
                observation[key][ended] = value
            self.done[:] = False
        return observation, reward, terminated, truncated

    def _enter(self, positions: np.ndarray, cleaned: np.ndarray, new: np.ndarray, live: np.ndarray) -> None:
        """Every robot's centre of the ``live`` arenas is on ``positions`` (B, n, 2): ``TileMaps.enter``
        robot by robot, so the first in index order cleans a tile two robots enter together."""
        kernels.enter(positions, live, self.last_entered, self.visits, self.dirt, self.dirty_remaining, self.cleaned,
                      cleaned, new)

    def _perceive(self, live: np.ndarray) -> None:
        """``TileMaps.perceive``: each robot of the ``live`` arenas observes its footprint."""
        kernels.perceive(self.tiles, live, self._footprint, self.grid, self.dirt, self.knowledge, self.patch_radius,
                         self.steps, _NO_STAMPS if self.learned_at is None else self.learned_at)

    def _scan(self, arenas: np.ndarray) -> None:
        """The LiDAR's scan and mapping in ``arenas``, into the private maps (stamped when they keep ``learned_at``)."""
        which = slice(None) if arenas.size == self.n_arenas else arenas  # every arena: views, not copies
        self.lidar.scan(arenas, self.grid, self._poses(which), self.quarter[which], self.knowledge, self.patch_radius,
                        _NO_STAMPS if self.learned_at is None else self.learned_at, self.steps)

    def _exchange(self, knowledge: np.ndarray, live: np.ndarray) -> None:
        """The radio's slots in the ``live`` arenas over the private maps ``knowledge`` (B, n, cols, rows), each
        arena's numbers from its own stream."""
        uniforms, count = None, self.radio.draws_per_step
        if count:
            which = np.flatnonzero(live)
            drawn = np.empty((which.size, count))
            kernels.draw_uniforms(self._radio_key, self._radio_pos, which, drawn)
            if which.size == self.n_arenas:
                uniforms = drawn
            else:  # an arena that does not step draws nothing (its rows stay 0 and are not read)
                uniforms = np.zeros((self.n_arenas, count))
                uniforms[which] = drawn
        self.radio.exchange(self.steps, self.tiles, knowledge, self.learned_at, uniforms, live)

    # --- observations and stats ----------------------------------------------------------------
    def _observe(self, b: np.ndarray | None = None) -> dict:
        """Every entry of arenas ``b`` (default all), arrays (len(b), n, ...): the observation mode's, then the
        features' in the task's order (in the paper mode too, as a single env gives them)."""
        b = self._arange_b if b is None else b
        n, r = self.n_robots, self.patch_radius
        tiles_b = self.tiles[b]
        observation = ({"grid_position": (tiles_b / np.maximum(np.array(self.shape) - 1, 1)).astype(np.float32)}
                       if self.observation_mode == "paper" else self._local(b, tiles_b))  # paper: no IR, no noise
        if "compass" in self.features:
            observation["nearest_target"] = target = np.empty((len(b), n, 4))
            kernels.nearest_target(b, self.tiles, self.quarter, self.knowledge, r, _COS_Q, _SIN_Q,
                                   float(self.tile_size), *self._compass_scales, target)
        if self._ego_index is not None:
            side = 2 * r + 1
            observation["ego_map"] = ego = np.empty((len(b), n, side, side), np.int8)
            kernels.ego_map(b, self.tiles, self.quarter, self.knowledge, self._ego_index, ego)
        if "blocked" in self.features:
            observation["blocked"] = self._blocked[b][:, :, None]
        if self.battery is not None:
            quarter = self.quarter[b]
            observation.update(self.battery.observe(self._poses(b)[..., :2], _COS_Q[quarter], _SIN_Q[quarter], b))
        if self.lidar is not None:
            observation.update(self.lidar.observe(b))
        if self.marks is not None:  # the features' entries in the task's order: the marks' last
            observation.update(self.marks.window(tiles_b, b))
        return observation

    def _local(self, b: np.ndarray, tiles_b: np.ndarray) -> dict:
        """The local (or portable) mode's entries; the IR noise one (n, 8) draw from the arena's stream per call."""
        n, (cols, rows), r = self.n_robots, self.shape, self.patch_radius
        proximity = np.empty((len(b), n, 8))
        local_map = np.empty((len(b), n, 2 * r + 1, 2 * r + 1), np.int8)
        position, heading = np.empty((len(b), n, 2)), np.empty((len(b), n, 2))
        noise = np.empty((len(b), n * 8))
        if self.ir_noise:
            kernels.draw_normals(self._mt_key, self._mt_pos, self._has_gauss, self._gauss, b, noise)
        kernels.observe_local(b, self.grid, self.tiles, self.quarter, self.knowledge, r, self._raw_table,
                              self._sigma_table, noise, self.ir_noise, proximity, local_map, position, heading,
                              float(self.tile_size), _SIN_COS)
        inner = self.knowledge[:, :, r:r + cols, r:r + rows]
        return {"tile": tiles_b.astype(np.int32),
                **({} if self.observation_mode == "portable" else {"position": position}),
                "heading": heading, "proximity": proximity, "local_map": local_map,
                **({"private_map": inner.copy() if len(b) == self.n_arenas else inner[b]} if self.private_maps else {})}

    def state(self) -> np.ndarray:
        """Every arena's global state (B, S) float32, ``observations.global_state`` of its single env: the
        ground-truth tiles [ix, iy] / 3, then per robot x / (width / 2), y / (height / 2), sin and cos of its
        yaw, then with marks every tile's mark strength / ``MarkConfig.strength`` (the other features add none)."""
        truth = np.where(self.dirt, np.int8(TileState.DIRTY), np.int8(TileState.CLEAN))
        truth[self.grid[:, 1:-1, 1:-1] != tiles.FREE] = TileState.OBSTACLE
        B, n = self.n_arenas, self.n_robots
        (hx, hy), poses = self._half, np.empty((B, n, 4))
        poses[..., :2] = self._poses()[..., :2] / (hx, hy)
        poses[..., 2:] = _SIN_COS[self.quarter]
        parts = [truth.reshape(B, -1) / float(TileState.OBSTACLE), poses.reshape(B, -1)]
        if self.marks is not None:
            parts.append(self.marks.state())
        parts = np.concatenate(parts, axis=1)
        return np.clip(parts, -1.0, 1.0).astype(np.float32)

    def _poses(self, arenas=slice(None)) -> np.ndarray:
        """(len(arenas), n, 3) each robot's (x, y, yaw) in ``arenas`` (default all), as ``TilePhysics.pose_list``
        gives it: its tile's centre and its heading."""
        ts, (hx, hy) = self.tile_size, self._half
        tiles = self.tiles[arenas]
        poses = np.empty(tiles.shape[:-1] + (3,))
        poses[..., 0] = (tiles[..., 0] + 0.5) * ts - hx
        poses[..., 1] = (tiles[..., 1] + 0.5) * ts - hy
        poses[..., 2] = _YAW[self.quarter[arenas]]
        return poses

    def stats(self, b: int) -> dict:
        """Arena ``b``'s episode so far, as ``task.stats()`` gives it."""
        visited = self.visits[b].any(axis=0)
        free = self.grid[b, 1:-1, 1:-1] == tiles.FREE
        totals = self.totals[:, b]
        r, (cols, rows) = self.patch_radius, self.shape
        lidar = None if self.lidar is None else self.lidar.stats(b, self.knowledge[b, :, r:r + cols, r:r + rows], ~free)
        return EpisodeStats(
            steps=int(self.steps[b]), dirty_initial=int(self.dirty_initial[b]),
            dirty_remaining=int(self.dirty_remaining[b]), cleaned_per_robot=tuple(self.cleaned[b].tolist()),
            collisions_per_robot=tuple(self.collisions[b].tolist()), coverage=float(visited[free].mean()),
            reward_per_robot=tuple(totals.sum(axis=0).tolist()),
            reward_components={name: tuple(totals[k].tolist()) for k, name in enumerate(self.component_names)},
            features={**({} if self.battery is None else {"battery": self.battery.stats(b)}),
                      **({} if lidar is None else {"lidar": lidar}),
                      **({} if self.radio is None else {"comm": self.radio.stats(b)}),
                      **({} if self.marks is None else {"marks": self.marks.stats(b)})}).as_dict()


_YAW = np.array([0.0, np.pi / 2, np.pi, -np.pi / 2])  # TilePhysics' yaw per heading quarter
_SIN_COS = np.stack([np.sin(_YAW), np.cos(_YAW)], axis=1)  # the local observation's heading per quarter
_NO_STAMPS = np.zeros((0, 0, 0, 0), np.int32)  # ``kernels.perceive``'s learned_at without a radio: none kept
_COS_Q, _SIN_Q = (np.array([f(float(yaw)) for yaw in _YAW]) for f in (math.cos, math.sin))  # the compass's math.cos/sin


class _Dirt:
    """What ``random_start_poses`` reads of the tile maps: the initial dirt."""

    def __init__(self, dirt: np.ndarray):
        self.initial_dirt = dirt


def estimated_bytes(arena: ArenaSpec, n_robots: int, n_arenas: int, patch_radius: int = 2,
                    marks: bool = False, comm: bool = False, battery: bool = False, lidar_beams: int = 0) -> int:
    """The memory ``BatchEnv`` holds for ``n_arenas`` arenas, state and one step's observations (bytes);
    ``marks``: with the marks' floors (strength, writer, named tile, each twice, and ever-marked); ``comm``:
    with the radio (``learned_at`` and a merge's three int64 keys per robot and tile); ``battery``: with its
    per-robot state; ``lidar_beams``: with a LiDAR of that many beams (its scans and observation, mapped tiles)."""
    cols, rows = arena.cols, arena.rows
    r = patch_radius
    per_robot = (cols + 2 * r) * (rows + 2 * r) * 2 + cols * rows * (4 + 1 + 8 + (4 + 3 * 8 if comm else 0)) + 400 \
        + (200 if battery else 0) + lidar_beams * 73 + (cols * rows if lidar_beams else 0)
    per_arena = (cols + 2) * (rows + 2) + cols * rows * (3 + (2 * (4 + 4 + 8) + 1 if marks else 0)) + 624 * 4 + 200
    return int(n_arenas * (per_arena + n_robots * per_robot))
