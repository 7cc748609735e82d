"""Tile kinematics: the outcome of one motion primitive per robot, for many arenas at once.

In the discrete action mode a step's outcome is a tile-level event: the MuJoCo primitives end
within 4 mm and 1.5 degrees of a tile centre and a cardinal heading. This module computes those
events on arrays with a leading arena axis, by rules read off the physics (``tile_model``
measures the durations and the IR table from the MuJoCo model itself):

- TURN_LEFT / TURN_RIGHT turn a quarter in place. A halted robot stands still.
- FORWARD moves one tile unless the tile ahead is a wall (``WALL``: the arena's edge or a map's
  wall tile) or an obstacle: then the robot touches it and backs up to its tile (its centre never
  leaves it: the body is 3.7 cm across from the centre, the tile edge 10 cm).
- Robots, resolved together (the physics' outcomes, measured by ``swarm-clean validate-backends``):
  two robots driving into the same tile both touch inside it and back up; two driving head-on into
  each other's tiles touch at the tile edge and back up; a robot driving into a tile whose robot
  stays (it turns, is halted or is itself blocked) touches it 2.6 cm inside that tile and backs up,
  also when another robot heads for that tile (then all three count the touch).
  In the first and the last case the mover's centre crossed into the tile ahead before it backed
  up (``entered``): the task cleans that tile then, as it does in the physics. A robot following
  another one out of its tile moves (their gap never closes); blocking cascades along a queue.
  Both robots of a touch count a robot contact.

Grids are int8 ``[ix, iy]`` with a ring of ``WALL`` around the floor (shape ``(cols+2, rows+2)``),
so a tile ``(ix, iy)`` is cell ``(ix+1, iy+1)``. Headings are quarters: 0 = +x, 1 = +y, 2 = -x, 3 = -y.
"""

from __future__ import annotations

import numba
import numpy as np

from swarm_clean.sim.motion import FORWARD, TURN_LEFT

FREE, WALL, OBSTACLE = 0, 1, 2  # grid cells
# The kind of each robot's primitive in a step, for its duration (tile_model.DURATION_KINDS).
IDLE, TURN, MOVE, BLOCKED_STATIC, BLOCKED_ROBOT, HEAD_ON, CONTESTED = 0, 1, 2, 3, 4, 5, 6
CONTACT_WALL, CONTACT_OBSTACLE, CONTACT_ROBOT = 1, 2, 4  # bits of the contact flags

DIRECTIONS = np.array([(1, 0), (0, 1), (-1, 0), (0, -1)], dtype=np.int64)
# The 8 neighbours counter-clockwise from straight ahead, for heading quarter 0; quarter q starts at 2q.
NEIGHBOURS = np.array([(1, 0), (1, 1), (0, 1), (-1, 1), (-1, 0), (-1, -1), (0, -1), (1, -1)], dtype=np.int64)


def padded_grid(blocked: np.ndarray, walls: np.ndarray) -> np.ndarray:
    """The int8 grid ``(cols+2, rows+2)`` of a floor: ``WALL`` ring and wall tiles, ``OBSTACLE`` elsewhere blocked.

    ``blocked``: bool [ix, iy], no robot may stand there (obstacles, walls, outside);
    ``walls``: bool [ix, iy], the full-height wall tiles (and the tiles outside a room).
    """
    cols, rows = blocked.shape
    grid = np.full((cols + 2, rows + 2), WALL, dtype=np.int8)
    inner = np.where(blocked, OBSTACLE, FREE).astype(np.int8)
    inner[walls] = WALL
    grid[1:-1, 1:-1] = inner
    return grid


@numba.njit(cache=True, nogil=True)
def resolve_step(grid, tiles, quarter, actions, halted, new_tiles, new_quarter, contact, entered, kind):
    """One primitive per robot in every arena (see the module's rules).

    Args (B arenas, n robots):
      grid: (B, cols+2, rows+2) int8 padded grids.
      tiles: (B, n, 2) int64 tiles (ix, iy); quarter: (B, n) int64 headings in 0..3.
      actions: (B, n) int64 primitives; halted: (B, n) bool, robots that stand still.
    Outputs (written): new_tiles (B, n, 2), new_quarter (B, n), contact (B, n) int8 bits,
      entered (B, n, 2) the tile a blocked mover's centre crossed into (-1 when none),
      kind (B, n) int8 the primitive's kind for its duration.
    """
    n_arenas, n = quarter.shape
    target = np.empty((n, 2), dtype=np.int64)
    mover = np.empty(n, dtype=np.bool_)
    for b in range(n_arenas):
        for i in range(n):
            ix, iy, q = tiles[b, i, 0], tiles[b, i, 1], quarter[b, i]
            new_tiles[b, i, 0], new_tiles[b, i, 1] = ix, iy
            new_quarter[b, i] = q
            contact[b, i] = 0
            entered[b, i, 0], entered[b, i, 1] = -1, -1
            target[i, 0], target[i, 1] = ix, iy
            mover[i] = False
            a = actions[b, i]
            if halted[b, i]:
                kind[b, i] = IDLE
            elif a == FORWARD:
                tx, ty = ix + DIRECTIONS[q, 0], iy + DIRECTIONS[q, 1]
                cell = grid[b, tx + 1, ty + 1]
                if cell == FREE:
                    target[i, 0], target[i, 1] = tx, ty
                    mover[i] = True
                    kind[b, i] = MOVE
                else:
                    contact[b, i] |= CONTACT_WALL if cell == WALL else CONTACT_OBSTACLE
                    kind[b, i] = BLOCKED_STATIC
            else:
                new_quarter[b, i] = (q + (1 if a == TURN_LEFT else 3)) % 4
                kind[b, i] = TURN
        # A mover into a tile whose robot stays (turning, halted, blocked by a wall) touches it there,
        # even when another mover heads for the same tile (the physics touches the one standing there).
        for i in range(n):
            if not mover[i]:
                continue
            for j in range(n):
                if j != i and not mover[j] and tiles[b, j, 0] == target[i, 0] and tiles[b, j, 1] == target[i, 1]:
                    kind[b, i] = BLOCKED_ROBOT
                    contact[b, j] |= CONTACT_ROBOT
        # Contests and head-on pairs among the other movers.
        for i in range(n):
            if not mover[i] or kind[b, i] != MOVE:
                continue
            for j in range(n):
                if j == i or not mover[j] or kind[b, j] != MOVE:
                    continue
                if target[j, 0] == target[i, 0] and target[j, 1] == target[i, 1]:
                    kind[b, i] = kind[b, j] = CONTESTED
                elif (target[i, 0] == tiles[b, j, 0] and target[i, 1] == tiles[b, j, 1]
                      and target[j, 0] == tiles[b, i, 0] and target[j, 1] == tiles[b, i, 1]):
                    kind[b, i] = kind[b, j] = HEAD_ON
        for i in range(n):
            if mover[i] and kind[b, i] != MOVE:
                mover[i] = False
                contact[b, i] |= CONTACT_ROBOT
                if kind[b, i] != HEAD_ON:
                    entered[b, i, 0], entered[b, i, 1] = target[i, 0], target[i, 1]
        # A mover whose tile ahead keeps its robot is blocked; repeat until nothing changes (queues).
        changed = True
        while changed:
            changed = False
            for i in range(n):
                if not mover[i]:
                    continue
                for j in range(n):
                    if j != i and not mover[j] and tiles[b, j, 0] == target[i, 0] and tiles[b, j, 1] == target[i, 1]:
                        mover[i] = False
                        kind[b, i] = BLOCKED_ROBOT
                        contact[b, i] |= CONTACT_ROBOT
                        contact[b, j] |= CONTACT_ROBOT
                        entered[b, i, 0], entered[b, i, 1] = target[i, 0], target[i, 1]
                        changed = True
                        break
        for i in range(n):
            if mover[i]:
                new_tiles[b, i, 0], new_tiles[b, i, 1] = target[i, 0], target[i, 1]


def neighbourhood_codes(grid: np.ndarray, tiles: np.ndarray, quarter: np.ndarray) -> np.ndarray:
    """(B, n) the 8-bit code of what is blocked around each robot, bit k = neighbour k counter-clockwise
    from straight ahead (the index of ``tile_model``'s IR table)."""
    b = np.arange(grid.shape[0])[:, None, None]
    k = (np.arange(8)[None, None, :] + 2 * quarter[:, :, None]) % 8  # (B, n, 8)
    cx = tiles[:, :, 0:1] + 1 + NEIGHBOURS[k, 0]
    cy = tiles[:, :, 1:2] + 1 + NEIGHBOURS[k, 1]
    occupied = grid[b, cx, cy] != FREE
    return (occupied.astype(np.int64) << np.arange(8)).sum(axis=2)


def cast_rays(grid, origins, dirs, max_range, tile_size, distances, normals):
    """Exact ray casts against the walls and obstacles (the grid's blocked squares) of one arena.

    ``origins`` (n, 2) m from the floor's (-x, -y) corner, ``dirs`` (n, beams, 2) unit vectors;
    writes ``distances`` (n, beams) m (``max_range`` + 1 when nothing is within ``max_range``) and
    ``normals`` (n, beams, 2) the outward normal of the face hit (``cast_rays_batched`` with B = 1).
    """
    cast_rays_batched(grid[None], np.zeros(1, np.int64), origins[None], dirs[None], max_range, tile_size,
                      distances[None], normals[None])


@numba.njit(cache=True, nogil=True)
def cast_rays_batched(grids, arenas, origins, dirs, max_range, tile_size, distances, normals):
    """``cast_rays`` in the arenas ``arenas`` of ``grids`` (B, cols+2, rows+2), rows following ``arenas``:
    ``origins`` (rows, n, 2), ``dirs`` (rows, n, beams, 2), ``distances`` (rows, n, beams) and ``normals``
    (rows, n, beams, 2). A grid traversal in tile units (Amanatides & Woo).
    """
    limit = max_range / tile_size
    for row in range(arenas.shape[0]):
        b = arenas[row]
        for i in range(origins.shape[1]):
            ox, oy = origins[row, i, 0] / tile_size, origins[row, i, 1] / tile_size
            for r in range(dirs.shape[2]):
                dx, dy = dirs[row, i, r, 0], dirs[row, i, r, 1]
                cx, cy = int(np.floor(ox)), int(np.floor(oy))
                step_x = 1 if dx > 0 else -1
                step_y = 1 if dy > 0 else -1
                inv_x = abs(1.0 / dx) if abs(dx) > 1e-12 else 1e30
                inv_y = abs(1.0 / dy) if abs(dy) > 1e-12 else 1e30
                t_x = ((cx + 1 - ox) if dx > 0 else (ox - cx)) * inv_x
                t_y = ((cy + 1 - oy) if dy > 0 else (oy - cy)) * inv_y
                distances[row, i, r] = max_range + 1.0
                normals[row, i, r, 0], normals[row, i, r, 1] = 0.0, 0.0
                while True:
                    if t_x < t_y:
                        cx += step_x
                        t = t_x
                        t_x += inv_x
                        nx, ny = -float(step_x), 0.0
                    else:
                        cy += step_y
                        t = t_y
                        t_y += inv_y
                        nx, ny = 0.0, -float(step_y)
                    if t > limit:
                        break
                    if grids[b, cx + 1, cy + 1] != FREE:
                        distances[row, i, r] = t * tile_size
                        normals[row, i, r, 0], normals[row, i, r, 1] = nx, ny
                        break
