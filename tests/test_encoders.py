"""The multi-encoder extractor reads each part of a robot's observation with its own network, and trains."""

import numpy as np
import pytest
import torch

import swarm_clean as sc
from swarm_clean.learn import encoders
from swarm_clean.learn.config import TrainConfig
from swarm_clean.learn.learner import create_learners
from swarm_clean.learn.train import train
from swarm_clean.maps import rooms
from swarm_clean.task.observations import flat_observation_space, flatten_observation


def _vacuum_env():
    return sc.make_env(rooms.generate(2, 0), 1, battery=sc.BatteryConfig(), lidar=sc.LidarConfig(beams=36),
                       patch_radius=5, seed=0)


def test_segments_follow_the_flat_layout():
    env = _vacuum_env()
    segments = dict(encoders.flat_segments(env.observation_spec()[0]))
    assert segments["local_map"] == (11, 11) and segments["lidar"] == (36,) and segments["battery"] == (1,)
    flat = flatten_observation(env.reset().observation[0])
    assert flat.size == sum(int(np.prod(shape)) for shape in segments.values())


def test_each_encoder_sees_only_its_part():
    env = _vacuum_env()
    space = flat_observation_space(env)
    segments = encoders.flat_segments(env.observation_spec()[0])
    extractor = encoders.MultiEncoderExtractor(space, segments)
    flat = torch.as_tensor(flatten_observation(env.reset().observation[0]))[None]
    features = extractor(flat)
    assert features.shape == (1, 128)
    starts = dict(zip([k for k, _ in segments], np.cumsum([0] + [int(np.prod(s)) for _, s in segments])))
    for key, size in (("lidar", 36), ("local_map", 121)):
        changed = flat.clone()
        changed[0, starts[key]:starts[key] + size] = 0.0
        with torch.no_grad():
            assert not torch.allclose(extractor(changed), extractor(flat)), key
    with pytest.raises(ValueError, match="flat_segments"):
        encoders.MultiEncoderExtractor(space, segments[:-1])


def test_a_multi_encoder_vacuum_run_trains(tmp_path):
    config = TrainConfig.from_dict({
        "name": "vacuum_smoke", "robots": 1, "arena": rooms.generate(1, 0).to_dict(), "steps": 24, "episodes": 2,
        "reward": sc.RewardConfig.vacuum().__dict__, "battery": {"capacity": 1.0}, "lidar": {"beams": 36},
        "patch_radius": 5, "ppo": {"policy": "multi_encoder", "batch_size": 8, "n_epochs": 1}, "checkpoint_every": 2})
    learner = create_learners(config)[0]
    assert isinstance(learner.model.policy.features_extractor, encoders.MultiEncoderExtractor)
    summary = train(config, tmp_path / "run", progress=False)
    assert summary is not None and (tmp_path / "run").is_dir()
    assert TrainConfig.from_dict(config.to_dict()) == config


def test_unknown_policy_is_refused():
    with pytest.raises(ValueError, match="multi_encoder"):
        TrainConfig.from_dict({"ppo": {"policy": "transformer"}})
