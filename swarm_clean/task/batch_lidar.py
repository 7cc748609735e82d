"""The LiDAR in a batch of tile arenas (``task.batch.BatchEnv``): the feature's rules on B arenas at once.

The readings and the occupancy mapping are ``features.lidar.LidarRings``' (the rules the single
arena's ``Lidar`` runs with B = 1); the walls and obstacles are cast on each arena's grid by the
tile backend's cast (``sim.tiles.cast_rays_batched``, which ``TilePhysics.cast_static_rays`` runs
with B = 1), from the poses ``TilePhysics.pose_list`` gives. Each arena draws its noise from its
own stream, seeded as its single env's LiDAR is (``SeedSequence([episode seed, stream_key("lidar")])``)
and drawn by ``kernels.draw_normals_counted``: the numbers its ``RandomState.standard_normal`` gives.
"""

from __future__ import annotations

import numpy as np

from swarm_clean.maps.arena import ArenaLayout
from swarm_clean.sim import tiles
from swarm_clean.task import batch_kernels as kernels
from swarm_clean.task.feature import stream_key
from swarm_clean.task.features.lidar import Lidar, LidarConfig, LidarRings, lidar_random


class BatchLidar:
    """The LiDAR of B arenas with ``n_robots`` each: scans, maps into the batch's private maps, observes, counts."""

    def __init__(self, config: LidarConfig, n_arenas: int, n_robots: int, layout: ArenaLayout, yaws: np.ndarray):
        self.config = config
        self.rings = LidarRings(config, n_arenas, n_robots, layout)
        self._dirs = self.rings.directions(yaws)  # (4, beams, 2) per heading quarter: the yaws TilePhysics gives
        self._half = np.array(layout.size) / 2
        self._tile_size = layout.spec.tile_size
        shape = (n_arenas, n_robots, config.beams)
        self._dirs_all, self._casts = np.empty(shape + (2,)), (np.empty(shape), np.empty(shape + (2,)))
        # Each arena's noise stream (MT19937 and the Gaussian's cached value) as arrays for the kernel.
        self._key = np.zeros((n_arenas, 624), np.uint32)
        self._pos = np.zeros(n_arenas, np.int64)
        self._has_gauss = np.zeros(n_arenas, np.bool_)
        self._gauss = np.zeros(n_arenas)

    def start(self, b: int, seed: int | None) -> None:
        """Arena ``b`` starts an episode whose env seed is ``seed``: nothing mapped, its stream restarted."""
        self.rings.reset(b)
        stream = lidar_random(None if seed is None else [seed, stream_key(Lidar.stream or Lidar.name)])
        _, self._key[b], self._pos[b], self._has_gauss[b], self._gauss[b] = stream.get_state()

    def scan(self, arenas: np.ndarray, grid: np.ndarray, poses: np.ndarray, quarter: np.ndarray,
             knowledge: np.ndarray, pad: int, learned_at: np.ndarray, steps: np.ndarray) -> None:
        """Every robot of arenas ``arenas`` scans from ``poses`` (rows, n, 3) (x, y, yaw), heading ``quarter``
        (rows, n), and with mapping marks what it saw in ``knowledge`` (B, n, ...) padded by ``pad``
        (``learned_at`` (B, n, cols, rows) stamped with ``steps[b]``, or empty: none kept)."""
        rings, range_ = self.rings, float(self.config.range)
        shape = (arenas.shape[0], rings.n_robots, self.config.beams)
        positions = np.ascontiguousarray(poses[..., :2])
        if shape[0] == rings.n_arenas:  # a step of every arena: the same buffers each time (no fresh pages)
            dirs, static, normals = np.take(self._dirs, quarter, axis=0, out=self._dirs_all), *self._casts
        else:
            dirs, static, normals = self._dirs[quarter], np.empty(shape), np.empty(shape + (2,))
        tiles.cast_rays_batched(grid, arenas, positions + self._half, dirs, range_, self._tile_size, static, normals)
        np.minimum(static, range_, out=static)  # as TilePhysics.cast_static_rays returns them
        rings.read(arenas, positions, dirs, static, normals, lambda counts: self._draw(arenas, counts))
        if self.config.mapping:
            rings.map(arenas, positions, dirs, knowledge, pad, learned_at, steps)

    def _draw(self, arenas: np.ndarray, counts: np.ndarray) -> np.ndarray:
        """``counts[row]`` standard normals from arena ``arenas[row]``'s stream, in the row's first columns."""
        normal = np.empty((arenas.shape[0], int(counts.max(initial=0))))
        kernels.draw_normals_counted(self._key, self._pos, self._has_gauss, self._gauss, arenas, counts, normal)
        return normal

    def observe(self, arenas: np.ndarray) -> dict[str, np.ndarray]:
        """The ``lidar`` entry of arenas ``arenas``: (len, n, beams) the last readings (m)."""
        distances = self.rings.distances
        return {"lidar": distances.copy() if arenas.shape[0] == distances.shape[0] else distances[arenas]}

    def stats(self, b: int, knowledge: np.ndarray, truth_blocked: np.ndarray) -> dict:
        """Arena ``b``'s ``Lidar.stats()``: its private maps ``knowledge`` (n, cols, rows), its blocked tiles."""
        return self.rings.stats(b, knowledge, truth_blocked)
