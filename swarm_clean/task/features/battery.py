"""The robot vacuum's battery: drain with driving, turning and time, charging on the base, the way home.

Every robot has its own battery and its own base: robot i's is the layout's base ``i % len(bases)``
(draw one 'B' per robot for a team, or they queue for a shared one). Each env step a robot's
battery loses ``per_metre`` x the distance its centre moved, ``per_radian`` x the angle it
turned and ``idle_per_second`` x the simulated time the step took, and, while its centre is on
its base tile (``docked``), gains ``charge_per_second`` x that time. Distance and angle are the
net motion over the step: a blocked FORWARD that backs up to its tile costs its time, not its
way there and back. At 0 the robot is ``depleted``: its actions have no effect for the rest of
the episode.

A robot has ``returned`` once it is docked again after leaving its base, with at least
``return_threshold`` of the dirt cleaned (by the team) or its battery below ``low_battery``;
it then stays on its base, charging (its actions have no effect). The episode ends
(termination) when every robot has returned or is depleted; cleaning the last dirt alone does
not end it.

Default drain, from a boustrophedon sweep of the free 10 x 10 reference room (100 tiles, start in
a corner: 117 steps, 19.74 m driven, 28.5 rad turned, 187.2 s simulated): half the energy of a
sweep goes to driving, a fifth to turning, the rest to time, and one charge covers 1.5 sweeps:
0.017 / m x 19.74 m + 0.0047 / rad x 28.5 rad + 0.00107 / s x 187.2 s = 0.67 of a charge. A full
charge on the base takes 60 s (``charge_per_second = 1/60``), about 40 steps spent turning there.

Rewards (weights in ``RewardConfig``, see ``RewardConfig.vacuum``): ``return_bonus``,
``base_nudge``, ``linger`` and ``depletion``; distances to the base are shortest paths in
tiles over the true floor.

The rules are written once, in ``Batteries``: arrays with a leading arena axis. The feature
``Battery`` runs one arena's batteries (B = 1); the batch of tile arenas
(``swarm_clean.task.batch.BatchEnv``) runs B with the same code. Distances are ``math.hypot``'s
element by element (numpy's ``hypot`` differs from it in the last bit now and then), so a single
env's figures stay as they were on either backend.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np
from dm_env import specs

from swarm_clean.core.plain import check_number, from_mapping, to_dict
from swarm_clean.maps.arena import ArenaLayout
from swarm_clean.maps.floorplan import path_lengths
from swarm_clean.task.entries import ObservationEntry
from swarm_clean.task.feature import Feature, FeatureSetup


@dataclass(frozen=True)
class BatteryConfig:
    """Battery capacity, drain and charge rates (capacity units), and the thresholds of the way home.

    Args:
      capacity: a full charge; observations and stats report the level as a fraction of it.
      per_metre, per_radian, idle_per_second: drain per metre driven, radian turned, second passed.
      charge_per_second: gain per second docked on the robot's base.
      return_threshold: share of the dirt cleaned after which docking counts as returned.
      low_battery: battery fraction below which docking counts as returned (and home is due).
      critical_battery: battery fraction at or below which the nudge home is ``base_nudge_low_battery``.
      nudge_clean: share of the dirt cleaned from which the nudge home applies.
    """

    capacity: float = 1.0
    per_metre: float = 0.017
    per_radian: float = 0.0047
    idle_per_second: float = 0.00107
    charge_per_second: float = 1.0 / 60.0
    return_threshold: float = 0.8
    low_battery: float = 0.2
    critical_battery: float = 0.1
    nudge_clean: float = 0.99

    def __post_init__(self):
        fractions = ("return_threshold", "low_battery", "critical_battery", "nudge_clean")
        for f in dataclasses.fields(self):
            check_number("BatteryConfig", f.name, getattr(self, f.name), minimum=0,
                         exclusive_minimum=f.name == "capacity", maximum=1 if f.name in fractions else None)

    @classmethod
    def from_dict(cls, values: Mapping[str, Any]) -> "BatteryConfig":
        """Builds a config from a mapping (e.g. YAML); an unknown key is a ValueError naming it."""
        return from_mapping(cls, values, "battery")

    def to_dict(self) -> dict[str, Any]:
        """The config as plain data."""
        return to_dict(self)


def start_poses(layout: ArenaLayout, n_robots: int) -> list[tuple[int, int, float]]:
    """(ix, iy, heading_deg) per robot: on its base facing into the room, or (base taken) the nearest free tile."""
    walkable = ~layout.obstacle_mask()
    taken, poses = set(), []
    for i in range(n_robots):
        base = layout.bases[i % len(layout.bases)]
        tile = base
        if tile in taken:
            distance = path_lengths(walkable, [base])
            options = [(int(distance[t]), t) for t in zip(*np.nonzero(distance >= 0)) if t not in taken]
            if not options:
                raise ValueError(f"n_robots={n_robots}: no free tile left near base {base}")
            tile = tuple(int(v) for v in min(options)[1])
        taken.add(tile)
        poses.append((tile[0], tile[1], float(layout.base_heading(base))))
    return poses


class Battery(Feature):
    """Every robot's battery, its base, and the vacuum's reward terms and ending: ``Batteries``' rules, B = 1."""

    name = "battery"
    config = BatteryConfig
    # base distances are metres within a room of a few metres: halved, they stay near [0, 1]
    entries = (ObservationEntry("battery"), ObservationEntry("base", scale=0.5), ObservationEntry("docked"))
    components = ("return_bonus", "base_nudge", "linger", "depletion")

    def __init__(self, config: BatteryConfig, n_robots: int, layout: ArenaLayout):
        self.config = config
        self.n_robots = n_robots
        self.layout = layout
        self.batteries = Batteries(config, 1, n_robots, layout)
        self.base_tiles = [tuple(t) for t in self.batteries.base_tiles[0].tolist()]
        self.base_xy = self.batteries.base_xy[0]

    @classmethod
    def build(cls, setting: BatteryConfig, setup: FeatureSetup) -> "Battery":
        """The battery ``make_env(battery=...)`` installs."""
        return cls(setting, setup.n_robots, setup.layout)

    def start_poses(self) -> list[tuple[int, int, float]]:
        """Where the robots start unless ``make_env`` is given ``start_poses``: on their bases, facing into the room."""
        return start_poses(self.layout, self.n_robots)

    # --- task feature hooks --------------------------------------------------------------------
    def episode_start(self, task, physics) -> None:
        """Full batteries; every robot's way home measured from where it stands."""
        self.batteries.start(0, task.tiles, np.array(physics.pose_list()), physics.time())

    def halted(self, task) -> np.ndarray:
        """Depleted robots and robots that have returned stand still."""
        return self.batteries.halted()[0]

    def after_motion(self, task, physics) -> None:
        """Drains and charges every battery for this step; notes who docked, returned or ran out."""
        self.batteries.step(task.tiles[None], np.array(physics.pose_list())[None], np.array([physics.time()]),
                            np.array([_cleaned_fraction(task)]))

    def reward(self, task, events) -> dict[str, np.ndarray]:
        """The vacuum's terms this step, each (n_robots,), weighted by the task's RewardConfig."""
        terms = self.batteries.reward(task.reward_config, np.array([_cleaned_fraction(task)]))
        return {name: value[0] for name, value in terms.items()}

    def terminates(self, task) -> bool:
        """True once every robot has returned or is depleted; False otherwise (cleaning alone ends nothing)."""
        return bool(self.batteries.finished()[0])

    def observation_spec(self, task) -> dict[str, Any]:
        """battery (1,) fraction, base (3,) offset in the robot's frame (m) and distance (m), docked (1,)."""
        w, h = self.layout.size
        reach = math.hypot(w, h)
        return {
            "battery": specs.BoundedArray((1,), np.float64, 0.0, 1.0, name="battery"),
            "base": specs.BoundedArray((3,), np.float64, [-reach, -reach, 0.0], [reach, reach, reach], name="base"),
            "docked": specs.BoundedArray((1,), np.float64, 0.0, 1.0, name="docked"),
        }

    def observe(self, task, physics, robot: int) -> dict[str, np.ndarray]:
        """Robot ``robot``'s battery fraction, its base relative to it, and whether it is docked."""
        x, y, yaw = physics.pose_list()[robot]
        seen = self.batteries.observe(np.array([[[x, y]]]), np.array([[math.cos(yaw)]]),
                                      np.array([[math.sin(yaw)]]), robots=[robot])
        return {key: value[0, 0] for key, value in seen.items()}

    def stats(self) -> dict:
        """Per robot: battery level (fraction), returned, depleted, docked, energy used (capacity units)."""
        return self.batteries.stats(0)

    # --- queries ------------------------------------------------------------------------------
    level = property(lambda self: self.batteries.level[0], doc="(n,) battery levels (capacity units).")

    def fraction(self) -> np.ndarray:
        """(n,) battery levels as fractions of a full charge."""
        return self.batteries.fraction()[0]


class Batteries:
    """The batteries of B arenas at once, arrays (B, n) with a leading arena axis: the rules of the module
    docstring, written once. ``Battery`` holds one with B = 1; the batch (``task.batch.BatchEnv``) one with B.

    Every arena is on ``layout`` (its bases; a floor with bases is a map, which a batch never redraws).
    ``start`` begins arena b's episode; ``step`` runs one env step's drain, charge and events from the
    robots' tiles, poses (x, y, yaw) and the simulated time.
    """

    def __init__(self, config: BatteryConfig, n_arenas: int, n_robots: int, layout: ArenaLayout):
        if not layout.bases:
            raise ValueError("battery needs a charging base: draw a 'B' in the map (ArenaSpec.from_map) "
                             "or use swarm_clean.maps.rooms.generate")
        self.config, self.n_arenas, self.n_robots, self.shape = config, n_arenas, n_robots, layout.shape
        B, n = n_arenas, n_robots
        bases = [layout.bases[i % len(layout.bases)] for i in range(n)]
        self.base_tiles = np.broadcast_to(np.array(bases, dtype=np.int64), (B, n, 2))
        self.base_xy = np.broadcast_to(np.array([layout.tile_center(*t) for t in bases]), (B, n, 2))
        walkable = ~layout.obstacle_mask()
        distance_maps = np.array([path_lengths(walkable, [t]) for t in bases])
        distance_maps[distance_maps < 0] = distance_maps.max() + 1  # off the floor: as far as can be
        self._distance_maps = distance_maps  # (n, cols, rows) tile moves to each robot's base
        self.level = np.full((B, n), float(config.capacity))
        self.depleted, self.returned = np.zeros((B, n), bool), np.zeros((B, n), bool)
        self.docked, self.left_base = np.zeros((B, n), bool), np.zeros((B, n), bool)
        self.energy_used = np.zeros((B, n))
        self.poses, self.time, self.distance = np.zeros((B, n, 3)), np.zeros(B), np.zeros((B, n))
        self.newly_returned, self.newly_depleted = np.zeros((B, n), bool), np.zeros((B, n), bool)
        self.closer = np.zeros((B, n))

    def start(self, arena: int, tiles: np.ndarray, poses: np.ndarray, time: float) -> None:
        """Arena ``arena``'s episode begins with its robots on ``tiles`` (n, 2) at ``poses`` (n, 3) at ``time`` s."""
        b = arena
        self.level[b] = float(self.config.capacity)
        self.depleted[b] = self.returned[b] = self.newly_returned[b] = self.newly_depleted[b] = False
        self.energy_used[b] = self.closer[b] = 0.0
        self.docked[b] = (tiles == self.base_tiles[b]).all(axis=1)
        self.left_base[b] = ~self.docked[b]
        self.poses[b], self.time[b] = poses, time
        self.distance[b] = self._base_distance(tiles[None])[0]

    def step(self, tiles: np.ndarray, poses: np.ndarray, now: np.ndarray, cleaned: np.ndarray,
             live: np.ndarray | None = None) -> None:
        """One env step of the ``live`` arenas (default all): robots on ``tiles`` (B, n, 2) at ``poses`` (B, n, 3)
        at ``now`` (B,) s, with ``cleaned`` (B,) of the dirt cleaned by the team."""
        config = self.config
        live = np.ones(self.n_arenas, bool) if live is None else np.asarray(live, bool)
        here = live[:, None]
        elapsed = (now - self.time)[:, None]
        docked = (tiles == self.base_tiles).all(axis=2)
        self.docked = np.where(here, docked, self.docked)
        self.left_base |= ~docked & here
        moved = poses - self.poses
        turned = np.abs(np.remainder(moved[..., 2] + math.pi, 2 * math.pi) - math.pi)
        drain = (config.per_metre * _hypot(moved[..., 0], moved[..., 1]) + config.per_radian * turned
                 + config.idle_per_second * elapsed)
        charge = np.where(docked, config.charge_per_second * elapsed, 0.0)
        running = here & ~self.depleted
        self.energy_used = np.where(running, self.energy_used + drain, self.energy_used)
        level = np.minimum(np.maximum(self.level - drain + charge, 0.0), config.capacity)
        self.level = np.where(running, level, self.level)
        self.poses = np.where(here[..., None], poses, self.poses)
        self.time = np.where(live, now, self.time)
        self.newly_depleted = (self.level <= 0.0) & ~self.depleted & here
        self.depleted |= self.newly_depleted
        done_or_low = (cleaned[:, None] >= config.return_threshold) | (self.fraction() < config.low_battery)
        self.newly_returned = docked & self.left_base & done_or_low & ~self.returned & ~self.depleted & here
        self.returned |= self.newly_returned
        distance = self._base_distance(tiles)
        self.closer = np.where(here, self.distance - distance, self.closer)
        self.distance = np.where(here, distance, self.distance)

    def reward(self, weights, cleaned: np.ndarray) -> dict[str, np.ndarray]:
        """The vacuum's terms of the last step, each (B, n), weighted by ``weights`` (a RewardConfig); ``cleaned``
        (B,) the share of the dirt cleaned."""
        config, fraction, cleaned = self.config, self.fraction(), cleaned[:, None]
        active = ~self.depleted & ~(self.returned & ~self.newly_returned)
        homeward = active & ((cleaned >= config.nudge_clean) | (fraction <= config.low_battery))
        nudge = np.where(fraction <= config.critical_battery, weights.base_nudge_low_battery, weights.base_nudge)
        due = (cleaned > config.return_threshold) | (fraction < config.low_battery)
        return {
            "return_bonus": np.where(self.newly_returned, weights.return_bonus * cleaned, 0.0),
            "base_nudge": np.where(homeward, nudge * self.closer, 0.0),
            "linger": np.where(active & due & ~self.docked, weights.linger, 0.0),
            "depletion": np.where(self.newly_depleted, weights.depletion, 0.0),
        }

    def halted(self) -> np.ndarray:
        """(B, n) the robots that stand still: depleted or returned."""
        return self.depleted | self.returned

    def finished(self) -> np.ndarray:
        """(B,) every robot has returned or is depleted: the episode ends."""
        return (self.returned | self.depleted).all(axis=1)

    def fraction(self) -> np.ndarray:
        """(B, n) battery levels as fractions of a full charge."""
        return self.level / self.config.capacity

    def observe(self, xy: np.ndarray, cos_yaw: np.ndarray, sin_yaw: np.ndarray, arenas=slice(None),
                robots=slice(None)) -> dict[str, np.ndarray]:
        """``battery`` (1,), ``base`` (3,) and ``docked`` (1,) of ``robots`` (default all) in ``arenas`` (default all),
        each (len(arenas), len(robots), k), for robots at ``xy`` (..., 2) heading with ``cos_yaw``/``sin_yaw``."""
        dx = self.base_xy[arenas][:, robots, 0] - xy[..., 0]
        dy = self.base_xy[arenas][:, robots, 1] - xy[..., 1]
        c, s = cos_yaw, sin_yaw
        return {"battery": (self.level[arenas][:, robots] / self.config.capacity)[..., None],
                "base": np.stack([c * dx + s * dy, -s * dx + c * dy, _hypot(dx, dy)], axis=-1),
                "docked": self.docked[arenas][:, robots].astype(np.float64)[..., None]}

    def stats(self, arena: int = 0) -> dict:
        """Arena ``arena``'s ``Battery.stats()``."""
        return {"level": self.fraction()[arena].tolist(), "returned": self.returned[arena].tolist(),
                "depleted": self.depleted[arena].tolist(), "docked": self.docked[arena].tolist(),
                "energy_used": self.energy_used[arena].tolist()}

    def _base_distance(self, tiles: np.ndarray) -> np.ndarray:
        """(B, n) tile moves from ``tiles`` (B, n, 2) (clipped onto the grid) to each robot's base."""
        cols, rows = self.shape
        x, y = np.clip(tiles[..., 0], 0, cols - 1), np.clip(tiles[..., 1], 0, rows - 1)
        return self._distance_maps[np.arange(self.n_robots), x, y].astype(float)


_python_hypot = np.frompyfunc(math.hypot, 2, 1)


def _hypot(dx: np.ndarray, dy: np.ndarray) -> np.ndarray:
    """``math.hypot`` element by element (numpy's ``hypot`` can differ from it in the last bit); along an axis
    (a tile step, standing still) it is the other's size, exactly, so only the rest take a Python call."""
    out = np.abs(dx + dy)
    slanted = (dx != 0) & (dy != 0)
    if slanted.any():
        out[slanted] = _python_hypot(dx[slanted], dy[slanted]).astype(np.float64)
    return out


def _cleaned_fraction(task) -> float:
    maps = task.maps
    return 1.0 - maps.dirty_remaining / maps.dirty_initial if maps.dirty_initial else 1.0
