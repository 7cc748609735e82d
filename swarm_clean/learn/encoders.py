"""The multi-encoder features extractor (the seed's chapter 4): one encoder per kind of observation.

The adapters flatten a robot's observation into one vector (``swarm_clean.task.observations.flatten_observation``); this
SB3 features extractor cuts it back into its parts and encodes each with a network that fits it:

- ``local_map`` (the (2r+1) x (2r+1) private-map patch): a 2-D CNN (two 3 x 3 convolutions, 16
  and 32 channels, then a linear layer to 64);
- ``lidar`` (the beams): a 1-D CNN with circular padding (the ring has no ends), 16 and 32
  channels, then a linear layer to 64;
- everything else (position, heading, IR, battery, base offset, docked, compass): an MLP to 64.

The codes are concatenated and fused by a linear layer + ReLU into ``features_dim`` (128)
features, which PPO's actor and critic trunks (``ppo.net_arch``, 2 x 128) take as their input.
``ppo.policy: multi_encoder`` selects it; ``mlp`` (the default) keeps SB3's flat MLP.
"""

from __future__ import annotations

from typing import Sequence

import gymnasium
import numpy as np
import torch
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from torch import nn

from swarm_clean.task.observations import flat_entries

POLICIES = ("mlp", "multi_encoder")
_CODE = 64


def flat_segments(observation_spec) -> list[tuple[str, tuple[int, ...]]]:
    """(key, shape) of each part of a flattened observation, in ``flatten_observation``'s order."""
    return [(key, shape) for key, shape, _ in flat_entries(observation_spec)]


class MultiEncoderExtractor(BaseFeaturesExtractor):
    """Map patch -> 2-D CNN, LiDAR -> 1-D CNN, the rest -> MLP, fused into ``features_dim`` features."""

    def __init__(self, observation_space: gymnasium.spaces.Box, segments: Sequence[Sequence],
                 features_dim: int = 128):
        super().__init__(observation_space, features_dim)
        segments = [(str(key), tuple(int(n) for n in shape)) for key, shape in segments]
        sizes = [int(np.prod(shape)) for _, shape in segments]
        if sum(sizes) != int(np.prod(observation_space.shape)):
            raise ValueError(f"segments {segments} add up to {sum(sizes)} values; the observation has "
                             f"{int(np.prod(observation_space.shape))}: build them with flat_segments(env spec)")
        self.segments = segments
        offsets = np.cumsum([0] + sizes)
        self._slices = {key: (int(a), int(b)) for (key, _), a, b in zip(segments, offsets[:-1], offsets[1:])}
        shapes = dict(segments)
        self._rest = [self._slices[key] for key, _ in segments if key not in ("local_map", "lidar")]
        codes = 0
        self.patch = self.beams = None
        if "local_map" in shapes:
            side = shapes["local_map"]
            self._patch_shape = (1,) + side
            self.patch = nn.Sequential(
                nn.Conv2d(1, 16, 3, padding=1), nn.ReLU(), nn.Conv2d(16, 32, 3, padding=1), nn.ReLU(),
                nn.Flatten(), nn.Linear(32 * side[0] * side[1], _CODE), nn.ReLU())
            codes += _CODE
        if "lidar" in shapes:
            beams = shapes["lidar"][0]
            self.beams = nn.Sequential(
                nn.Conv1d(1, 16, 5, padding=2, padding_mode="circular"), nn.ReLU(),
                nn.Conv1d(16, 32, 5, stride=2, padding=2, padding_mode="circular"), nn.ReLU(),
                nn.Flatten(), nn.Linear(32 * ((beams + 1) // 2), _CODE), nn.ReLU())
            codes += _CODE
        rest = sum(b - a for a, b in self._rest)
        self.scalars = nn.Sequential(nn.Linear(rest, _CODE), nn.ReLU()) if rest else None
        codes += _CODE if rest else 0
        self.fuse = nn.Sequential(nn.Linear(codes, features_dim), nn.ReLU())

    def forward(self, observations: torch.Tensor) -> torch.Tensor:
        """(batch, features_dim) features of (batch, n) flat observations."""
        codes = []
        if self.patch is not None:
            a, b = self._slices["local_map"]
            codes.append(self.patch(observations[:, a:b].reshape((-1,) + self._patch_shape)))
        if self.beams is not None:
            a, b = self._slices["lidar"]
            codes.append(self.beams(observations[:, a:b].unsqueeze(1)))
        if self.scalars is not None:
            codes.append(self.scalars(torch.cat([observations[:, a:b] for a, b in self._rest], dim=1)))
        return self.fuse(torch.cat(codes, dim=1))


def policy_kwargs(policy: str, segments) -> dict:
    """The extra SB3 ``policy_kwargs`` of ``ppo.policy``: none for "mlp", the extractor for "multi_encoder"."""
    if policy not in POLICIES:
        raise ValueError(f"ppo.policy={policy!r} is not one of {list(POLICIES)}")
    if policy == "mlp":
        return {}
    return dict(features_extractor_class=MultiEncoderExtractor,
                features_extractor_kwargs=dict(segments=[(key, list(shape)) for key, shape in segments]))
