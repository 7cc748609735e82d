"""What a relational PPO team attends to: its attention weights over one episode, saved and drawn over the floor.

    record = record_episode("ppo:runs/relational", settings, seed=0)   # needs ppo.policy: relational
    save(record, "attention.npz")                                     # the arrays below
    plot(record, "attention.png")

Entities are the robot's map-patch cells, [dx, dy] row-major (``cell_offsets``), then its own
entity (its scalars) last. The arrays saved:

- ``attention``: (steps, robots, blocks, heads, E, E) float32, rows are queries (softmax over keys);
- ``tiles``: (steps, robots, 2) each robot's tile when it acted; ``local_maps``: (steps, robots,
  side, side) the patch it saw (TileState values);
- ``cell_offsets``: (side * side, 2) each cell entity's (dx, dy); ``obstacles``, ``initial_dirt``:
  (cols, rows) masks of the floor, indexed [ix, iy].

``LiveAttention`` keeps only each robot's latest weights, for ``swarm-clean render --attention``:
the tiles of every robot's patch tinted in its colour, more opaque the more attention its own
entity pays them at the step being acted.

The picture: the floor, with each tile shaded by the mean attention the robots' own entities
(last block, heads averaged) paid to it while it lay in a patch, the robots' paths, and per block
the mean attention of the robot entity over its patch, in the robot-centred (dx, dy) frame.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from swarm_clean.analysis.evaluate import load_fitted_team, run_episode
from swarm_clean.learn.networks import RelationalExtractor
from swarm_clean.sim.mjcf import robot_color
from swarm_clean.task.settings import EnvSettings

KEYS = ("attention", "tiles", "local_maps", "cell_offsets", "obstacles", "initial_dirt")


class _Wrapped:
    """One robot's PPO policy, wrapped: acts as it does, with its relational extractor at hand."""

    def __init__(self, policy, extractor: RelationalExtractor):
        self.policy = policy
        self.extractor = extractor
        self.action_mode = policy.action_mode
        self.observation = policy.observation

    def reset(self, robot_id: int, env_spec) -> None:
        self.policy.reset(robot_id, env_spec)


class _Recorder(_Wrapped):
    """Wraps one robot's PPO policy: acts as it does and keeps the attention of every step."""

    def __init__(self, policy, extractor: RelationalExtractor):
        super().__init__(policy, extractor)
        self.attention, self.tiles, self.local_maps = [], [], []

    def act(self, observation: dict) -> int:
        action = self.policy.act(observation)
        self.attention.append(self.extractor.attention[0].numpy())
        self.tiles.append(np.asarray(observation["tile"], dtype=np.int32))
        self.local_maps.append(np.asarray(observation["local_map"], dtype=np.int8))
        return action


class _Latest(_Wrapped):
    """Wraps one robot's PPO policy: acts as it does and keeps its own entity's attention over its patch cells."""

    def __init__(self, policy, extractor: RelationalExtractor):
        super().__init__(policy, extractor)
        self.tile: np.ndarray | None = None
        self.weights: np.ndarray | None = None  # (cells,): last block, heads averaged

    def reset(self, robot_id: int, env_spec) -> None:
        super().reset(robot_id, env_spec)
        self.tile = self.weights = None

    def act(self, observation: dict) -> int:
        action = self.policy.act(observation)
        cells = self.extractor.split.side ** 2
        self.weights = self.extractor.attention[0, -1, :, -1, :cells].mean(dim=0).numpy()
        self.tile = np.asarray(observation["tile"], dtype=np.int64)
        return action


class LiveAttention:
    """A relational team whose latest attention ``render`` draws on the floor (see the module doc).

    ``policies`` act as the team does; ``cells()`` gives the tints of the step being acted.
    ValueError when a robot's policy is not a relational PPO one.
    """

    MAX_ALPHA = 0.8  # the most-attended cell of a patch; the others in proportion
    MIN_ALPHA = 0.04  # fainter cells are not drawn

    def __init__(self, team):
        extractors = [relational_extractor(policy, robot) for robot, policy in enumerate(team)]
        self.policies = [_Latest(policy, extractor) for policy, extractor in zip(team, extractors)]
        for extractor in extractors:
            extractor.keep_attention = True
        side = extractors[0].split.side
        radius = (side - 1) // 2
        dx, dy = np.meshgrid(np.arange(side) - radius, np.arange(side) - radius, indexing="ij")
        self.cell_offsets = np.stack([dx.ravel(), dy.ravel()], axis=1)
        self.max_cells = len(team) * side * side

    def cells(self, shape: tuple[int, int]) -> list[tuple[int, int, tuple[float, float, float, float]]]:
        """(ix, iy, rgba) per patch cell on a (cols, rows) floor, each robot's in its colour, alpha by attention."""
        cols, rows = shape
        tints = []
        for robot, policy in enumerate(self.policies):
            if policy.weights is None:
                continue
            alpha = self.MAX_ALPHA * policy.weights / max(float(policy.weights.max()), 1e-12)
            rgb = robot_color(robot)[:3]
            for (dx, dy), a in zip(self.cell_offsets, alpha):
                ix, iy = int(policy.tile[0] + dx), int(policy.tile[1] + dy)
                if a >= self.MIN_ALPHA and 0 <= ix < cols and 0 <= iy < rows:
                    tints.append((ix, iy, (*rgb, float(a))))
        return tints

    def close(self) -> None:
        """Stops the extractors keeping attention."""
        for policy in self.policies:
            policy.extractor.keep_attention = False
            policy.extractor.attention = None


def relational_extractor(policy, robot: int) -> RelationalExtractor:
    """The RelationalExtractor of a PPO robot's network; ValueError for any other policy."""
    extractor = getattr(getattr(getattr(policy, "model", None), "policy", None), "features_extractor", None)
    if not isinstance(extractor, RelationalExtractor):
        raise ValueError(f"attention weights need PPO robots trained with ppo.policy 'relational'; robot {robot}'s "
                         f"policy is {type(policy).__name__} with {type(extractor).__name__ if extractor else 'no'} "
                         "features extractor")
    return extractor


def record_episode(spec: str, settings: EnvSettings, *, seed: int = 0, deterministic: bool = False) -> dict:
    """Plays one episode of the team ``spec`` on ``settings`` (seed ``seed``); returns the arrays of ``KEYS``."""
    settings, team = load_fitted_team(spec, settings, deterministic=deterministic)
    extractors = [relational_extractor(policy, robot) for robot, policy in enumerate(team)]
    recorders = [_Recorder(policy, extractor) for policy, extractor in zip(team, extractors)]
    env = settings.make_env(seed=seed)
    for extractor in extractors:
        extractor.keep_attention = True
    try:
        run_episode(env, recorders, seed=seed)
    finally:
        for extractor in extractors:
            extractor.keep_attention = False
            extractor.attention = None
    side = extractors[0].split.side
    radius = (side - 1) // 2
    dx, dy = np.meshgrid(np.arange(side) - radius, np.arange(side) - radius, indexing="ij")
    return {
        "attention": np.stack([np.stack(r.attention) for r in recorders], axis=1).astype(np.float32),
        "tiles": np.stack([np.stack(r.tiles) for r in recorders], axis=1),
        "local_maps": np.stack([np.stack(r.local_maps) for r in recorders], axis=1),
        "cell_offsets": np.stack([dx.ravel(), dy.ravel()], axis=1),
        "obstacles": env.task.layout.obstacle_mask(),
        "initial_dirt": env.task.layout.dirt_mask(),
    }


def save(record: dict, path: str | Path) -> Path:
    """Writes ``record`` as a compressed .npz; returns its path."""
    path = Path(path)
    if path.suffix != ".npz":
        raise ValueError(f"--attention={str(path)!r} must end in .npz")
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(path, **{key: record[key] for key in KEYS})
    return path


def load(path: str | Path) -> dict:
    """The arrays ``save`` wrote."""
    with np.load(path) as data:
        return {key: data[key] for key in KEYS}


def floor_attention(record: dict) -> np.ndarray:
    """(cols, rows) mean attention of the robots' own entities (last block, heads averaged) to each tile in view.

    Tiles never in a robot's patch are NaN.
    """
    obstacles, offsets = record["obstacles"], record["cell_offsets"]
    own = record["attention"][:, :, -1, :, -1, :len(offsets)].mean(axis=2)  # (steps, robots, cells)
    total, seen = np.zeros(obstacles.shape), np.zeros(obstacles.shape)
    cols, rows = obstacles.shape
    for step_tiles, step_weights in zip(record["tiles"], own):
        for tile, weights in zip(step_tiles, step_weights):
            x, y = tile[0] + offsets[:, 0], tile[1] + offsets[:, 1]
            on_grid = (x >= 0) & (x < cols) & (y >= 0) & (y < rows)
            np.add.at(total, (x[on_grid], y[on_grid]), weights[on_grid])
            np.add.at(seen, (x[on_grid], y[on_grid]), 1)
    with np.errstate(invalid="ignore"):
        return np.where(seen > 0, total / np.maximum(seen, 1), np.nan)


def patch_attention(record: dict) -> np.ndarray:
    """(blocks, side, side) the robot entity's mean attention over its patch cells, [dx, dy]."""
    offsets = record["cell_offsets"]
    side = int(round(np.sqrt(len(offsets))))
    own = record["attention"][:, :, :, :, -1, :len(offsets)].mean(axis=(0, 1, 3))  # (blocks, cells)
    return own.reshape(-1, side, side)


def plot(record: dict, path: str | Path) -> Path:
    """Draws the floor-attention map with the robots' paths, and the patch attention of each block, as a PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    patches = patch_attention(record)
    blocks = len(patches)
    figure, axes = plt.subplots(1, 1 + blocks, figsize=(5 + 3.2 * blocks, 4.6),
                                gridspec_kw={"width_ratios": [1.6] + [1] * blocks})
    floor = np.ma.masked_invalid(floor_attention(record))
    image = axes[0].imshow(floor.T, origin="lower", cmap="viridis")
    obstacles = np.ma.masked_where(~record["obstacles"], record["obstacles"].astype(float))
    axes[0].imshow(obstacles.T, origin="lower", cmap="Greys", vmin=0, vmax=1.3)
    for robot in range(record["tiles"].shape[1]):
        path_tiles = record["tiles"][:, robot]
        axes[0].plot(path_tiles[:, 0], path_tiles[:, 1], lw=1, alpha=0.8, label=f"robot {robot}")
    axes[0].set_title("attention of each robot's own entity\nto the tiles in its patch (last block)")
    axes[0].set_xlabel("ix")
    axes[0].set_ylabel("iy")
    axes[0].legend(fontsize="x-small", loc="upper right")
    figure.colorbar(image, ax=axes[0], fraction=0.046)
    radius = (patches.shape[1] - 1) // 2
    for block, axis in enumerate(axes[1:]):
        shown = axis.imshow(patches[block].T, origin="lower", cmap="magma",
                            extent=(-radius - 0.5, radius + 0.5, -radius - 0.5, radius + 0.5))
        axis.plot(0, 0, "c+", ms=12)
        axis.set_title(f"block {block + 1}: robot entity -> patch\n(mean over steps, robots, heads)")
        axis.set_xlabel("dx (tiles)")
        axis.set_ylabel("dy (tiles)")
        figure.colorbar(shown, ax=axis, fraction=0.046)
    steps, robots = record["tiles"].shape[:2]
    figure.suptitle(f"{robots} robot(s), {steps} steps; each query's weights sum to 1 over the patch cells "
                    "and the robot's own entity")
    figure.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=110)
    plt.close(figure)
    return path
