"""What robots know about the floor: ground truth, visits, private maps, perception and patches.

One ``TileMaps`` per episode holds the ground truth (which tiles are still dirty, which are
obstacles), how often each robot's centre entered each tile, and each robot's private map: the
TileState it last perceived (or heard by radio) for every tile, stamped with the env step the
information was observed. Perception is a fixed footprint of tiles around the robot's own:
``"cross"`` (its tile and the 4 adjacent ones, like ground sensors: today's default) or
``"tile"`` (its own tile only, as the communication paper's robots).

Arrays are indexed [robot, ix, iy] (or [ix, iy]); tiles off the grid are never touched.
"""

from __future__ import annotations

import enum

import numpy as np

from swarm_clean.maps.arena import ArenaLayout

PERCEPTION = {"cross": ((0, 0), (1, 0), (-1, 0), (0, 1), (0, -1)), "tile": ((0, 0),)}
_TIME_BITS = 32  # merge keys pack (state, learned_at + 1) into one int64


class TileState(enum.IntEnum):
    """What a tile is, in a robot's private map (UNKNOWN: never perceived).

    FREE: floor whose dirt the robot has not sensed (a LiDAR saw it from afar). Merges rank the
    states UNKNOWN < FREE < DIRTY < CLEAN < OBSTACLE (``MERGE_ORDER``), not by value.
    """

    UNKNOWN = 0
    DIRTY = 1
    CLEAN = 2
    OBSTACLE = 3
    FREE = 4


MERGE_ORDER = (TileState.UNKNOWN, TileState.FREE, TileState.DIRTY, TileState.CLEAN, TileState.OBSTACLE)
_RANK = np.argsort(np.array(MERGE_ORDER)).astype(np.int64)  # state value -> its place in MERGE_ORDER
_STATE = np.array(MERGE_ORDER, dtype=np.int8)  # place -> state value


class TileMaps:
    """Ground truth and every robot's private map for one arena and team."""

    def __init__(self, layout: ArenaLayout, n_robots: int, *, perception: str = "cross", patch_radius: int = 2):
        if perception not in PERCEPTION:
            raise ValueError(f"perception={perception!r} is not one of {list(PERCEPTION)}")
        self.layout = layout
        self.n_robots = n_robots
        self.shape = layout.shape
        self.perception = perception
        self.patch_radius = patch_radius
        self.obstacles = layout.obstacle_mask()
        self.free = ~self.obstacles
        self.initial_dirt = layout.dirt_mask()
        self.dirty_initial = int(self.initial_dirt.sum())
        self._footprint = PERCEPTION[perception]
        self.reset()

    def reset(self) -> None:
        """Restores the initial dirt and forgets every visit and private map."""
        n, shape = self.n_robots, self.shape
        self.dirt = self.initial_dirt.copy()
        self.dirty_remaining = self.dirty_initial
        self.visits = np.zeros((n,) + shape, dtype=np.int32)
        self.knowledge = np.zeros((n,) + shape, dtype=np.int8)
        self.learned_at = np.full((n,) + shape, -1, dtype=np.int32)
        self.cleaned = np.zeros(n, dtype=np.int64)
        self._last_entered = [None] * n

    # --- events -------------------------------------------------------------------------------
    def enter(self, robot: int, tile: tuple[int, int]) -> tuple[bool, bool]:
        """Robot ``robot``'s centre is now on ``tile``; returns (cleaned it, first visit).

        Staying on the tile it last entered counts nothing; off-grid tiles count nothing.
        """
        ix, iy = tile
        cols, rows = self.shape
        if not (0 <= ix < cols and 0 <= iy < rows) or self._last_entered[robot] == tile:
            return False, False
        self._last_entered[robot] = tile
        new = self.visits[robot, ix, iy] == 0
        self.visits[robot, ix, iy] += 1
        if not self.dirt[ix, iy]:
            return False, bool(new)
        self.dirt[ix, iy] = False
        self.dirty_remaining -= 1
        self.cleaned[robot] += 1
        return True, bool(new)

    def perceive(self, tiles: list[tuple[int, int]], step_index: int) -> None:
        """Each robot observes the tiles of its perception footprint around its tile."""
        cols, rows = self.shape
        knowledge, learned_at, obstacles, dirt = self.knowledge, self.learned_at, self.obstacles, self.dirt
        for i, (ix, iy) in enumerate(tiles):
            for dx, dy in self._footprint:
                x, y = ix + dx, iy + dy
                if 0 <= x < cols and 0 <= y < rows:
                    knowledge[i, x, y] = (TileState.OBSTACLE if obstacles[x, y] else
                                          TileState.DIRTY if dirt[x, y] else TileState.CLEAN)
                    learned_at[i, x, y] = step_index

    # --- queries ------------------------------------------------------------------------------
    def private_map(self, robot: int) -> np.ndarray:
        """A copy of robot ``robot``'s knowledge: int8 TileState values indexed [ix, iy]."""
        return self.knowledge[robot].copy()

    def local_patch(self, robot: int, tile: tuple[int, int]) -> np.ndarray:
        """Robot ``robot``'s private map in a (2r+1)^2 window centred on ``tile``, [dx, dy]; off-grid is OBSTACLE."""
        return window(self.knowledge[robot], tile, self.patch_radius, int(TileState.OBSTACLE))

    def tile_states(self) -> np.ndarray:
        """Ground truth [ix, iy]: DIRTY, CLEAN (free, no dirt) or OBSTACLE."""
        truth = np.full(self.shape, int(TileState.CLEAN), dtype=np.int8)
        truth[self.dirt] = int(TileState.DIRTY)
        truth[self.obstacles] = int(TileState.OBSTACLE)
        return truth

    def visit_counts(self) -> np.ndarray:
        """How often any robot's centre entered each tile this episode, [ix, iy]."""
        return self.visits.sum(axis=0)

    def coverage(self) -> float:
        """Share of the free tiles some robot's centre has entered."""
        return float((self.visits.any(axis=0)[self.free]).mean())

    def known_clean(self) -> np.ndarray:
        """(n,) share of the initially dirty tiles each robot's map shows CLEAN (1 when there were none)."""
        if not self.dirty_initial:
            return np.ones(self.n_robots)
        return (self.knowledge[:, self.initial_dirt] == int(TileState.CLEAN)).mean(axis=1)

    # --- sharing ------------------------------------------------------------------------------
    def merge(self, received: np.ndarray, oldest: float | None = None) -> None:
        """Merges the maps of senders into receivers' maps, in place.

        ``received[r, s]`` says receiver ``r`` got sender ``s``'s map. Every receiver keeps, tile
        by tile, the larger (state, learned_at) of its own and the received entries: states are
        ordered UNKNOWN < FREE < DIRTY < CLEAN < OBSTACLE, so unknown tiles are filled in, obstacles
        are a union and a tile anyone saw clean is clean (dirt never comes back). Received entries
        observed before step ``oldest`` are ignored.
        """
        merge_maps(self.knowledge, self.learned_at, received, oldest)


def merge_maps(knowledge: np.ndarray, learned_at: np.ndarray, received: np.ndarray,
               oldest: float | None = None) -> None:
    """``TileMaps.merge`` on bare (n, cols, rows) ``knowledge`` / ``learned_at`` arrays."""
    receivers = np.flatnonzero(received.any(axis=1))
    senders = np.flatnonzero(received.any(axis=0))
    if receivers.size == 0:
        return
    sent_time = learned_at[senders].astype(np.int64)
    sent = (_RANK[knowledge[senders]] << _TIME_BITS) | (sent_time + 1)
    if oldest is not None:
        sent[sent_time < oldest] = 0
    links = received[np.ix_(receivers, senders)][:, :, None, None]
    incoming = np.where(links, sent[None], 0).max(axis=1)
    own = (_RANK[knowledge[receivers]] << _TIME_BITS) | (learned_at[receivers].astype(np.int64) + 1)
    merged = np.maximum(own, incoming)
    knowledge[receivers] = _STATE[merged >> _TIME_BITS]
    learned_at[receivers] = (merged & ((1 << _TIME_BITS) - 1)) - 1


def window(grid: np.ndarray, tile: tuple[int, int], radius: int, fill) -> np.ndarray:
    """The (2r+1)^2 window of ``grid`` [ix, iy] centred on ``tile``, indexed [dx, dy]; off-grid cells hold ``fill``."""
    cols, rows = grid.shape[:2]
    ix, iy = tile
    patch = np.full((2 * radius + 1, 2 * radius + 1) + grid.shape[2:], fill, dtype=grid.dtype)
    x0, x1, y0, y1 = max(ix - radius, 0), min(ix + radius + 1, cols), max(iy - radius, 0), min(iy + radius + 1, rows)
    if x0 < x1 and y0 < y1:
        patch[x0 - ix + radius:x1 - ix + radius, y0 - iy + radius:y1 - iy + radius] = grid[x0:x1, y0:y1]
    return patch
