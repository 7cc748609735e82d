"""What a learner reads: a robot's observation dict as a scaled float32 vector, its spaces, and the global state.

``flatten_observation`` concatenates the observation's entries in the observation's own order
(the observation mode's, then each feature's in the task's order), each flattened and multiplied
by the scale its owner declared (``ObservationEntry``, see ``swarm_clean.task.entries``): the
local mode's position (m), heading, IR and local map patch; the paper mode's grid position; then
the compass, the battery (battery, base offset, docked), the LiDAR beams, the marks' strength
patch and any entry of your own Feature. Entries declared ``flat=False`` stay out: the integer
tile repeats the position, the private map grows with the arena (the patch carries what the
robot knows around it), and who wrote a mark and the tile it names. A key nobody declared is a
ValueError, never silently dropped.
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

from swarm_clean.core import epuck
from swarm_clean.task.entries import entry
from swarm_clean.task.observing import OBSERVATIONS  # noqa: F401  (declares the modes' entries)
from swarm_clean.task.tilemaps import TileState


def flatten_observation(observation: dict) -> np.ndarray:
    """One robot's observation dict as a float32 vector (IR and map values scaled to [0, 1])."""
    parts = []
    for key, value in observation.items():
        declared = entry(key)
        if declared.flat:
            parts.append(np.asarray(value, dtype=np.float32).ravel() * declared.scale)
    return np.concatenate(parts)


def flat_entries(observation_spec) -> list[tuple[str, tuple[int, ...], int]]:
    """(key, shape, offset) of each entry of ``flatten_observation``'s vector, in order, for one robot's spec dict."""
    layout, offset = [], 0
    for key, spec in observation_spec.items():
        if entry(key).flat:
            shape = tuple(int(n) for n in spec.shape)
            layout.append((key, shape, offset))
            offset += int(np.prod(shape))
    return layout


def flat_observation_space(env) -> spaces.Box:
    """The Box space of ``flatten_observation`` vectors for one robot of ``env``."""
    low, high = [], []
    for key, spec in env.observation_spec()[0].items():
        declared = entry(key)
        if not declared.flat:
            continue
        size = int(np.prod(spec.shape))
        low.append(np.full(size, np.min(spec.minimum) * declared.scale, dtype=np.float32))
        high.append(np.full(size, np.max(spec.maximum) * declared.scale, dtype=np.float32))
    return spaces.Box(np.concatenate(low), np.concatenate(high), dtype=np.float32)


def robot_action_space(env) -> spaces.Space:
    """One robot's action space: Discrete(3) or a Box of two wheel speeds (rad/s)."""
    if env.task.action_mode == "discrete":
        return spaces.Discrete(3)
    limit = np.float32(epuck.MAX_WHEEL_SPEED)
    return spaces.Box(-limit, limit, shape=(2,), dtype=np.float32)


def state_space(env) -> spaces.Box:
    """The Box of ``global_state`` vectors: cols*rows tile values in [0, 1], then 4 pose values per
    robot, then the features' parts in [0, 1] (with marks: cols*rows mark strengths)."""
    n_tiles = int(np.prod(env.task.layout.shape))
    features = np.zeros(sum(part.size for part in _feature_states(env.task)))
    low = np.concatenate([np.zeros(n_tiles), np.full(4 * env.n_robots, -1.0), features]).astype(np.float32)
    return spaces.Box(low, np.ones_like(low), dtype=np.float32)


def global_state(env) -> np.ndarray:
    """The ground truth a centralised critic needs, as float32.

    First the tile states ``task.tile_states()`` flattened [ix, iy] (index ix * rows + iy) as
    TileState / 3: 1/3 dirty, 2/3 clean, 1 obstacle; then per robot x / (width / 2),
    y / (height / 2), sin(yaw), cos(yaw); then each feature's ``Feature.global_state``: with marks
    on the floor, every tile's mark strength / ``MarkConfig.strength``, flattened the same way.
    """
    task = env.task
    poses = env.physics.robot_poses()
    half = np.array(task.layout.size) / 2
    pose_part = np.column_stack([poses[:, 0] / half[0], poses[:, 1] / half[1], np.sin(poses[:, 2]),
                                 np.cos(poses[:, 2])])
    tiles = task.tile_states().ravel() / float(TileState.OBSTACLE)
    parts = [tiles, pose_part.ravel(), *_feature_states(task)]
    return np.clip(np.concatenate(parts), -1.0, 1.0).astype(np.float32)


def _feature_states(task) -> list[np.ndarray]:
    parts = (feature.global_state(task) for feature in task.features)
    return [part for part in parts if part is not None]


def flatten_batch(observation: dict) -> np.ndarray:
    """A batch's observation dict of (B, n, ...) arrays as (B, n, D) float32, ``flatten_observation``'s vector per robot."""
    parts = []
    for key, value in observation.items():
        declared = entry(key)
        if declared.flat:
            value = np.asarray(value)
            parts.append(value.reshape(value.shape[:2] + (-1,)).astype(np.float32) * np.float32(declared.scale))
    return np.concatenate(parts, axis=2)
