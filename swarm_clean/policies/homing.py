"""Going home on a battery: the map planners with a return to their charging base (``+return``).

With a battery (``observation["battery"]``, ``["base"]``), ``GrassfireReturnPolicy`` and
``BoustrophedonReturnPolicy`` go back to their base when their work is done or their battery
falls to a margin computed from the way home, charge there and carry on.
"""

from __future__ import annotations


import numpy as np

from swarm_clean.policies.baselines import BoustrophedonPolicy, GrassfirePolicy
from swarm_clean.policies.planning import DIRECTIONS, manhattan, plan_first_action, plan_path
from swarm_clean.sim.motion import FORWARD, TURN_LEFT, TURN_RIGHT
from swarm_clean.task.tilemaps import TileState

class _ReturnToBase:
    """Mixin for the map planners: heads home by BFS on the private map when done or short of charge.

    The margin is (``safety`` + ``crowding`` per teammate) x (actions on the shortest known way
    home) x (the battery the robot has used per step so far, measured from its own readings) +
    ``reserve``. Docked after a
    low-battery return, it turns in place (charging) until full, then carries on; docked with
    its work done it stays (the battery feature then counts it as returned). After ``patience``
    blocked FORWARDs in a row (robots pressing into each other) it gives way: it turns right, and a
    sweep drops the lane tile it was heading for. Always right, as on a road: two robots meeting
    head on then step to opposite sides and pass (turning by robot id sent every other pair to the
    same side, where they met again until their batteries ran out). Work is done only when the
    map itself shows nothing left to seek: a robot hemmed in by others (every way to its work
    blocked) waits, turning, for ``blocked_steps`` steps, then makes way by going to charge on its
    base, instead of declaring itself done, which left robots that had never left their base
    docked there for good. Two robots head on in a one-tile doorway give way on the spot again
    and again; from the second give-way on one tile, each backs off with probability 1/2 (its own
    generator, seeded by the episode and its id) to the free neighbour tile farthest from the
    other and waits there 2 x ``blocked_steps`` steps, so that one lets the other through.
    """

    safety = 1.5
    crowding = 0.25
    reserve = 0.05
    full = 0.98
    patience = 3

    def __init__(self, blocked_steps: int = 12):
        # Longer than the plain planners' 3 steps: a robot docked for good never moves off its base.
        super().__init__(blocked_steps)

    def reset(self, robot_id, env_spec) -> None:
        """Forgets the previous episode."""
        super().reset(robot_id, env_spec)
        if "battery" not in env_spec.observation_spec:
            raise ValueError(f"{type(self).__name__} needs a battery: make_env(battery=sc.BatteryConfig(), ...) "
                             "on an arena with a base ('B')")
        self._base = None
        self._homing = False
        self._done = False
        self._last_battery = None
        self._used, self._moving_steps = 0.0, 0
        self._stalls = 0
        self._hemmed = 0
        self._give_ways = (None, 0)  # (tile, give-ways in a row on it)
        self._retreat = None  # (tile to back off to, step to wait there until)
        self._rng = np.random.default_rng([robot_id, env_spec.seed or 0, 0xBAC])

    def act(self, observation: dict) -> int:
        """The next action: explore (the planner's), or the first action of the way home."""
        last = self._last
        passable, tile, direction = self._passable(observation)
        stalled = last is not None and last[2] == FORWARD and last[0] == tile
        self._stalls = self._stalls + 1 if stalled else 0
        if self._stalls >= self.patience:
            self._stalls = 0
            self._give_way()
            here, count = self._give_ways
            self._give_ways = (tile, count + 1 if here == tile else 1)
            if self._give_ways[1] >= 2 and self._rng.random() < 0.5:
                self._retreat = self._retreat_tile(passable, tile, direction)
            return self._remember(tile, direction, TURN_RIGHT)
        if self._retreat is not None:
            action = self._retreating(passable, tile, direction)
            if action is not None:
                return self._remember(tile, direction, action)
        battery, docked = float(observation["battery"][0]), bool(observation["docked"][0])
        if self._base is None:
            self._base = self._base_tile(observation)
        self._meter(battery, docked)
        home = np.zeros_like(passable)
        home[self._base] = True
        way = self._way(observation, passable, tile, direction, home)
        if docked:
            if self._done or (self._homing and battery < self.full):
                return self._remember(tile, direction, TURN_LEFT)
            self._homing = False
        elif way is not None and battery < self._safety() * way[1] * self._per_step() + self.reserve:
            self._homing = True
        if not self._homing and not self._done:
            action = self._explore(observation, passable, tile, direction)
            if action is not None:
                self._hemmed = 0
                return self._remember(tile, direction, action)
            if self._explore(observation, observation["private_map"] != int(TileState.OBSTACLE), tile,
                             direction) is None:
                self._done = True
            elif self._hemmed < self.blocked_steps:  # hemmed in by robots for now: wait
                self._hemmed += 1
                return self._remember(tile, direction, TURN_RIGHT)
            else:  # still hemmed in: make way, charging on the base meanwhile
                self._hemmed = 0
                self._homing = True
        return self._remember(tile, direction, TURN_LEFT if way is None else way[0])

    def _retreat_tile(self, passable: np.ndarray, tile, direction: int) -> tuple[tuple[int, int], int] | None:
        """(the free neighbour tile farthest from the robot in the way, the step to wait there until), or None."""
        dx, dy = DIRECTIONS[direction]
        ahead = (tile[0] + dx, tile[1] + dy)
        free = [(tile[0] + ex, tile[1] + ey) for ex, ey in DIRECTIONS]
        free = [t for t in free if 0 <= t[0] < passable.shape[0] and 0 <= t[1] < passable.shape[1] and passable[t]
                and t != ahead]
        if not free:
            return None
        goal = max(free, key=lambda t: manhattan(t, ahead))
        return goal, self._step + 2 * self.blocked_steps

    def _retreating(self, passable: np.ndarray, tile, direction: int) -> int | None:
        """The next action of a back-off (to its tile, then waiting there), None once it is over."""
        goal, until = self._retreat
        if self._step >= until:
            self._retreat = None
            return None
        if tile == goal:
            return TURN_RIGHT
        target = np.zeros_like(passable)
        target[goal] = True
        action = plan_first_action(passable, tile, direction, target)
        if action is None:
            self._retreat = None
        return action

    def _safety(self) -> float:
        """``safety``, plus ``crowding`` per teammate: others on the way home cost waits and detours."""
        return self.safety + self.crowding * (self.env_spec.n_robots - 1)

    def _give_way(self) -> None:
        """Called when the robot gives way to another; planners may drop their current goal."""

    def _way(self, observation, passable, tile, direction, home) -> tuple[int, int] | None:
        if tuple(tile) == self._base:
            return None
        way = plan_path(passable, tile, direction, home)
        if way is None:  # perhaps only a passing robot is in the way: try the map alone
            way = plan_path(observation["private_map"] != int(TileState.OBSTACLE), tile, direction, home)
        return way

    def _base_tile(self, observation) -> tuple[int, int]:
        """The base's tile, from the robot's position and the base's offset in its frame."""
        sin, cos = observation["heading"]
        dx, dy = observation["base"][:2]
        xy = observation["position"] + np.array([cos * dx - sin * dy, sin * dx + cos * dy])
        return tuple(int(v) for v in self.env_spec.layout.tile_of(xy))

    def _meter(self, battery: float, docked: bool) -> None:
        if self._last_battery is not None and not docked and battery < self._last_battery:
            self._used += self._last_battery - battery
            self._moving_steps += 1
        self._last_battery = battery

    def _per_step(self) -> float:
        """Battery used per step away from the base so far (a cautious 0.01 before the first)."""
        return self._used / self._moving_steps if self._moving_steps else 0.01


class GrassfireReturnPolicy(_ReturnToBase, GrassfirePolicy):
    """Grassfire that returns to its base: ``grassfire+return``."""


class BoustrophedonReturnPolicy(_ReturnToBase, BoustrophedonPolicy):
    """Boustrophedon that returns to its base: ``boustrophedon+return``."""

    def _give_way(self) -> None:
        """Drops the lane tile it was heading for (another robot holds it)."""
        self._next += 1
