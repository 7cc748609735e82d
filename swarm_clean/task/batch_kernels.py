"""The batch's per-arena loops, compiled (numba): tile entering, perception, the local observation.

Each kernel is the single-arena rule it names, run for every arena of a batch in one pass over
memory: ``enter`` is ``TileMaps.enter`` as ``StepTracker`` calls it (robot by robot, in index
order), ``perceive`` is ``TileMaps.perceive``, ``observe_local`` builds ``LocalObservation``'s
IR readings (the measured table, ``epuck.ir_raw``'s noise) and private-map patch, ``nearest_target``
is the compass feature's reading and ``ego_map`` the egocentric patch's; ``draw_uniforms`` is
``RandomState.random_sample`` per arena (the radio's streams), ``draw_normals_counted`` its
``standard_normal`` with a count per arena (the LiDAR's streams).
"""

from __future__ import annotations

import numba
import numpy as np

from swarm_clean.sim.tiles import FREE, NEIGHBOURS

_UNKNOWN, _DIRTY, _CLEAN, _OBSTACLE, _FREE_STATE = 0, 1, 2, 3, 4  # TileState values

# numpy's legacy Gaussian (RandomState.standard_normal): MT19937 and the polar method, per arena, so a batch
# draws each arena's IR noise from that arena's own stream exactly as its single env's RandomState would
# (numpy's own costs ~20 ns a number, most of it per-call overhead at 16 numbers an arena).
_N, _M = 624, 397
_MATRIX_A, _UPPER, _LOWER = np.uint32(0x9908B0DF), np.uint32(0x80000000), np.uint32(0x7FFFFFFF)


@numba.njit(cache=True, nogil=True, inline="always")
def _mt_refill(k):
    for i in range(_N - _M):
        y = (k[i] & _UPPER) | (k[i + 1] & _LOWER)
        k[i] = k[i + _M] ^ (y >> np.uint32(1)) ^ (_MATRIX_A * (y & np.uint32(1)))
    for i in range(_N - _M, _N - 1):
        y = (k[i] & _UPPER) | (k[i + 1] & _LOWER)
        k[i] = k[i + _M - _N] ^ (y >> np.uint32(1)) ^ (_MATRIX_A * (y & np.uint32(1)))
    y = (k[_N - 1] & _UPPER) | (k[0] & _LOWER)
    k[_N - 1] = k[_M - 1] ^ (y >> np.uint32(1)) ^ (_MATRIX_A * (y & np.uint32(1)))


@numba.njit(cache=True, nogil=True, inline="always")
def _next32(k, p):
    if p >= _N:
        _mt_refill(k)
        p = 0
    y = k[p]
    y ^= y >> np.uint32(11)
    y ^= (y << np.uint32(7)) & np.uint32(0x9D2C5680)
    y ^= (y << np.uint32(15)) & np.uint32(0xEFC60000)
    y ^= y >> np.uint32(18)
    return y, p + 1


@numba.njit(cache=True, nogil=True, inline="always")
def _next_double(k, p):
    a, p = _next32(k, p)
    c, p = _next32(k, p)
    return ((a >> np.uint32(5)) * 67108864.0 + (c >> np.uint32(6))) / 9007199254740992.0, p


@numba.njit(cache=True, nogil=True, inline="always")
def _normal(k, p, has, cached):
    """One number of ``RandomState.standard_normal``'s legacy Gaussian (the polar method, its cached second
    value): returns (number, p, has, cached) with the stream's new state."""
    if has:
        return cached, p, False, 0.0
    while True:
        u1, p = _next_double(k, p)
        u2, p = _next_double(k, p)
        x1, x2 = 2.0 * u1 - 1.0, 2.0 * u2 - 1.0
        r2 = x1 * x1 + x2 * x2
        if r2 < 1.0 and r2 != 0.0:
            break
    f = np.sqrt(-2.0 * np.log(r2) / r2)
    return f * x2, p, True, f * x1


@numba.njit(cache=True, nogil=True)
def draw_normals(key, pos, has_gauss, gauss, arenas, out):
    """``out[row]``'s numbers (flattened) from arena ``arenas[row]``'s stream: ``RandomState.standard_normal``'s
    legacy Gaussian (MT19937, the polar method, its cached second value), state kept in the four arrays."""
    counts = np.full(arenas.shape[0], out.shape[1], np.int64)
    draw_normals_counted(key, pos, has_gauss, gauss, arenas, counts, out)


@numba.njit(cache=True, nogil=True)
def draw_normals_counted(key, pos, has_gauss, gauss, arenas, counts, out):
    """``draw_normals`` with ``counts[row]`` numbers for row ``row`` (the first of ``out[row]``; the rest unset)."""
    for row in range(arenas.shape[0]):
        b = arenas[row]
        k = key[b]
        p = pos[b]
        has, cached = has_gauss[b], gauss[b]
        for j in range(counts[row]):
            out[row, j], p, has, cached = _normal(k, p, has, cached)
        pos[b], has_gauss[b], gauss[b] = p, has, cached


@numba.njit(cache=True, nogil=True)
def draw_uniforms(key, pos, arenas, out):
    """``out[row]``'s numbers from arena ``arenas[row]``'s stream: ``RandomState.random_sample``'s doubles
    (53 bits from two MT19937 outputs each), state kept in ``key``/``pos``."""
    for row in range(arenas.shape[0]):
        b = arenas[row]
        k = key[b]
        p = pos[b]
        for j in range(out.shape[1]):
            out[row, j], p = _next_double(k, p)
        pos[b] = p


@numba.njit(cache=True, nogil=True)
def enter(positions, live, last_entered, visits, dirt, dirty_remaining, cleaned_total, cleaned, new):
    """Robot i of each live arena has its centre on ``positions[b, i]``: a tile other than the one it last
    entered counts a visit (``new`` on the first) and is cleaned if dirty (``cleaned``)."""
    n_arenas, n = positions.shape[0], positions.shape[1]
    for b in range(n_arenas):
        if not live[b]:
            continue
        for i in range(n):
            x, y = positions[b, i, 0], positions[b, i, 1]
            if last_entered[b, i, 0] == x and last_entered[b, i, 1] == y:
                continue
            last_entered[b, i, 0], last_entered[b, i, 1] = x, y
            if visits[b, i, x, y] == 0:
                new[b, i] += 1
            visits[b, i, x, y] += 1
            if dirt[b, x, y]:
                dirt[b, x, y] = False
                dirty_remaining[b] -= 1
                cleaned_total[b, i] += 1
                cleaned[b, i] += 1


@numba.njit(cache=True, nogil=True)
def perceive(tiles, live, footprint, grid, dirt, knowledge, r, steps, learned_at):
    """Each robot of each live arena observes its footprint's tiles into its private map (padded by ``r``),
    and, unless ``learned_at`` is empty (no radio), stamps them with the arena's step ``steps[b]``."""
    stamp = learned_at.shape[0] > 0
    n_arenas, n = tiles.shape[0], tiles.shape[1]
    cols, rows = dirt.shape[1], dirt.shape[2]
    for b in range(n_arenas):
        if not live[b]:
            continue
        for i in range(n):
            for f in range(footprint.shape[0]):
                x, y = tiles[b, i, 0] + footprint[f, 0], tiles[b, i, 1] + footprint[f, 1]
                if 0 <= x < cols and 0 <= y < rows:
                    if grid[b, x + 1, y + 1] != FREE:
                        state = _OBSTACLE
                    elif dirt[b, x, y]:
                        state = _DIRTY
                    else:
                        state = _CLEAN
                    knowledge[b, i, x + r, y + r] = state
                    if stamp:
                        learned_at[b, i, x, y] = steps[b]


@numba.njit(cache=True, nogil=True)
def end_step(tiles, start_tiles, contact, live, same_tile_steps, collisions, shared, near, dirty_remaining,
             cleaned, finished, kind, periods, control_period, time):
    """``StepTracker.end_step`` for the live arenas: steps on the same tile, contacts, shared tiles, the floor
    finished; and the simulated time the step took (its longest primitive's measured duration)."""
    n_arenas, n = contact.shape
    for b in range(n_arenas):
        any_cleaned = False
        longest = 0
        for i in range(n):
            longest = max(longest, periods[kind[b, i]])
            x, y = tiles[b, i, 0], tiles[b, i, 1]
            if x == start_tiles[b, i, 0] and y == start_tiles[b, i, 1]:
                same_tile_steps[b, i] += 1
            else:
                same_tile_steps[b, i] = 0
            touched = contact[b, i] != 0
            near[b, i] = touched
            if touched and live[b]:
                collisions[b, i] += 1
            others = False
            for j in range(n):
                if j != i and tiles[b, j, 0] == x and tiles[b, j, 1] == y:
                    others = True
            shared[b, i] = others
            any_cleaned = any_cleaned or cleaned[b, i] > 0
        finished[b] = dirty_remaining[b] == 0 and any_cleaned
        time[b] += longest * control_period


@numba.njit(cache=True, nogil=True)
def observe_local(arenas, grid, tiles, quarter, knowledge, r, raw_table, sigma_table, noise, noisy,
                  proximity, local_map, position, heading, tile_size, sin_cos):
    """IR readings, private-map patches, positions and headings of robots in ``arenas`` (rows follow ``arenas``).

    IR: the raw reading of the neighbourhood's measured distance (``raw_table``), times
    ``1 + sigma * N(0, 1)`` with the arena's draws ``noise[row]`` ((n * 8,), ``draw_normals``) when ``noisy``.
    """
    n = tiles.shape[1]
    side = 2 * r + 1
    cols, rows = grid.shape[1] - 2, grid.shape[2] - 2
    half_x, half_y = cols * tile_size / 2, rows * tile_size / 2
    for row in range(arenas.shape[0]):
        b = arenas[row]
        for i in range(n):
            x, y, q = tiles[b, i, 0], tiles[b, i, 1], quarter[b, i]
            position[row, i, 0] = (x + 0.5) * tile_size - half_x
            position[row, i, 1] = (y + 0.5) * tile_size - half_y
            heading[row, i, 0], heading[row, i, 1] = sin_cos[q, 0], sin_cos[q, 1]
            code = 0
            for k in range(8):
                kk = (k + 2 * q) % 8
                if grid[b, x + 1 + NEIGHBOURS[kk, 0], y + 1 + NEIGHBOURS[kk, 1]] != FREE:
                    code |= 1 << k
            for s in range(8):
                raw = raw_table[code, s]
                if noisy:
                    raw = raw * (1.0 + sigma_table[code, s] * noise[row, i * 8 + s])
                proximity[row, i, s] = min(max(raw, 0.0), 4095.0)
            for dx in range(side):
                for dy in range(side):
                    local_map[row, i, dx, dy] = knowledge[b, i, x + dx, y + dy]


@numba.njit(cache=True, nogil=True)
def nearest_target(arenas, tiles, quarter, knowledge, r, cos_q, sin_q, tile_size, length_scale, distance_scale, out):
    """``features.compass.TargetCompass.observe`` for robots in ``arenas`` (rows follow ``arenas``): the nearest
    tile (Manhattan, lowest (ix, iy) on ties) its private map holds DIRTY, UNKNOWN or FREE, as (forward, left,
    distance, found) in the robot's frame, clipped to [-1, 1]; all 0.0 where there is none.
    ``cos_q``/``sin_q``: per heading quarter."""
    n = tiles.shape[1]
    cols, rows = knowledge.shape[2] - 2 * r, knowledge.shape[3] - 2 * r
    for row in range(arenas.shape[0]):
        b = arenas[row]
        for i in range(n):
            tx, ty = tiles[b, i, 0], tiles[b, i, 1]
            best, bx, by = -1, 0, 0
            for x in range(cols):
                for y in range(rows):
                    state = knowledge[b, i, x + r, y + r]
                    if state == _DIRTY or state == _UNKNOWN or state == _FREE_STATE:
                        d = abs(x - tx) + abs(y - ty)
                        if best < 0 or d < best:
                            best, bx, by = d, x - tx, y - ty
            if best < 0:
                for k in range(4):
                    out[row, i, k] = 0.0
                continue
            q = quarter[b, i]
            ox, oy = bx * tile_size, by * tile_size
            out[row, i, 0] = min(max((cos_q[q] * ox + sin_q[q] * oy) / length_scale, -1.0), 1.0)
            out[row, i, 1] = min(max((-sin_q[q] * ox + cos_q[q] * oy) / length_scale, -1.0), 1.0)
            out[row, i, 2] = min(best / distance_scale, 1.0)
            out[row, i, 3] = 1.0


@numba.njit(cache=True, nogil=True)
def ego_map(arenas, tiles, quarter, knowledge, index, out):
    """``features.egocentric.EgoMap.observe`` for robots in ``arenas``: the private-map patch in the robot's
    frame, ``out[row, i, f, l] = knowledge[b, i, x + index[q, 0, f, l], y + index[q, 1, f, l]]`` (the
    knowledge is padded by the patch radius, so ``index`` holds the world patch's [dx, dy] of each ego cell)."""
    n, side = tiles.shape[1], index.shape[2]
    for row in range(arenas.shape[0]):
        b = arenas[row]
        for i in range(n):
            x, y, q = tiles[b, i, 0], tiles[b, i, 1], quarter[b, i]
            for f in range(side):
                for l in range(side):
                    out[row, i, f, l] = knowledge[b, i, x + index[q, 0, f, l], y + index[q, 1, f, l]]


def ir_tables(model) -> tuple[np.ndarray, np.ndarray]:
    """(256, 8) raw readings and relative noise sigmas of the measured table's distances (``epuck.ir_raw``'s maps)."""
    from swarm_clean.core import epuck
    from swarm_clean.sim.tile_model import ir_distances

    d = ir_distances(model, np.arange(256))
    d = np.where((d < 0) | (d > epuck.IR_RANGE), epuck.IR_RANGE, d)
    return np.interp(d, epuck.IR_DISTANCE, epuck.IR_RAW), np.interp(d, epuck.IR_DISTANCE, epuck.IR_SIGMA)
