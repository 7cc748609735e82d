"""CleaningTask: the tile-cleaning task on e-pucks, in dm_control's Task lifecycle.

Ground truth (which tiles are dirty) lives here; each robot also keeps a private map of what it
perceived itself (its own tile and the 4 adjacent ones, like ground sensors) or heard by radio.
"""

from __future__ import annotations

import collections
import enum
import math

import numpy as np
from dm_control.rl import control
from dm_env import specs

from swarm_clean import epuck
from swarm_clean.arena import ArenaLayout
from swarm_clean.motion import MotionConfig, PrimitiveController, cardinal
from swarm_clean.physics import CleaningPhysics
from swarm_clean.rewards import COMPONENTS, RewardConfig

ACTION_MODES = ("discrete", "wheels")
OBSERVATIONS = ("local", "paper")
_NEIGHBOURS = ((0, 0), (1, 0), (-1, 0), (0, 1), (0, -1))  # a robot perceives its tile and these


class TileState(enum.IntEnum):
    """What a tile is, in a robot's private map (UNKNOWN: never perceived)."""

    UNKNOWN = 0
    DIRTY = 1
    CLEAN = 2
    OBSTACLE = 3


class CleaningTask(control.Task):
    """N e-pucks clean the dirty tiles of one arena; rewards are individual."""

    def __init__(self, layout: ArenaLayout, n_robots: int, *, action_mode: str = "discrete",
                 observation: str = "local", reward: RewardConfig = RewardConfig(),
                 motion: MotionConfig = MotionConfig(), wheel_period: float = 0.1, patch_radius: int = 2,
                 start_poses=None, channel=None, random: np.random.RandomState | None = None):
        self.layout = layout
        self.n_robots = n_robots
        self.action_mode = action_mode
        self.observation_mode = observation
        self.reward_config = reward
        self.motion = motion
        self.wheel_period = wheel_period
        self.patch_radius = patch_radius
        self.start_poses = start_poses
        self.channel = channel
        self.random = random if random is not None else np.random.RandomState()
        self._controller = PrimitiveController(n_robots, motion)
        self._obstacles = layout.obstacle_mask()
        self._initial_dirt = layout.dirt_mask()
        self._proximity_distance = epuck.ir_distance_for_raw(reward.proximity_threshold)
        self._half_floor = np.array(layout.size) / 2  # layout.tile_of, inlined on the hot path
        self._per_tile = 1.0 / layout.spec.tile_size
        self._step_index = 0
        # on_tick(physics) is called after every ``tick_steps`` physics steps of motion (renderers take
        # frames here). Splitting mj_step calls changes nothing in the rollout, rendered or not.
        self.on_tick = None
        self.tick_steps = 5

    # --- lifecycle --------------------------------------------------------------------------
    def initialize_episode(self, physics: CleaningPhysics) -> None:
        """Places the robots and resets dirt, private maps and counters."""
        n, shape = self.n_robots, self.layout.shape
        for i, (ix, iy, yaw) in enumerate(self._start_poses()):
            x, y = self.layout.tile_center(ix, iy)
            physics.place_robot(i, x, y, yaw)
        physics.set_wheel_speeds(np.zeros((n, 2)))
        self.dirt = self._initial_dirt.copy()
        self.visits = np.zeros((n,) + shape, dtype=np.int32)
        self.knowledge = np.zeros((n,) + shape, dtype=np.int8)
        self.learned_at = np.full((n,) + shape, -1, dtype=np.int32)
        self.cleaned = np.zeros(n, dtype=np.int64)
        self.collisions = np.zeros(n, dtype=np.int64)
        self.same_tile_steps = np.zeros(n, dtype=np.int64)
        self._components = np.zeros((len(COMPONENTS), n))  # episode sums, rows in COMPONENTS order
        self.reward_totals = dict(zip(COMPONENTS, self._components))
        self.last_components = {name: np.zeros(n) for name in COMPONENTS}
        self._reward = np.zeros(n)
        self._step_index = 0
        physics.forward()
        self._tile_list = [tuple(t) for t in physics.robot_tiles().tolist()]
        self._cleaned_now, self._new_now = [0] * n, [0] * n
        self._last_entered = [None] * n
        self._enter_tiles(self._tile_list)  # a start tile counts as visited (and cleaned), with no reward
        self._perceive()
        if self.channel is not None:
            self.channel.reset()

    def before_step(self, action, physics: CleaningPhysics) -> None:
        """Validates the actions and starts this step's motion."""
        n = self.n_robots
        self._step_start_tiles = self._tile_list
        self._touched = [np.zeros(n, bool) for _ in range(3)]
        self._near = np.zeros(n, bool)
        self._cleaned_now = [0] * n
        self._new_now = [0] * n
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
            physics.set_wheel_speeds(speeds)

    def run_motion(self, physics: CleaningPhysics) -> None:
        """Steps the physics through this step's motion, tracking tiles and contacts as it goes."""
        nstep = max(1, int(round(self.motion.control_period / physics.timestep())))
        if self.action_mode == "wheels":
            periods = max(1, int(round(self.wheel_period / self.motion.control_period)))
            for _ in range(periods):
                self._advance(physics, nstep)
                self._track(physics, physics.pose_list())
            return
        controller = self._controller
        poses = physics.pose_list()
        while not controller.done:
            in_contact = physics.robot_contacts(accumulate=self._touched)
            physics.set_wheel_speeds(controller.command(poses, in_contact))
            self._advance(physics, nstep)
            poses = physics.pose_list()
            self._track(physics, poses)
        physics.set_wheel_speeds(np.zeros((self.n_robots, 2)))

    def after_step(self, physics: CleaningPhysics) -> None:
        """Scores the step, updates the private maps and lets the radio (if any) exchange them."""
        self._step_index += 1
        if self.action_mode == "wheels":
            physics.robot_contacts(accumulate=self._touched)
        self._perceive()
        if self.channel is not None:
            self.channel.exchange(self._step_index, self.tiles, self.knowledge, self.learned_at)
        cfg = self.reward_config
        wall, obstacle, robot = (t.tolist() for t in self._touched)
        tiles = self._tile_list
        rows = []  # one row of COMPONENTS per robot, in plain floats
        for i, tile in enumerate(tiles):
            self.same_tile_steps[i] = self.same_tile_steps[i] + 1 if tile == self._step_start_tiles[i] else 0
            self.collisions[i] += wall[i] or obstacle[i] or robot[i]
            rows.append((cfg.step,
                         cfg.out_of_bounds if wall[i] else 0.0,
                         cfg.collision if (obstacle[i] or robot[i]) and not wall[i] else 0.0,
                         cfg.cleaned * self._cleaned_now[i],
                         cfg.new_tile * self._new_now[i],
                         cfg.stuck if self.same_tile_steps[i] >= cfg.stuck_steps else 0.0,
                         cfg.shared_tile if tiles.count(tile) > 1 else 0.0,
                         cfg.proximity if self._near[i] else 0.0))
        values = np.array(rows).T  # (components, robots)
        self._components += values  # reward_totals' arrays are rows of it, so they follow
        self.last_components = dict(zip(COMPONENTS, values))
        self._reward = values.sum(axis=0)

    def get_observation(self, physics: CleaningPhysics) -> list:
        """One OrderedDict per robot (see ``observation_spec``)."""
        if self.observation_mode == "paper":
            scale = np.maximum(np.array(self.layout.shape) - 1, 1)
            return [collections.OrderedDict(grid_position=(np.array(tile) / scale).astype(np.float32))
                    for tile in self._tile_list]
        poses = physics.robot_poses()
        proximity = epuck.ir_raw(physics.proximity_distances(), self.random)
        observations = []
        for i in range(self.n_robots):
            obs = collections.OrderedDict()
            obs["tile"] = np.array(self._tile_list[i], dtype=np.int32)
            obs["position"] = poses[i, :2].copy()
            obs["heading"] = np.array([np.sin(poses[i, 2]), np.cos(poses[i, 2])])
            obs["proximity"] = proximity[i]
            obs["local_map"] = self.local_map(i)
            obs["private_map"] = self.knowledge[i].copy()
            observations.append(obs)
        return observations

    def get_reward(self, physics: CleaningPhysics) -> np.ndarray:
        """(n_robots,) individual rewards of the last step."""
        return self._reward.copy()

    def get_termination(self, physics: CleaningPhysics):
        """0.0 (a terminal discount) once no dirt is left, else None."""
        return 0.0 if not self.dirt.any() else None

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
            side = 2 * self.patch_radius + 1
            w, h = self.layout.size
            one = collections.OrderedDict(
                tile=specs.BoundedArray((2,), np.int32, 0, max(self.layout.shape) - 1, name="tile"),
                position=specs.BoundedArray((2,), np.float64, -max(w, h) / 2, max(w, h) / 2, name="position"),
                heading=specs.BoundedArray((2,), np.float64, -1.0, 1.0, name="heading"),
                proximity=specs.BoundedArray((8,), np.float64, 0.0, epuck.IR_MAX_RAW, name="proximity"),
                local_map=specs.BoundedArray((side, side), np.int8, 0, int(TileState.OBSTACLE), name="local_map"),
                private_map=specs.BoundedArray(self.layout.shape, np.int8, 0, int(TileState.OBSTACLE),
                                               name="private_map"),
            )
        return [one] * self.n_robots

    # --- queries ------------------------------------------------------------------------------
    @property
    def tiles(self) -> np.ndarray:
        """(n, 2) int array: the tile (ix, iy) under each robot's centre."""
        return np.array(self._tile_list)

    def private_map(self, i: int) -> np.ndarray:
        """Robot ``i``'s knowledge, an int8 array indexed [ix, iy] of TileState values."""
        return self.knowledge[i].copy()

    def local_map(self, i: int) -> np.ndarray:
        """Robot ``i``'s private map in a (2r+1)^2 window around it, [dx, dy]; off-grid is OBSTACLE."""
        r = self.patch_radius
        cols, rows = self.layout.shape
        ix, iy = self._tile_list[i]
        patch = np.full((2 * r + 1, 2 * r + 1), int(TileState.OBSTACLE), dtype=np.int8)
        x0, x1, y0, y1 = max(ix - r, 0), min(ix + r + 1, cols), max(iy - r, 0), min(iy + r + 1, rows)
        if x0 < x1 and y0 < y1:
            patch[x0 - ix + r:x1 - ix + r, y0 - iy + r:y1 - iy + r] = self.knowledge[i, x0:x1, y0:y1]
        return patch

    def tile_states(self) -> np.ndarray:
        """Ground truth [ix, iy]: DIRTY, CLEAN (free, no dirt) or OBSTACLE."""
        truth = np.full(self.layout.shape, int(TileState.CLEAN), dtype=np.int8)
        truth[self.dirt] = int(TileState.DIRTY)
        truth[self._obstacles] = int(TileState.OBSTACLE)
        return truth

    def visit_counts(self) -> np.ndarray:
        """How often any robot's centre entered each tile this episode, [ix, iy]."""
        return self.visits.sum(axis=0)

    def stats(self) -> dict:
        """Episode statistics so far (per-robot lists and team figures)."""
        free = ~self._obstacles
        out = {
            "steps": self._step_index,
            "dirty_initial": int(self._initial_dirt.sum()),
            "dirty_remaining": int(self.dirt.sum()),
            "cleaned_per_robot": self.cleaned.tolist(),
            "collisions_per_robot": self.collisions.tolist(),
            "coverage": float((self.visit_counts()[free] > 0).mean()),
            "reward_per_robot": sum(self.reward_totals.values()).tolist(),
            "reward_components": {k: v.tolist() for k, v in self.reward_totals.items()},
        }
        if self.channel is not None:
            out["comm"] = self.channel.stats()
        return out

    # --- internals ---------------------------------------------------------------------------
    def _start_poses(self) -> list[tuple[int, int, float]]:
        if self.start_poses is not None:
            return [(ix, iy, np.radians(h)) for ix, iy, h in self.start_poses]
        free = self.layout.free_tiles()
        clean_free = [t for t in free if not self._initial_dirt[t]]
        pool = clean_free if len(clean_free) >= self.n_robots else free
        picks = self.random.choice(len(pool), size=self.n_robots, replace=False)
        headings = self.random.randint(0, 4, size=self.n_robots) * (np.pi / 2)
        return [(pool[p][0], pool[p][1], float(h)) for p, h in zip(picks, headings)]

    def _advance(self, physics: CleaningPhysics, nstep: int) -> None:
        if self.on_tick is None:
            physics.advance(nstep)
            return
        done = 0
        while done < nstep:
            chunk = min(max(1, int(self.tick_steps)), nstep - done)
            physics.advance(chunk)
            done += chunk
            self.on_tick(physics)

    def _track(self, physics: CleaningPhysics, poses: list) -> None:
        hx, hy, k = self._half_floor[0], self._half_floor[1], self._per_tile
        tiles = [(math.floor((x + hx) * k), math.floor((y + hy) * k)) for x, y, _ in poses]
        if tiles != self._tile_list:
            self._tile_list = tiles
            self._enter_tiles(tiles)
        if self.reward_config.proximity:
            d = physics.proximity_distances()
            self._near |= ((d >= 0) & (d < self._proximity_distance)).any(axis=1)

    def _enter_tiles(self, tiles: list) -> None:
        # Called whenever some robot's tile changed; a robot still on its tile is not counted again.
        cols, rows = self.layout.shape
        for i, (ix, iy) in enumerate(tiles):
            if not (0 <= ix < cols and 0 <= iy < rows) or self._last_entered[i] == (ix, iy):
                continue
            self._last_entered[i] = (ix, iy)
            if self.visits[i, ix, iy] == 0:
                self._new_now[i] += 1
            self.visits[i, ix, iy] += 1
            if self.dirt[ix, iy]:
                self.dirt[ix, iy] = False
                self.cleaned[i] += 1
                self._cleaned_now[i] += 1

    def _perceive(self) -> None:
        cols, rows = self.layout.shape
        for i, (ix, iy) in enumerate(self._tile_list):
            for dx, dy in _NEIGHBOURS:
                x, y = ix + dx, iy + dy
                if 0 <= x < cols and 0 <= y < rows:
                    self.knowledge[i, x, y] = (TileState.OBSTACLE if self._obstacles[x, y] else
                                               TileState.DIRTY if self.dirt[x, y] else TileState.CLEAN)
                    self.learned_at[i, x, y] = self._step_index
