"""A LiDAR ring on every robot, and the occupancy mapping it feeds into the robot's private map.

``beams`` rays, evenly spread over 360 degrees, beam 0 straight ahead and counter-clockwise from
there, cast from the robot's centre once per env step (after the motion, not every physics
step) at ``HEIGHT`` above the floor: below the top of the 0.04 m obstacles, so the ring sees
walls, obstacles and other robots; horizontal rays never meet the floor. Walls and obstacles
(the arena's geom group 0) are found by MuJoCo's ``mj_multiRay``, one call per robot; other
robots by the exact intersection of the ray with their shells' circles (the robot's own wheels
would shadow rays cast from its centre through MuJoCo, and these are the same cylinders). A reading is the
distance from the robot's centre to the first surface, plus Gaussian noise of ``noise`` metres
from the feature's own seeded stream, clipped to [0, range]; nothing within range reads ``range``.

Occupancy mapping (the seed's chapter 3.4.3): along each beam, tiles the robot's private map
holds as UNKNOWN become ``TileState.FREE`` (floor, dirt not yet seen) up to ``margin`` before the
reading; the tile ``margin`` beyond a reading that hit a wall or an obstacle becomes OBSTACLE
unless the robot's own ground sensing has seen it as floor. Hits on robots mark nothing: they
move. Entries are stamped with the env step, like perception. The tile of a hit is found by
stepping ``margin`` from the measured point into the surface, along its normal (MuJoCo reports
it; a real robot estimates it from neighbouring beams): a beam that clips a box's corner then
still marks the box, not the floor beside it.

The rules are written once, in ``LidarRings``: arrays with a leading arena axis, compiled loops
over robots and beams. The feature ``Lidar`` runs one arena's (B = 1) on either backend: walls
and obstacles come from the backend (``physics.cast_static_rays``: ``mj_multiRay`` in MuJoCo, the
exact grid cast on tiles), the other robots' shells, the noise and the mapping from here. The
batch of tile arenas (``swarm_clean.task.batch_lidar``) runs B with the same code; each arena
draws its noise from its own stream, one number per reading within range, robot by robot and
beam by beam, as ``Lidar`` draws from ``random``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

import numba
import numpy as np
from dm_env import specs

from swarm_clean.core import epuck
from swarm_clean.core.plain import check_number, from_mapping, to_dict
from swarm_clean.maps.arena import ArenaLayout
from swarm_clean.task.entries import ObservationEntry
from swarm_clean.task.feature import Feature, FeatureSetup
from swarm_clean.task.tilemaps import TileState

HEIGHT = 0.033  # m, the IR ring's height: under the obstacles' 0.04 m tops


@dataclass(frozen=True)
class LidarConfig:
    """The LiDAR ring: number of beams, range (m), Gaussian noise (m); ``mapping`` feeds the private maps."""

    beams: int = 36
    range: float = 2.0
    noise: float = 0.01
    mapping: bool = True

    def __post_init__(self):
        check_number("LidarConfig", "beams", self.beams, minimum=1, integer=True)
        check_number("LidarConfig", "range", self.range, minimum=0)  # metres
        check_number("LidarConfig", "noise", self.noise, minimum=0)  # metres
        if not self.range > epuck.BODY_RADIUS:
            raise ValueError(f"LidarConfig.range must exceed the robot's radius ({epuck.BODY_RADIUS} m), "
                             f"got {self.range}")
        if not isinstance(self.mapping, (bool, np.bool_)):
            raise ValueError(f"LidarConfig.mapping must be true or false, got {self.mapping!r}")

    @classmethod
    def from_dict(cls, values: Mapping[str, Any]) -> "LidarConfig":
        """Builds a config from a mapping (e.g. YAML); an unknown key is a ValueError naming it."""
        return from_mapping(cls, values, "lidar")

    def to_dict(self) -> dict[str, Any]:
        """The config as plain data."""
        return to_dict(self)


class Lidar(Feature):
    """Every robot's LiDAR readings, and the tiles they map: ``LidarRings``' rules on one arena (B = 1),
    the noise drawn from ``random``."""

    name = "lidar"
    config = LidarConfig
    entries = (ObservationEntry("lidar", scale=0.5),)  # metres within a room of a few metres: halved, near [0, 1]

    def __init__(self, config: LidarConfig, n_robots: int, layout: ArenaLayout,
                 random: np.random.RandomState | None = None):
        self.config = config
        self.n_robots = n_robots
        self.layout = layout
        self.random = random if random is not None else np.random.RandomState()
        self.rings = LidarRings(config, 1, n_robots, layout)
        self._truth_blocked = layout.obstacle_mask()

    @classmethod
    def build(cls, setting: LidarConfig, setup: FeatureSetup) -> "Lidar":
        """The LiDAR ``make_env(lidar=...)`` installs."""
        return cls(setting, setup.n_robots, setup.layout)

    distances = property(lambda self: self.rings.distances[0], doc="(n, beams) the last readings (m).")
    hit_static = property(lambda self: self.rings.hit_static[0], doc="(n, beams) True where a wall/obstacle was hit.")
    normals = property(lambda self: self.rings.normals[0], doc="(n, beams, 2) the surface normals (x, y) there.")
    mapped = property(lambda self: self.rings.mapped[0], doc="(n, cols, rows) True where the LiDAR mapped the tile.")

    # --- task feature hooks --------------------------------------------------------------------
    def episode_start(self, task, physics) -> None:
        """Clears the counters; the robots take their first scan where they stand."""
        self.rings.reset(0)
        self._scan_and_map(task, physics)

    def after_motion(self, task, physics) -> None:
        """One scan per robot after the motion; its readings update the robot's private map."""
        self._scan_and_map(task, physics)

    def reseed(self, seed) -> None:
        """Restarts the readings' noise stream."""
        self.random = lidar_random(seed)

    def observation_spec(self, task) -> dict[str, Any]:
        """lidar (beams,) metres; the private maps' bounds widen to hold FREE."""
        side = 2 * task.maps.patch_radius + 1
        top = int(max(TileState))
        return {
            "lidar": specs.BoundedArray((self.config.beams,), np.float64, 0.0, self.config.range, name="lidar"),
            "local_map": specs.BoundedArray((side, side), np.int8, 0, top, name="local_map"),
            "private_map": specs.BoundedArray(self.layout.shape, np.int8, 0, top, name="private_map"),
        }

    def observe(self, task, physics, robot: int) -> dict[str, np.ndarray]:
        """Robot ``robot``'s last readings, beam 0 ahead, counter-clockwise."""
        return {"lidar": self.rings.distances[0, robot].copy()}

    def stats(self) -> dict:
        """Per robot: tiles the LiDAR mapped, and the share of them whose map entry (blocked or
        not) matches the ground truth now."""
        return self.rings.stats(0, self._knowledge, self._truth_blocked)

    # --- the scan ------------------------------------------------------------------------------
    def scan(self, physics) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Scans from where the robots stand: (n, beams) noisy distances (m) from each robot's centre, (n, beams)
        True where a wall or obstacle was hit, and (n, beams, 2) the surface normals (x, y) there."""
        poses = np.array(physics.pose_list())
        self._poses, self._dirs = poses[None, :, :2], self.rings.directions(poses[:, 2])[None]
        static, normals = physics.cast_static_rays(poses, self._dirs[0], float(self.config.range), HEIGHT)
        self.rings.read(_ONE, self._poses, self._dirs, static[None], normals[None], self._draw)
        return self.distances.copy(), self.hit_static.copy(), self.normals.copy()

    def _draw(self, counts: np.ndarray) -> np.ndarray:
        return self.random.standard_normal(int(counts[0]))[None]

    def _scan_and_map(self, task, physics) -> None:
        self.scan(physics)
        self._knowledge = task.maps.knowledge
        if self.config.mapping:
            maps = task.maps
            self.rings.map(_ONE, self._poses, self._dirs, maps.knowledge[None], 0, maps.learned_at[None],
                           np.array([task.step_index], np.int64))


_ONE = np.zeros(1, np.int64)  # the single arena's index


def lidar_random(seed) -> np.random.RandomState:
    """The LiDAR's noise stream from ``seed`` (an int, a list of ints, or None for fresh entropy)."""
    return np.random.RandomState(np.random.MT19937(np.random.SeedSequence(seed)))


class LidarRings:
    """The LiDAR of B arenas at once, arrays with a leading arena axis: the readings and the mapping rule of
    the module docstring, written once. ``Lidar`` holds one with B = 1; the batch (``task.batch_lidar``)
    one with B.

    ``distances`` (B, n, beams) m, ``hit_static`` (B, n, beams) True where a wall or obstacle was hit,
    ``normals`` (B, n, beams, 2) the surface normals there, ``mapped`` (B, n, cols, rows) the tiles the
    LiDAR mapped this episode. The walls and obstacles are the caller's (``read`` takes them cast), and
    so are the random numbers (``read`` asks ``draw`` for each arena's).
    """

    def __init__(self, config: LidarConfig, n_arenas: int, n_robots: int, layout: ArenaLayout):
        self.config, self.n_arenas, self.n_robots = config, n_arenas, n_robots
        self.angles = 2 * np.pi * np.arange(config.beams) / config.beams
        tile_size = layout.spec.tile_size
        self.margin, self.per_tile = tile_size / 4, 1.0 / tile_size
        self.half = np.array(layout.size) / 2
        self.samples = np.arange(0.0, config.range, tile_size / 4)  # points along a beam: 4 per tile side
        self._scaled_samples = self.samples * self.per_tile
        B, n, beams = n_arenas, n_robots, config.beams
        self.distances = np.full((B, n, beams), float(config.range))
        self.hit_static = np.zeros((B, n, beams), dtype=bool)
        self.normals = np.zeros((B, n, beams, 2))
        self.mapped = np.zeros((B, n) + layout.shape, dtype=bool)
        self._counts = np.zeros(B, np.int64)

    def directions(self, yaws: np.ndarray) -> np.ndarray:
        """(..., beams, 2) the unit vectors (x, y) of the beams of robots heading ``yaws`` (...,) (radians)."""
        angles = self.angles + np.asarray(yaws)[..., None]
        return np.stack([np.cos(angles), np.sin(angles)], axis=-1)

    def reset(self, arenas=slice(None)) -> None:
        """Forgets what the LiDAR mapped in ``arenas`` (an index, a mask or a slice; default all)."""
        self.mapped[arenas] = False

    def read(self, arenas: np.ndarray, positions: np.ndarray, dirs: np.ndarray, static: np.ndarray,
             normals: np.ndarray, draw) -> None:
        """The readings of arenas ``arenas`` (distinct int64 indices, in order): the nearest of the walls and
        obstacles and the other robots' shells, plus noise, clipped to [0, range].

        Args (rows follow ``arenas``):
          positions: (rows, n, 2) each robot's centre (x, y), m; dirs: (rows, n, beams, 2), ``directions``.
          static, normals: (rows, n, beams) the distances (m, ``range`` where none is nearer) to the walls and
            obstacles, and (rows, n, beams, 2) the normals of the faces hit.
          draw: ``draw(counts)`` -> (rows, max(counts)) standard normals, ``counts[row]`` from arena
            ``arenas[row]``'s stream in a row's first columns (called only when the noise is on).
        """
        which = slice(None) if arenas.shape[0] == self.n_arenas else arenas  # every arena: no gather
        self.distances[which], self.normals[which] = static, normals
        counts = self._counts[:arenas.shape[0]]
        _robot_shells(arenas, positions, dirs, epuck.BODY_RADIUS ** 2, float(self.config.range), self.distances,
                      self.hit_static, counts)
        if self.config.noise > 0:
            _add_noise(arenas, draw(counts), float(self.config.noise), float(self.config.range),
                       self.distances.reshape(self.n_arenas, -1))

    def map(self, arenas: np.ndarray, positions: np.ndarray, dirs: np.ndarray, knowledge: np.ndarray, pad: int,
            learned_at: np.ndarray, steps: np.ndarray) -> None:
        """Marks FREE along every beam and OBSTACLE at wall/obstacle hits, in each robot's private map, from the
        last readings of arenas ``arenas`` (``positions``/``dirs`` as ``read`` took them).

        ``knowledge`` (B, n, cols + 2 pad, rows + 2 pad) the private maps (a ring ``pad`` wide around them);
        ``learned_at`` (B, n, cols, rows) stamped with ``steps[b]`` where a tile changes (an empty array: none kept).
        """
        _map_beams(arenas, positions, dirs, self.distances, self.hit_static, self.normals, self.samples,
                   self._scaled_samples, self.margin, self.per_tile, self.half[0], self.half[1], knowledge, pad,
                   learned_at, steps, self.mapped)

    def stats(self, arena: int, knowledge: np.ndarray, truth_blocked: np.ndarray) -> dict:
        """Arena ``arena``'s ``Lidar.stats()``, its private maps ``knowledge`` (n, cols, rows) and blocked tiles
        ``truth_blocked`` (cols, rows) as they are now."""
        mapped, accuracy = self.mapped[arena], []
        for i in range(self.n_robots):
            if not mapped[i].any():
                accuracy.append(1.0)
                continue
            believed = knowledge[i][mapped[i]] == int(TileState.OBSTACLE)
            accuracy.append(float((believed == truth_blocked[mapped[i]]).mean()))
        return {"cells_mapped": mapped.sum(axis=(1, 2)).tolist(), "mapping_accuracy": accuracy}


@numba.njit(cache=True, nogil=True)
def _robot_shells(arenas, positions, dirs, radius2, max_range, distances, hit_static, counts):
    """Other robots' shells (circles of radius sqrt(``radius2``) around their centres) in front of the walls:
    ``distances`` and ``hit_static`` of arena ``arenas[row]`` updated; ``counts[row]`` its readings within range."""
    n, beams = dirs.shape[1], dirs.shape[2]
    for row in range(arenas.shape[0]):
        b = arenas[row]
        count = 0
        for i in range(n):
            for r in range(beams):
                dx, dy = dirs[row, i, r, 0], dirs[row, i, r, 1]
                nearest = np.inf
                for j in range(n):
                    if j == i:  # not itself
                        continue
                    ox = positions[row, j, 0] - positions[row, i, 0]
                    oy = positions[row, j, 1] - positions[row, i, 1]
                    along = dx * ox + dy * oy
                    inside = radius2 - ((ox * ox + oy * oy) - along * along)
                    if inside >= 0 and along > 0:
                        nearest = min(nearest, along - np.sqrt(inside))
                reading = distances[b, i, r]
                hit_static[b, i, r] = reading < max_range and not nearest < reading
                if nearest < reading:
                    distances[b, i, r] = reading = nearest
                count += reading < max_range
        counts[row] = count


@numba.njit(cache=True, nogil=True)
def _add_noise(arenas, normal, noise, max_range, readings):
    """Every reading of arena ``arenas[row]`` within range (``readings`` (B, n * beams): robot by robot, beam by
    beam) plus ``noise`` times the row's next number of ``normal``; all clipped to [0, ``max_range``]."""
    for row in range(arenas.shape[0]):
        b, k = arenas[row], 0
        for j in range(readings.shape[1]):
            reading = readings[b, j]
            if reading < max_range:
                reading, k = reading + noise * normal[row, k], k + 1
            readings[b, j] = min(max(reading, 0.0), max_range)


@numba.njit(cache=True, nogil=True)
def _map_beams(arenas, positions, dirs, distances, hit_static, normals, samples, scaled_samples, margin, per_tile,
               half_x, half_y, knowledge, pad, learned_at, steps, mapped):
    """``LidarRings.map``: robot by robot, UNKNOWN tiles at the sample points up to ``margin`` before each reading
    become FREE, then the tile ``margin`` into the surface of each wall/obstacle hit becomes OBSTACLE unless the
    robot's map holds it DIRTY or CLEAN.

    The free samples are most of the cost, and only those on an UNKNOWN tile change anything: a beam whose
    segment passes none of the robot's few UNKNOWN tiles (each widened by ``_SLACK``, far beyond rounding) is
    skipped, which changes nothing but the time once the robot has seen most of its floor."""
    stamp = learned_at.shape[0] > 0
    n, beams = dirs.shape[1], dirs.shape[2]
    cols, rows = mapped.shape[2], mapped.shape[3]
    unknown = np.empty((cols * rows, 2), np.int64)
    for row in range(arenas.shape[0]):
        b = arenas[row]
        for i in range(n):
            ox, oy = (positions[row, i, 0] + half_x) * per_tile, (positions[row, i, 1] + half_y) * per_tile
            count = _unknown_tiles(knowledge, b, i, pad, cols, rows, unknown)
            for r in range(beams if count else 0):
                dx, dy = dirs[row, i, r, 0], dirs[row, i, r, 1]
                reach = distances[b, i, r] - margin
                if count <= _FEW_UNKNOWN and not _meets_any(ox, oy, dx, dy, reach * per_tile, unknown, count):
                    continue
                for s in range(samples.shape[0]):
                    if not samples[s] <= reach:
                        break
                    x, y = int(np.floor(ox + dx * scaled_samples[s])), int(np.floor(oy + dy * scaled_samples[s]))
                    if 0 <= x < cols and 0 <= y < rows and knowledge[b, i, x + pad, y + pad] == _UNKNOWN:
                        knowledge[b, i, x + pad, y + pad] = _FREE
                        mapped[b, i, x, y] = True
                        if stamp:
                            learned_at[b, i, x, y] = steps[b]
            for r in range(beams):
                if not hit_static[b, i, r]:
                    continue
                reading = distances[b, i, r]
                x = int(np.floor(ox + (dirs[row, i, r, 0] * reading - margin * normals[b, i, r, 0]) * per_tile))
                y = int(np.floor(oy + (dirs[row, i, r, 1] * reading - margin * normals[b, i, r, 1]) * per_tile))
                if 0 <= x < cols and 0 <= y < rows:
                    state = knowledge[b, i, x + pad, y + pad]
                    if state == _UNKNOWN or state == _FREE:
                        knowledge[b, i, x + pad, y + pad] = _OBSTACLE
                        mapped[b, i, x, y] = True
                        if stamp:
                            learned_at[b, i, x, y] = steps[b]


@numba.njit(cache=True, nogil=True, inline="always")
def _unknown_tiles(knowledge, b, i, pad, cols, rows, out):
    """The tiles robot ``i`` of arena ``b`` holds UNKNOWN in its map (padded by ``pad``), into ``out``; their count."""
    count = 0
    for x in range(cols):
        for y in range(rows):
            if knowledge[b, i, x + pad, y + pad] == _UNKNOWN:
                out[count, 0], out[count, 1] = x, y
                count += 1
    return count


@numba.njit(cache=True, nogil=True, inline="always")
def _meets_any(ox, oy, dx, dy, length, tiles, count):
    """Whether the segment from (ox, oy) along (dx, dy) for ``length`` (tile units) meets one of ``tiles[:count]``,
    each square widened by ``_SLACK`` on every side (a slab test)."""
    for k in range(count):
        low, high = 0.0, length + _SLACK
        for origin, direction, cell in ((ox, dx, tiles[k, 0]), (oy, dy, tiles[k, 1])):
            if direction == 0.0:
                if origin < cell - _SLACK or origin > cell + 1 + _SLACK:
                    high = -1.0
            else:
                near, far = (cell - _SLACK - origin) / direction, (cell + 1 + _SLACK - origin) / direction
                low, high = max(low, min(near, far)), min(high, max(near, far))
        if low <= high:
            return True
    return False


_FEW_UNKNOWN = 16  # up to this many UNKNOWN tiles, a beam is tested against each before it is sampled
_SLACK = 1e-6  # tiles: the test's widening, against the sample points' rounding (~1e-15 tiles)


_UNKNOWN, _FREE, _OBSTACLE = int(TileState.UNKNOWN), int(TileState.FREE), int(TileState.OBSTACLE)
