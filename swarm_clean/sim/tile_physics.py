"""TilePhysics: one arena on tile kinematics, with the accessors the task reads from ``CleaningPhysics``.

``make_env(backend="tiles")`` runs the same ``CleaningTask`` on it: the task's rules (tile maps,
rewards, stats, every feature) are the physics backend's, and only what moves and what the sensors
read comes from here: poses at tile centres and cardinal headings after each primitive
(``tiles.resolve_step``), contacts, IR distances from the table measured in MuJoCo
(``tile_model``), LiDAR by exact ray casting on the grid, and the simulated time each step's
primitives take in the physics.
"""

from __future__ import annotations

import contextlib
import math

import numpy as np

from swarm_clean.maps.arena import ArenaLayout
from swarm_clean.sim import tile_model, tiles

_HALF_PI = math.pi / 2


class TilePhysics:
    """Tile kinematics of one arena with ``n_robots`` e-pucks."""

    tile_backend = True
    legacy_step = True  # set by dm_control's Environment; nothing here depends on it

    def __init__(self, layout: ArenaLayout, n_robots: int, model: tile_model.TileModel | None = None):
        self.model = tile_model.load() if model is None else model
        self.bind(layout, n_robots)
        self.command_log = None
        self._tiles = np.zeros((n_robots, 2), dtype=np.int64)
        self._quarter = np.zeros(n_robots, dtype=np.int64)
        self._time = 0.0
        self._contacts = (np.zeros(n_robots, bool),) * 3

    @classmethod
    def from_layout(cls, layout: ArenaLayout, n_robots: int) -> TilePhysics:
        return cls(layout, n_robots)

    def bind(self, layout: ArenaLayout, n_robots: int) -> None:
        """Keeps the layout and the padded grid (``tiles.padded_grid``)."""
        self.layout, self.n_robots = layout, n_robots
        self.grid = tiles.padded_grid(layout.obstacle_mask(), layout.wall_mask() | _outside_mask(layout))
        self._half = np.array(layout.size) / 2
        self._tile_size = layout.spec.tile_size

    # --- dm_control's Physics, the parts an Environment uses ----------------------------------------
    @contextlib.contextmanager
    def reset_context(self):
        """Like ``Physics.reset_context``: simulated time starts again at 0."""
        self._time = 0.0
        yield self

    def forward(self) -> None:
        """Nothing to recompute: poses are the state."""

    def timestep(self) -> float:
        """The physics' control period, the smallest unit of tile time."""
        return self.model.control_period

    def time(self) -> float:
        """Simulated seconds since the episode began, as the physics' primitives would have taken."""
        return self._time

    def advance(self, nstep: int) -> None:
        """Not available: the tile backend has no physics steps, it resolves whole primitives (``run_primitives``)."""
        raise RuntimeError("the tile backend has no physics steps to advance; render and watch with backend='physics'")

    def free(self) -> None:
        """Nothing to free."""

    # --- robot state -------------------------------------------------------------------------------
    def place_robot(self, i: int, x: float, y: float, yaw: float) -> None:
        """Puts robot ``i`` on the tile under (x, y), facing the cardinal heading nearest ``yaw``."""
        self._tiles[i] = self.layout.tile_of(np.array([x, y]))
        self._quarter[i] = round(yaw / _HALF_PI) % 4

    def pose_list(self) -> list[tuple[float, float, float]]:
        """(x, y, yaw) per robot: the tile's centre and the heading wrapped to (-pi, pi]."""
        ts, (hx, hy) = self._tile_size, self._half
        return [((ix + 0.5) * ts - hx, (iy + 0.5) * ts - hy, _YAW[q])
                for (ix, iy), q in zip(self._tiles.tolist(), self._quarter.tolist())]

    def robot_poses(self) -> np.ndarray:
        return np.array(self.pose_list())

    def robot_pose(self, i: int) -> np.ndarray:
        return np.array(self.pose_list()[i])

    def robot_tiles(self) -> np.ndarray:
        return self._tiles.copy()

    def set_wheel_speeds(self, speeds) -> None:
        """Wheels are not simulated; primitives are resolved whole (``run_primitives``)."""

    # --- the step and the sensors --------------------------------------------------------------------
    def run_primitives(self, actions: np.ndarray, halted: np.ndarray, events, track) -> None:
        """Resolves one primitive per robot; calls ``track(self, poses)`` as the physics' motion would:
        first where every centre went (a blocked mover's centre into the tile it touched a robot in),
        then the step's end poses; marks the contacts (and, for each, the IR proximity) in ``events``."""
        n = self.n_robots
        new_tiles, new_quarter = np.empty((1, n, 2), np.int64), np.empty((1, n), np.int64)
        contact, entered, kind = np.empty((1, n), np.int8), np.empty((1, n, 2), np.int64), np.empty((1, n), np.int8)
        tiles.resolve_step(self.grid[None], self._tiles[None], self._quarter[None],
                           np.asarray(actions, dtype=np.int64)[None], np.asarray(halted, bool)[None],
                           new_tiles, new_quarter, contact, entered, kind)
        crossed = entered[0, :, 0] >= 0
        if crossed.any():
            self._tiles = np.where(crossed[:, None], entered[0], new_tiles[0])
            track(self, self.pose_list())
        self._tiles, self._quarter = new_tiles[0], new_quarter[0]
        track(self, self.pose_list())
        bits = contact[0].tolist()
        for i, bit in enumerate(bits):
            events.wall[i] = events.wall[i] or bool(bit & tiles.CONTACT_WALL)
            events.obstacle[i] = events.obstacle[i] or bool(bit & tiles.CONTACT_OBSTACLE)
            events.robot[i] = events.robot[i] or bool(bit & tiles.CONTACT_ROBOT)
            events.near[i] = events.near[i] or bit != 0  # a touch brings a sensor to the surface
        c = contact[0]
        self._contacts = (c & tiles.CONTACT_WALL > 0, c & tiles.CONTACT_OBSTACLE > 0, c & tiles.CONTACT_ROBOT > 0)
        self._time += int(self.model.periods[kind[0]].max(initial=0)) * self.model.control_period

    def proximity_distances(self) -> np.ndarray:
        """(n, 8) IR distances (m, -1 for nothing in range) from the measured table."""
        codes = tiles.neighbourhood_codes(self.grid[None], self._tiles[None], self._quarter[None])[0]
        return tile_model.ir_distances(self.model, codes)

    def contacts(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(wall, obstacle, robot): which robots touched each kind of thing in the last step."""
        return tuple(c.copy() for c in self._contacts)

    def cast_static_rays(self, origins: np.ndarray, dirs: np.ndarray, max_range: float, height: float):
        """Like ``CleaningPhysics.cast_static_rays``, by exact ray casting on the grid (``height`` is below
        every obstacle's top there too)."""
        n, beams = dirs.shape[:2]
        distances, normals = np.empty((n, beams)), np.empty((n, beams, 2))
        tiles.cast_rays(self.grid, np.ascontiguousarray(origins[:, :2] + self._half), np.ascontiguousarray(dirs),
                        float(max_range), self._tile_size, distances, normals)
        return np.minimum(distances, max_range), normals


_YAW = (0.0, _HALF_PI, math.pi, -_HALF_PI)


def _outside_mask(layout: ArenaLayout) -> np.ndarray:
    mask = np.zeros(layout.shape, dtype=bool)
    for t in layout.outside:
        mask[t] = True
    return mask
