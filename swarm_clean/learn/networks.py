"""Features extractors for the robots' PPO policies: a CNN over the map patch, and a relational one.

Both read the flat observation vector every learner already uses (``flatten_observation``) and
split it back with the observation layout (``swarm_clean.task.observations.flat_entries``): the
``local_map`` patch becomes one one-hot channel per ``TileState``, any other entry shaped like the
patch ((2r+1, 2r+1) or (2r+1, 2r+1, C)) adds its own channel(s), and the rest (position,
heading, IR, the compass …) are the robot's scalars. Only the patch's size fixes the network, so a
policy trained on a small floor runs unchanged on a larger one with more robots.

- ``PatchCNNExtractor`` (``ppo.policy: cnn``): 3 x 3 convolutions (padding 1, ReLU) over the
  patch; the flattened feature map and the scalars go on to the actor and critic layers.
- ``RelationalExtractor`` (``ppo.policy: relational``, Zambaldi et al. 2018): the same CNN; each
  feature-map cell with its (dx, dy) offset, and one entity made from the scalars, is projected
  to ``width``; ``blocks`` rounds of multi-head dot-product attention, each followed by a shared
  2-layer MLP per entity (residuals and layer norms); max-pooling over the entities.

``policy_kwargs(ppo, layout)`` gives SB3 the extractor for a ``PPOConfig`` (``multi_encoder``'s
is ``swarm_clean.learn.encoders``'). LiDAR beams are not patch-shaped: they join the scalars.
"""

from __future__ import annotations

from typing import Sequence

import gymnasium
import numpy as np
import torch
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from torch import nn

from swarm_clean.learn import encoders
from swarm_clean.task.tilemaps import TileState

PATCH_KEY = "local_map"
N_TILE_STATES = len(TileState)

Layout = Sequence[tuple[str, tuple[int, ...], int]]


class ObservationSplit(nn.Module):
    """Splits flat observation vectors into the patch's channels (B, C, side, side) and the scalars (B, S)."""

    def __init__(self, observation_space: gymnasium.spaces.Box, layout: Layout):
        super().__init__()
        entries = {key: (tuple(shape), int(offset)) for key, shape, offset in layout}
        if PATCH_KEY not in entries:
            raise ValueError(f"the CNN and relational policies read the {PATCH_KEY!r} patch, which this "
                             f"observation lacks (it has {sorted(entries)}); use ppo.policy 'mlp'")
        patch_shape, patch_offset = entries[PATCH_KEY]
        if len(patch_shape) != 2 or patch_shape[0] != patch_shape[1]:
            raise ValueError(f"{PATCH_KEY} must be a square (2r+1, 2r+1) patch, got shape {patch_shape}")
        size = int(sum(np.prod(shape) for shape, _ in entries.values()))
        if observation_space.shape != (size,):
            raise ValueError(f"the observation layout describes {size} values, the observation space has "
                             f"shape {observation_space.shape}")
        self.side = patch_shape[0]
        # flatten_observation scales map states by a constant; the space's bound (the largest state) gives it back.
        self.map_scale = float(max(int(state) for state in TileState) / observation_space.high[patch_offset])
        self.patch_slice = slice(patch_offset, patch_offset + self.side ** 2)
        self.extra_patches, scalar_index = [], []
        for key, (shape, offset) in entries.items():
            if key == PATCH_KEY:
                continue
            length = int(np.prod(shape))
            if shape[:2] == patch_shape and len(shape) in (2, 3):
                self.extra_patches.append((slice(offset, offset + length), 1 if len(shape) == 2 else shape[2]))
            else:
                scalar_index.extend(range(offset, offset + length))
        self.register_buffer("scalar_index", torch.as_tensor(scalar_index, dtype=torch.long))
        self.channels = N_TILE_STATES + sum(c for _, c in self.extra_patches)
        self.n_scalars = len(scalar_index)

    def forward(self, observations: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(patch channels (B, C, side, side) indexed [dx, dy], scalars (B, S))."""
        batch, side = observations.shape[0], self.side
        states = torch.round(observations[:, self.patch_slice] * self.map_scale).long().clamp(0, N_TILE_STATES - 1)
        one_hot = nn.functional.one_hot(states, N_TILE_STATES).float()  # (B, side*side, states)
        channels = [one_hot.transpose(1, 2).reshape(batch, N_TILE_STATES, side, side)]
        for part, count in self.extra_patches:
            values = observations[:, part].reshape(batch, side, side, count)
            channels.append(values.permute(0, 3, 1, 2))
        return torch.cat(channels, dim=1), observations[:, self.scalar_index]


def conv_stack(in_channels: int, channels: Sequence[int]) -> nn.Sequential:
    """3 x 3 convolutions with padding 1 and ReLU: the feature map keeps the patch's cells."""
    layers, previous = [], in_channels
    for count in channels:
        layers += [nn.Conv2d(previous, count, kernel_size=3, padding=1), nn.ReLU()]
        previous = count
    return nn.Sequential(*layers)


class PatchCNNExtractor(BaseFeaturesExtractor):
    """A CNN over the map patch; features = flattened feature map and the robot's scalars."""

    def __init__(self, observation_space: gymnasium.spaces.Box, layout: Layout,
                 conv_channels: Sequence[int] = (16, 32)):
        split = ObservationSplit(observation_space, layout)
        super().__init__(observation_space, conv_channels[-1] * split.side ** 2 + split.n_scalars)
        self.split = split
        self.cnn = conv_stack(split.channels, conv_channels)

    def forward(self, observations: torch.Tensor) -> torch.Tensor:
        patch, scalars = self.split(observations)
        return torch.cat([self.cnn(patch).flatten(1), scalars], dim=1)


class AttentionBlock(nn.Module):
    """One MHDPA step over entities, then a shared 2-layer MLP per entity (residuals, layer norms)."""

    def __init__(self, width: int, heads: int):
        super().__init__()
        self.attention = nn.MultiheadAttention(width, heads, batch_first=True)
        self.norm_attention = nn.LayerNorm(width)
        self.mlp = nn.Sequential(nn.Linear(width, width), nn.ReLU(), nn.Linear(width, width))
        self.norm_mlp = nn.LayerNorm(width)

    def forward(self, entities: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(updated entities (B, E, width), attention weights (B, heads, E, E), rows = queries)."""
        attended, weights = self.attention(entities, entities, entities, need_weights=True,
                                           average_attn_weights=False)
        entities = self.norm_attention(entities + attended)
        return self.norm_mlp(entities + self.mlp(entities)), weights


class RelationalExtractor(BaseFeaturesExtractor):
    """The patch CNN's cells (with their (dx, dy)) and the robot's scalars as entities for self-attention.

    Entities are ordered as the patch's cells, [dx, dy] row-major (dx, dy from -r to r), then the
    robot's own entity last. With ``keep_attention`` set, ``attention`` holds the last forward
    pass's weights, (B, blocks, heads, E, E).
    """

    def __init__(self, observation_space: gymnasium.spaces.Box, layout: Layout,
                 conv_channels: Sequence[int] = (16, 32), blocks: int = 2, heads: int = 2, width: int = 64):
        super().__init__(observation_space, width)
        self.split = ObservationSplit(observation_space, layout)
        side = self.split.side
        self.cnn = conv_stack(self.split.channels, conv_channels)
        radius = (side - 1) // 2
        offsets = torch.arange(side, dtype=torch.float32) - radius
        dx, dy = torch.meshgrid(offsets, offsets, indexing="ij")
        self.register_buffer("cell_offsets", torch.stack([dx.flatten(), dy.flatten()], dim=1) / max(radius, 1))
        self.cell_projection = nn.Linear(conv_channels[-1] + 2, width)
        self.robot_projection = nn.Linear(self.split.n_scalars, width) if self.split.n_scalars else None
        self.blocks = nn.ModuleList(AttentionBlock(width, heads) for _ in range(blocks))
        self.keep_attention = False
        self.attention: torch.Tensor | None = None

    @property
    def n_entities(self) -> int:
        """Entities per robot: the patch's cells, plus one for the scalars when there are any."""
        return self.split.side ** 2 + (self.robot_projection is not None)

    def forward(self, observations: torch.Tensor) -> torch.Tensor:
        patch, scalars = self.split(observations)
        cells = self.cnn(patch).flatten(2).transpose(1, 2)  # (B, side*side, channels), [dx, dy] row-major
        offsets = self.cell_offsets.expand(cells.shape[0], -1, -1)
        entities = [self.cell_projection(torch.cat([cells, offsets], dim=2))]
        if self.robot_projection is not None:
            entities.append(self.robot_projection(scalars)[:, None])
        entities = torch.cat(entities, dim=1)
        weights = []
        for block in self.blocks:
            entities, block_weights = block(entities)
            weights.append(block_weights)
        if self.keep_attention:
            self.attention = torch.stack(weights, dim=1).detach()
        return entities.max(dim=1).values


def policy_kwargs(ppo, layout: Layout | None, actor_inputs: int | None = None) -> dict:
    """SB3 ``policy_kwargs`` for a ``PPOConfig``: its network type and the actor/critic layers.

    ``layout``: the observation layout (``flat_entries``), needed by "cnn" and "relational".
    ``actor_inputs``: with ``ppo.critic: central``, the observation's length (the vector's state follows it).
    """
    kwargs = dict(net_arch=dict(pi=list(ppo.net_arch), vf=list(ppo.critic_layers)), activation_fn=nn.ReLU)
    if ppo.policy == "mlp":
        return kwargs if actor_inputs is None else dict(kwargs, actor_inputs=int(actor_inputs))
    if layout is None:
        raise ValueError(f"ppo.policy={ppo.policy!r} needs the observation layout (swarm_clean.task.observations.flat_entries)")
    layout = [(str(key), tuple(int(n) for n in shape), int(offset)) for key, shape, offset in layout]
    if ppo.policy == "multi_encoder":
        return dict(kwargs, **encoders.policy_kwargs(ppo.policy, [(key, shape) for key, shape, _ in layout]))
    extractor_kwargs = dict(layout=layout, conv_channels=list(ppo.conv_channels))
    if ppo.policy == "cnn":
        return dict(kwargs, features_extractor_class=PatchCNNExtractor, features_extractor_kwargs=extractor_kwargs)
    relational = ppo.relational
    extractor_kwargs.update(blocks=relational.blocks, heads=relational.heads, width=relational.width)
    return dict(kwargs, features_extractor_class=RelationalExtractor, features_extractor_kwargs=extractor_kwargs)
