"""Classic controllers to compare learners against: random, Braitenberg, grassfire, boustrophedon.

Their versions that go home on a battery are in ``swarm_clean.policies.homing``; the search they
plan with in ``swarm_clean.policies.planning``.

Grassfire and boustrophedon plan on what the robot itself knows: its tile, its heading and its
private map (``observation["private_map"]``, filled by its own perception and, when a radio is on,
by what it heard). Unknown tiles are assumed passable until seen.
"""

from __future__ import annotations

import math

import numpy as np

from swarm_clean.core import epuck
from swarm_clean.policies.base import EnvSpec
from swarm_clean.policies.planning import DIRECTIONS, heading_index, manhattan, plan_first_action, plan_goal
from swarm_clean.sim.motion import FORWARD, TURN_LEFT
from swarm_clean.task.tilemaps import TileState

class _MapFollower:
    """Shared bookkeeping of the map planners: pose from the observation, and blocked moves.

    A FORWARD that left the robot on its tile hit something the map does not show (another robot,
    usually); the tile ahead is treated as blocked for ``blocked_steps`` steps so the robot replans.
    """

    action_mode = "discrete"
    observation = "local"

    def __init__(self, blocked_steps: int = 3):
        self.blocked_steps = blocked_steps

    def reset(self, robot_id: int, env_spec: EnvSpec) -> None:
        """Forgets the previous episode."""
        if env_spec.observation != "local":
            raise ValueError(f"{type(self).__name__} needs observation='local' (it plans on the private map), "
                             f"got {env_spec.observation!r}")
        self.robot_id = robot_id
        self.env_spec = env_spec
        self._step = 0
        self._blocked_until: dict[tuple[int, int], int] = {}
        self._last = None  # (tile, direction, action) of the previous step

    def _passable(self, observation: dict) -> tuple[np.ndarray, tuple[int, int], int]:
        """(passable mask, tile, heading index) for this step, noting a blocked FORWARD."""
        tile = (int(observation["tile"][0]), int(observation["tile"][1]))
        direction = heading_index(observation["heading"])
        self._step += 1
        if self._last is not None:
            last_tile, last_direction, last_action = self._last
            if last_action == FORWARD and last_tile == tile:
                dx, dy = DIRECTIONS[last_direction]
                self._blocked_until[(tile[0] + dx, tile[1] + dy)] = self._step + self.blocked_steps
        passable = observation["private_map"] != int(TileState.OBSTACLE)
        for blocked, until in list(self._blocked_until.items()):
            if until <= self._step:
                del self._blocked_until[blocked]
            elif 0 <= blocked[0] < passable.shape[0] and 0 <= blocked[1] < passable.shape[1]:
                passable[blocked] = False
        return passable, tile, direction

    def _remember(self, tile: tuple[int, int], direction: int, action: int) -> int:
        self._last = (tile, direction, action)
        return action


class GrassfirePolicy(_MapFollower):
    """The communication paper's planner: BFS to the nearest tile believed dirty, else unknown.

    Uses only the robot's private map, so tiles cleaned by others are avoided only once the robot
    has seen them or heard of them. With nothing left to seek it turns in place. ``target()`` is
    the tile it is heading for (what "target" marks write).

    With marks on the floor (``make_env(marks=...)``, read from ``observation["marks"]`` on the
    perceived tiles and remembered while the mark would last) the choice of target changes:

    - "target": a tile another robot's mark names is left to that robot. Tie rule: when robot i
      is already heading for a tile that robot j's mark names, the lower id keeps it (i keeps it
      if i < j, else it yields). When every candidate is claimed, the claims are ignored.
    - "visited": among unknown tiles it prefers those with no other robot's mark on or next to
      them (that robot has likely cleaned around it), if such a tile is at most ``detour`` tiles
      (Manhattan) farther than the nearest unknown tile; known-dirty tiles are chosen as without marks.
    - "dirt_seen": a tile another robot's mark names as dirty counts as believed dirty while its
      own map shows it unknown.
    """

    def __init__(self, blocked_steps: int = 3, use_marks: bool = True, detour: int = 2):
        super().__init__(blocked_steps)
        self.use_marks = use_marks
        self.detour = detour

    def reset(self, robot_id: int, env_spec: EnvSpec) -> None:
        """Forgets the previous episode, its goal and the marks it read."""
        super().reset(robot_id, env_spec)
        config = env_spec.marks if self.use_marks else None
        self.mark_kind = None if config is None else config.kind
        self._mark_decay = 0.0 if config is None else float(config.decay)
        self._goal: tuple[int, int] | None = None
        self._claims: dict[tuple[int, int], tuple[int, float]] = {}  # tile -> (writer, expiry step)
        self._tips: dict[tuple[int, int], float] = {}  # tile named dirty by a mark -> expiry step
        self._trail: dict[tuple[int, int], float] = {}  # tile with another robot's "visited" mark -> expiry

    def act(self, observation: dict) -> int:
        """The first action of a shortest path to the nearest believed-dirty (else unknown) tile."""
        passable, tile, direction = self._passable(observation)
        action = self._explore(observation, passable, tile, direction)
        return self._remember(tile, direction, TURN_LEFT if action is None else action)

    def _explore(self, observation: dict, passable: np.ndarray, tile, direction: int) -> int | None:
        """Towards the nearest believed-dirty tile, else unsensed floor (``choose``); None when there is none."""
        self._read_marks(observation, tile)
        plan = self.choose(passable, tile, direction, observation["private_map"])
        self._goal = None if plan is None else plan[1]
        return None if plan is None else plan[0]

    def target(self) -> tuple[int, int] | None:
        """The tile the robot is heading for (None: nothing left to seek)."""
        return self._goal

    def choose(self, passable: np.ndarray, tile: tuple[int, int], direction: int,
               knowledge: np.ndarray) -> tuple[int, tuple[int, int]] | None:
        """(first action, goal) towards the nearest believed-dirty, else unsensed, tile, marks considered.

        Unsensed: UNKNOWN, or FREE (seen by a LiDAR, its dirt not sensed).
        """
        unknown = (knowledge == int(TileState.UNKNOWN)) | (knowledge == int(TileState.FREE))
        dirty = knowledge == int(TileState.DIRTY)
        if self._tips:
            dirty = dirty | (self._mask(self._tips, knowledge.shape) & unknown)
        for stage, is_unknown in ((dirty, False), (unknown, True)):
            if not stage.any():
                continue
            for candidates in self._preferences(stage):
                plan = plan_goal(passable, tile, direction, candidates)
                if plan is None:
                    continue
                if self.mark_kind == "visited" and is_unknown and self._trail:
                    away = plan_goal(passable, tile, direction, candidates & ~self._near_trail(stage.shape))
                    if away is not None and manhattan(tile, away[1]) <= manhattan(tile, plan[1]) + self.detour:
                        return away
                return plan
        return None

    # --- marks ----------------------------------------------------------------------------------
    def _read_marks(self, observation: dict, tile: tuple[int, int]) -> None:
        """Remembers what the marks on the perceived tiles say, until they would have faded."""
        step = self._step
        for memory in (self._claims, self._tips, self._trail):
            for key in [k for k, v in memory.items() if (v[1] if isinstance(v, tuple) else v) <= step]:
                del memory[key]
        if self.mark_kind is None or "marks" not in observation:
            return
        strength = observation["marks"]
        r = strength.shape[0] // 2
        writers = observation["mark_writers"]
        for dx, dy in np.argwhere((strength > 0) & (writers != self.robot_id)):
            lasts = math.inf if self._mark_decay == 0 else step + strength[dx, dy] / self._mark_decay
            if self.mark_kind == "visited":
                self._trail[(tile[0] + dx - r, tile[1] + dy - r)] = lasts
                continue
            named = (int(observation["mark_tiles"][dx, dy, 0]), int(observation["mark_tiles"][dx, dy, 1]))
            if named[0] < 0:
                continue
            if self.mark_kind == "target":
                self._claims[named] = (int(writers[dx, dy]), lasts)
            else:
                self._tips[named] = lasts

    def _preferences(self, stage: np.ndarray) -> list[np.ndarray]:
        """The candidate masks to try in order: without the tiles others claimed ("target"), then all."""
        masks = []
        if self.mark_kind == "target" and self._claims:
            claimed = np.zeros_like(stage)
            for named, (writer, _) in self._claims.items():
                if named == self._goal and self.robot_id < writer:  # the tie rule: the lower id keeps it
                    continue
                claimed[named] = True
            masks.append(stage & ~claimed)
        masks.append(stage)
        return [m for m in masks if m.any()]

    def _near_trail(self, shape: tuple[int, int]) -> np.ndarray:
        """Bool [ix, iy]: tiles holding another robot's "visited" mark it read, and their 4 neighbours."""
        marked = self._mask(self._trail, shape)
        near = marked.copy()
        near[1:, :] |= marked[:-1, :]
        near[:-1, :] |= marked[1:, :]
        near[:, 1:] |= marked[:, :-1]
        near[:, :-1] |= marked[:, 1:]
        return near

    @staticmethod
    def _mask(memory: dict, shape: tuple[int, int]) -> np.ndarray:
        mask = np.zeros(shape, dtype=bool)
        for (x, y) in memory:
            if 0 <= x < shape[0] and 0 <= y < shape[1]:
                mask[x, y] = True
        return mask


class BoustrophedonPolicy(_MapFollower):
    """A lawn-mower sweep: lanes along +x/-x, one after the other, ignoring where the dirt is.

    In a team of n, robot i first sweeps its own band of rows (the i-th of n), then the rest of the
    floor. Obstacles it knows of are skipped or driven around (BFS on the private map); a lane tile
    it cannot reach is dropped.
    """

    def reset(self, robot_id: int, env_spec: EnvSpec) -> None:
        """Forgets the previous episode; the sweep order is fixed at the first step."""
        super().reset(robot_id, env_spec)
        self._order: list[tuple[int, int]] = []
        self._next = 0
        self._visited: set[tuple[int, int]] = set()

    def act(self, observation: dict) -> int:
        """The first action towards the next lane tile the robot has not stood on yet."""
        passable, tile, direction = self._passable(observation)
        action = self._explore(observation, passable, tile, direction)
        return self._remember(tile, direction, TURN_LEFT if action is None else action)

    def _explore(self, observation: dict, passable: np.ndarray, tile, direction: int) -> int | None:
        """Towards the next lane tile not yet stood on; None when the sweep is over."""
        if not self._order:
            self._order = self.sweep_order(tile)
        self._visited.add(tile)
        knowledge = observation["private_map"]
        while self._next < len(self._order):
            goal = self._order[self._next]
            if goal in self._visited or knowledge[goal] == int(TileState.OBSTACLE):
                self._next += 1
                continue
            targets = np.zeros_like(passable)
            targets[goal] = True
            action = plan_first_action(passable, tile, direction, targets)
            if action is None:  # perhaps only a passing robot is in the way: try the map alone
                known_passable = knowledge != int(TileState.OBSTACLE)
                action = plan_first_action(known_passable, tile, direction, targets)
            if action is not None:
                return action
            self._next += 1  # walled in by obstacles: skip it
        return None

    def sweep_order(self, start: tuple[int, int]) -> list[tuple[int, int]]:
        """Every tile in sweep order: this robot's band of rows first, from the end nearer ``start``."""
        cols, rows = self.env_spec.layout.shape
        n = self.env_spec.n_robots
        low, high = self.robot_id * rows // n, (self.robot_id + 1) * rows // n
        band = list(range(low, max(high, low + 1)))
        if abs(start[1] - band[-1]) < abs(start[1] - band[0]):
            band.reverse()
        rest = [iy for iy in range(high, rows)] + [iy for iy in reversed(range(0, low))]
        eastward = start[0] < cols / 2
        order = []
        for iy in band + rest:
            xs = range(cols) if eastward else reversed(range(cols))
            order.extend((ix, iy) for ix in xs)
            eastward = not eastward
        return order


class RandomPolicy:
    """Uniformly random discrete actions, seeded by the episode seed and the robot id."""

    action_mode = "discrete"

    def reset(self, robot_id: int, env_spec: EnvSpec) -> None:
        """Reseeds the generator (fresh entropy when the episode has no seed)."""
        seed = None if env_spec.seed is None else [int(env_spec.seed) % 2**32, robot_id]
        self._random = np.random.RandomState(seed)

    def act(self, observation: dict) -> int:
        """FORWARD, TURN_LEFT or TURN_RIGHT with equal probability."""
        return int(self._random.randint(3))


class BraitenbergPolicy:
    """IR obstacle avoidance on the wheels: drive ahead, veer away from the side that sees more.

    Each sensor's activation rises from 0 far away to 1 at about 2 cm. A head-on obstacle (both
    front sensors alike) makes the robot spin left until the way is clear.
    """

    action_mode = "wheels"
    observation = "local"

    # ps0..ps7 weights of each sensor on the turn (+ = turn left); ps3/ps4 look back.
    TURN_WEIGHTS = np.array([1.0, 0.8, 0.4, 0.0, 0.0, -0.4, -0.8, -1.0])
    FAR_RAW, NEAR_RAW = 90.0, 400.0

    def __init__(self, cruise: float = 0.8, turn_gain: float = 1.5):
        self.cruise = cruise * epuck.MAX_WHEEL_SPEED
        self.turn_gain = turn_gain * epuck.MAX_WHEEL_SPEED

    def reset(self, robot_id: int, env_spec: EnvSpec) -> None:
        """Stateless between steps; nothing to reset."""

    def act(self, observation: dict) -> np.ndarray:
        """[left, right] wheel speeds in rad/s."""
        activation = np.clip((np.asarray(observation["proximity"]) - self.FAR_RAW)
                             / (self.NEAR_RAW - self.FAR_RAW), 0.0, 1.0)
        front = max(activation[0], activation[7], 0.7 * max(activation[1], activation[6]))
        turn = float(self.TURN_WEIGHTS @ activation)
        if front > 0.3 and abs(turn) < 0.2:
            turn = 1.0
        forward = self.cruise * (1.0 - front)
        left, right = forward - self.turn_gain * turn, forward + self.turn_gain * turn
        return np.clip([left, right], -epuck.MAX_WHEEL_SPEED, epuck.MAX_WHEEL_SPEED)


