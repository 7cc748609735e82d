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
    """Every robot's battery, its base, and the vacuum's reward terms and ending."""

    name = "battery"
    config = BatteryConfig
    # base distances are metres within a room of a few metres: halved, they stay near [0, 1]
    entries = (ObservationEntry("battery"), ObservationEntry("base", scale=0.5), ObservationEntry("docked"))
    components = ("return_bonus", "base_nudge", "linger", "depletion")

    def __init__(self, config: BatteryConfig, n_robots: int, layout: ArenaLayout):
        if not layout.bases:
            raise ValueError("battery needs a charging base: draw a 'B' in the map (ArenaSpec.from_map) "
                             "or use swarm_clean.maps.rooms.generate")
        self.config = config
        self.n_robots = n_robots
        self.layout = layout
        self.base_tiles = [layout.bases[i % len(layout.bases)] for i in range(n_robots)]
        self.base_xy = np.array([layout.tile_center(*t) for t in self.base_tiles])
        walkable = ~layout.obstacle_mask()
        self._distance_maps = [path_lengths(walkable, [t]) for t in self.base_tiles]
        far = int(max(d.max() for d in self._distance_maps)) + 1
        for d in self._distance_maps:
            d[d < 0] = far  # off the floor (a robot pushed onto an obstacle's tile): as far as can be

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
        n = self.n_robots
        self.level = np.full(n, float(self.config.capacity))
        self.depleted = np.zeros(n, dtype=bool)
        self.returned = np.zeros(n, dtype=bool)
        self.energy_used = np.zeros(n)
        self.docked = self._docked(task.tile_list)
        self.left_base = ~self.docked
        self._poses = physics.pose_list()
        self._time = physics.time()
        self._distance = self._base_distance(task.tile_list)
        self._events = dict(returned=np.zeros(n, bool), depleted=np.zeros(n, bool), closer=np.zeros(n))

    def halted(self, task) -> np.ndarray:
        """Depleted robots and robots that have returned stand still."""
        return self.depleted | self.returned

    def after_motion(self, task, physics) -> None:
        """Drains and charges every battery for this step; notes who docked, returned or ran out."""
        config = self.config
        poses, now = physics.pose_list(), physics.time()
        elapsed = now - self._time
        tiles = task.tile_list
        self.docked = self._docked(tiles)
        self.left_base |= ~self.docked
        for i, ((x0, y0, yaw0), (x1, y1, yaw1)) in enumerate(zip(self._poses, poses)):
            if self.depleted[i]:
                continue
            turned = abs((yaw1 - yaw0 + math.pi) % (2 * math.pi) - math.pi)
            drain = (config.per_metre * math.hypot(x1 - x0, y1 - y0) + config.per_radian * turned
                     + config.idle_per_second * elapsed)
            charge = config.charge_per_second * elapsed if self.docked[i] else 0.0
            self.energy_used[i] += drain
            self.level[i] = min(max(self.level[i] - drain + charge, 0.0), config.capacity)
        self._poses, self._time = poses, now
        newly_depleted = (self.level <= 0.0) & ~self.depleted
        self.depleted |= newly_depleted
        fraction = self.fraction()
        cleaned = _cleaned_fraction(task)
        done_or_low = (cleaned >= config.return_threshold) | (fraction < config.low_battery)
        newly_returned = self.docked & self.left_base & done_or_low & ~self.returned & ~self.depleted
        self.returned |= newly_returned
        distance = self._base_distance(tiles)
        self._events = dict(returned=newly_returned, depleted=newly_depleted, closer=self._distance - distance)
        self._distance = distance

    def reward(self, task, events) -> dict[str, np.ndarray]:
        """The vacuum's terms this step, each (n_robots,), weighted by the task's RewardConfig."""
        weights, config = task.reward_config, self.config
        fraction, cleaned = self.fraction(), _cleaned_fraction(task)
        active = ~self.depleted & ~(self.returned & ~self._events["returned"])
        homeward = active & ((cleaned >= config.nudge_clean) | (fraction <= config.low_battery))
        nudge = np.where(fraction <= config.critical_battery, weights.base_nudge_low_battery, weights.base_nudge)
        due = (cleaned > config.return_threshold) | (fraction < config.low_battery)
        return {
            "return_bonus": np.where(self._events["returned"], weights.return_bonus * cleaned, 0.0),
            "base_nudge": np.where(homeward, nudge * self._events["closer"], 0.0),
            "linger": np.where(active & due & ~self.docked, weights.linger, 0.0),
            "depletion": np.where(self._events["depleted"], weights.depletion, 0.0),
        }

    def terminates(self, task) -> bool:
        """True once every robot has returned or is depleted; False otherwise (cleaning alone ends nothing)."""
        return bool((self.returned | self.depleted).all())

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
        dx, dy = self.base_xy[robot, 0] - x, self.base_xy[robot, 1] - y
        c, s = math.cos(yaw), math.sin(yaw)
        return {
            "battery": np.array([self.level[robot] / self.config.capacity]),
            "base": np.array([c * dx + s * dy, -s * dx + c * dy, math.hypot(dx, dy)]),
            "docked": np.array([float(self.docked[robot])]),
        }

    def stats(self) -> dict:
        """Per robot: battery level (fraction), returned, depleted, docked, energy used (capacity units)."""
        return {"level": self.fraction().tolist(), "returned": self.returned.tolist(),
                "depleted": self.depleted.tolist(), "docked": self.docked.tolist(),
                "energy_used": self.energy_used.tolist()}

    # --- queries ------------------------------------------------------------------------------
    def fraction(self) -> np.ndarray:
        """(n,) battery levels as fractions of a full charge."""
        return self.level / self.config.capacity

    def _docked(self, tiles) -> np.ndarray:
        return np.array([tile == base for tile, base in zip(tiles, self.base_tiles)])

    def _base_distance(self, tiles) -> np.ndarray:
        cols, rows = self.layout.shape
        return np.array([d[min(max(ix, 0), cols - 1), min(max(iy, 0), rows - 1)]
                         for d, (ix, iy) in zip(self._distance_maps, tiles)], dtype=float)


def _cleaned_fraction(task) -> float:
    maps = task.maps
    return 1.0 - maps.dirty_remaining / maps.dirty_initial if maps.dirty_initial else 1.0

