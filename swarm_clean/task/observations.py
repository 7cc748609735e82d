"""What a learner reads: a robot's observation dict flattened to a scaled float32 vector, its spaces, and the global state.

Observations are flattened by ``flatten_observation``: position (m), heading, IR and the local map
patch, scaled to about [-1, 1], and with a battery or LiDAR on, the battery, the base offset,
docked and the beams. The integer tile repeats the position and the private map grows with the
arena, so both are left out; the patch carries what the robot knows around it. With marks on the
floor their strength patch (``marks``, in [0, strength]) comes last; who wrote a mark and the tile
it names (``mark_writers``, ``mark_tiles``) are left out.
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

from swarm_clean.core import epuck
from swarm_clean.task.tilemaps import TileState

FLAT_KEYS = ("grid_position", "position", "heading", "proximity", "local_map", "nearest_target",
             "battery", "base", "docked", "lidar", "marks")
# LiDAR and base distances are metres within a room of a few metres: halved, they stay near [0, 1].
# local_map: 1/3 puts the first four TileStates in [0, 1] as trained policies saw them; FREE (4) reads 4/3.
_SCALE = {"proximity": 1.0 / epuck.IR_MAX_RAW, "local_map": 1.0 / 3.0, "base": 0.5, "lidar": 0.5}


def flatten_observation(observation: dict) -> np.ndarray:
    """One robot's observation dict as a float32 vector (IR and map values scaled to [0, 1])."""
    parts = [np.asarray(observation[k], dtype=np.float32).ravel() * _SCALE.get(k, 1.0)
             for k in FLAT_KEYS if k in observation]
    return np.concatenate(parts)


def flat_entries(observation_spec) -> list[tuple[str, tuple[int, ...], int]]:
    """(key, shape, offset) of each entry of ``flatten_observation``'s vector, in order, for one robot's spec dict."""
    layout, offset = [], 0
    for key in FLAT_KEYS:
        if key in observation_spec:
            shape = tuple(int(n) for n in observation_spec[key].shape)
            layout.append((key, shape, offset))
            offset += int(np.prod(shape))
    return layout


def flat_observation_space(env) -> spaces.Box:
    """The Box space of ``flatten_observation`` vectors for one robot of ``env``."""
    spec = env.observation_spec()[0]
    low, high = [], []
    for key in FLAT_KEYS:
        if key not in spec:
            continue
        s = spec[key]
        scale = _SCALE.get(key, 1.0)
        size = int(np.prod(s.shape))
        low.append(np.full(size, np.min(s.minimum) * scale, dtype=np.float32))
        high.append(np.full(size, np.max(s.maximum) * scale, dtype=np.float32))
    return spaces.Box(np.concatenate(low), np.concatenate(high), dtype=np.float32)


def robot_action_space(env) -> spaces.Space:
    """One robot's action space: Discrete(3) or a Box of two wheel speeds (rad/s)."""
    if env.task.action_mode == "discrete":
        return spaces.Discrete(3)
    limit = np.float32(epuck.MAX_WHEEL_SPEED)
    return spaces.Box(-limit, limit, shape=(2,), dtype=np.float32)


def state_space(env) -> spaces.Box:
    """The Box of ``global_state`` vectors: cols*rows tile values in [0, 1], then 4 pose values per
    robot, then (with marks) cols*rows mark strengths in [0, 1]."""
    n_tiles = int(np.prod(env.task.layout.shape))
    marks = np.zeros(n_tiles if env.task.feature("marks") is not None else 0)
    low = np.concatenate([np.zeros(n_tiles), np.full(4 * env.n_robots, -1.0), marks]).astype(np.float32)
    return spaces.Box(low, np.ones_like(low), dtype=np.float32)


def global_state(env) -> np.ndarray:
    """The ground truth a centralised critic needs, as float32.

    First the tile states ``task.tile_states()`` flattened [ix, iy] (index ix * rows + iy) as
    TileState / 3: 1/3 dirty, 2/3 clean, 1 obstacle; then per robot x / (width / 2),
    y / (height / 2), sin(yaw), cos(yaw); then, with marks on the floor, every tile's mark strength
    / ``MarkConfig.strength`` (``Marks.grid()``), flattened the same way.
    """
    task = env.task
    poses = env.physics.robot_poses()
    half = np.array(task.layout.size) / 2
    pose_part = np.column_stack([poses[:, 0] / half[0], poses[:, 1] / half[1], np.sin(poses[:, 2]),
                                 np.cos(poses[:, 2])])
    tiles = task.tile_states().ravel() / float(TileState.OBSTACLE)
    parts = [tiles, pose_part.ravel()]
    marks = task.feature("marks")
    if marks is not None:
        parts.append(marks.grid()["strength"].ravel() / marks.config.strength)
    return np.clip(np.concatenate(parts), -1.0, 1.0).astype(np.float32)
