"""CleaningTask: the tile-cleaning task on e-pucks, in dm_control's Task lifecycle.

Ground truth (which tiles are dirty) lives here; each robot also keeps a private map of what it
perceived itself (its own tile and the 4 adjacent ones, like ground sensors) or heard by radio.
"""

from __future__ import annotations

import collections
import enum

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
_NEIGHBOURS = np.array([[0, 0], [1, 0], [-1, 0], [0, 1], [0, -1]])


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
        self.reward_totals = {name: np.zeros(n) for name in COMPONENTS}
        self.last_components = {name: np.zeros(n) for name in COMPONENTS}
        self._reward = np.zeros(n)
        self._step_index = 0
        physics.forward()
        self.tiles = physics.robot_tiles()
        self._cleaned_now, self._new_now = np.zeros(n), np.zeros(n)
        self._last_entered = [None] * n
        self._enter_tiles(self.tiles)  # a start tile counts as visited (and cleaned), with no reward
        self._perceive()
        if self.channel is not None:
            self.channel.reset()

    def before_step(self, action, physics: CleaningPhysics) -> None:
        """Validates the actions and starts this step's motion."""
        self._step_start_tiles = self.tiles.copy()
        self._touched = [np.zeros(self.n_robots, bool) for _ in range(3)]
        self._near = np.zeros(self.n_robots, bool)
        self._cleaned_now = np.zeros(self.n_robots)
        self._new_now = np.zeros(self.n_robots)
        if self.action_mode == "discrete":
            actions = np.asarray(action)
            if actions.shape != (self.n_robots,) or not np.isin(actions, (0, 1, 2)).all():
                raise ValueError(f"discrete actions must be {self.n_robots} ints in {{0, 1, 2}} "
                                 f"(FORWARD, TURN_LEFT, TURN_RIGHT), got {action!r}")
            self._controller.start(actions.astype(int), physics.robot_poses(), self.layout.tile_center, self.tiles)
        else:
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
                self._track(physics, physics.robot_poses())
            return
        controller = self._controller
        poses = physics.robot_poses()
        while not controller.done:
            wall, obstacle, robot = physics.robot_contacts()
            self._note_contacts(wall, obstacle, robot)
            physics.set_wheel_speeds(controller.command(poses, wall | obstacle | robot))
            self._advance(physics, nstep)
            poses = physics.robot_poses()
            self._track(physics, poses)
        physics.set_wheel_speeds(np.zeros((self.n_robots, 2)))

    def after_step(self, physics: CleaningPhysics) -> None:
        """Scores the step, updates the private maps and lets the radio (if any) exchange them."""
        self._step_index += 1
        if self.action_mode == "wheels":
            self._note_contacts(*physics.robot_contacts())
        self._perceive()
        if self.channel is not None:
            self.channel.exchange(self._step_index, self.tiles, self.knowledge, self.learned_at)
        stayed = np.all(self.tiles == self._step_start_tiles, axis=1)
        self.same_tile_steps = np.where(stayed, self.same_tile_steps + 1, 0)
        wall, obstacle, robot = self._touched
        self.collisions += (obstacle | robot | wall).astype(np.int64)
        cfg = self.reward_config
        shared = np.array([np.sum(np.all(self.tiles == t, axis=1)) > 1 for t in self.tiles])
        components = {
            "step": np.full(self.n_robots, cfg.step),
            "out_of_bounds": cfg.out_of_bounds * wall,
            "collision": cfg.collision * ((obstacle | robot) & ~wall),
            "cleaned": cfg.cleaned * self._cleaned_now,
            "new_tile": cfg.new_tile * self._new_now,
            "stuck": cfg.stuck * (self.same_tile_steps >= cfg.stuck_steps),
            "shared_tile": cfg.shared_tile * shared,
            "proximity": cfg.proximity * self._near,
        }
        self._reward = np.zeros(self.n_robots)
        for name, value in components.items():
            value = np.asarray(value, dtype=float)
            self.last_components[name] = value
            self.reward_totals[name] += value
            self._reward += value

    def get_observation(self, physics: CleaningPhysics) -> list:
        """One OrderedDict per robot (see ``observation_spec``)."""
        if self.observation_mode == "paper":
            scale = np.maximum(np.array(self.layout.shape) - 1, 1)
            return [collections.OrderedDict(grid_position=(self.tiles[i] / scale).astype(np.float32))
                    for i in range(self.n_robots)]
        poses = physics.robot_poses()
        proximity = epuck.ir_raw(physics.proximity_distances(), self.random)
        observations = []
        for i in range(self.n_robots):
            obs = collections.OrderedDict()
            obs["tile"] = self.tiles[i].astype(np.int32)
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
    def private_map(self, i: int) -> np.ndarray:
        """Robot ``i``'s knowledge, an int8 array indexed [ix, iy] of TileState values."""
        return self.knowledge[i].copy()

    def local_map(self, i: int) -> np.ndarray:
        """Robot ``i``'s private map in a (2r+1)^2 window around it, [dx, dy]; off-grid is OBSTACLE."""
        r = self.patch_radius
        padded = np.pad(self.knowledge[i], r, constant_values=int(TileState.OBSTACLE))
        ix, iy = self.tiles[i]
        return padded[ix:ix + 2 * r + 1, iy:iy + 2 * r + 1].copy()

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

    def _track(self, physics: CleaningPhysics, poses: np.ndarray) -> None:
        tiles = self.layout.tile_of(poses[:, :2])
        if (tiles != self.tiles).any():
            self.tiles = tiles
            self._enter_tiles(tiles)
        if self.reward_config.proximity:
            d = physics.proximity_distances()
            self._near |= ((d >= 0) & (d < self._proximity_distance)).any(axis=1)

    def _enter_tiles(self, tiles: np.ndarray) -> None:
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

    def _note_contacts(self, wall, obstacle, robot) -> None:
        self._touched[0] |= wall
        self._touched[1] |= obstacle
        self._touched[2] |= robot

    def _perceive(self) -> None:
        cols, rows = self.layout.shape
        truth = self.tile_states()
        for i in range(self.n_robots):
            seen = self.tiles[i] + _NEIGHBOURS
            seen = seen[(seen[:, 0] >= 0) & (seen[:, 0] < cols) & (seen[:, 1] >= 0) & (seen[:, 1] < rows)]
            self.knowledge[i, seen[:, 0], seen[:, 1]] = truth[seen[:, 0], seen[:, 1]]
            self.learned_at[i, seen[:, 0], seen[:, 1]] = self._step_index
