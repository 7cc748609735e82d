"""The feature interface: an optional part adds observations, named rewards and stats, and is seeded."""

import numpy as np
import pytest
from dm_env import specs

import swarm_clean as sc
from swarm_clean import FORWARD, TURN_LEFT


class Beacon(sc.Feature):
    """A test feature: a noisy reading per robot, a reward for standing on tile (3, 2), a step counter."""

    name = "beacon"
    components = ("on_beacon",)
    stream = 7

    def __init__(self):
        self.random = np.random.RandomState()

    def episode_start(self, task, physics):
        self.steps = 0

    def after_motion(self, task, physics):
        self.steps += 1

    def observation_spec(self, task):
        return {"beacon": specs.Array((1,), np.float64, name="beacon")}

    def observe(self, task, physics, robot):
        return {"beacon": self.random.normal(size=1)}

    def reward(self, task, events):
        return {"on_beacon": [1.0 if tile == (3, 2) else 0.0 for tile in task.tile_list]}

    def stats(self):
        return {"steps": self.steps}

    def reseed(self, seed):
        self.random = np.random.RandomState(np.random.SeedSequence(seed).generate_state(1))


def _env(seed=0):
    return sc.make_env(sc.ArenaSpec(rows=5, cols=5, dirt=[(0, 4)], obstacles="none"), 1, start_poses=[(2, 2, 0)],
                       features=[Beacon()], seed=seed)


def test_a_feature_adds_its_observation_reward_component_and_stats():
    env = _env()
    first = env.reset()
    assert "beacon" in first.observation[0] and "beacon" in env.observation_spec()[0]
    timestep = env.step([FORWARD])
    assert env.task.last_components["on_beacon"].tolist() == [1.0]
    assert timestep.reward[0] == pytest.approx(-0.1 + 0.2 + 1.0)
    env.step([TURN_LEFT])
    stats = env.task.stats()
    assert stats["reward_components"]["on_beacon"] == [2.0]
    assert stats["beacon"] == {"steps": 2}
    assert stats["reward_per_robot"][0] == pytest.approx(sum(v[0] for v in stats["reward_components"].values()))


def test_reseed_restarts_every_stream_the_same_way():
    env = _env(seed=5)
    a = [env.reset().observation[0]["beacon"][0]] + [env.step([TURN_LEFT]).observation[0]["proximity"][0]]
    env.task.reseed(5)
    b = [env.reset().observation[0]["beacon"][0]] + [env.step([TURN_LEFT]).observation[0]["proximity"][0]]
    assert a == b
    assert _env(seed=6).reset().observation[0]["beacon"][0] != a[0]


def test_episode_stats_is_a_frozen_record_matching_stats():
    env = _env()
    env.reset()
    env.step([FORWARD])
    record = env.task.episode_stats()
    assert record.as_dict() == env.task.stats()
    assert record.cleaned_fraction == 0.0 and record.dirty_remaining == 1
    with pytest.raises(AttributeError):
        record.steps = 3


def test_features_must_be_feature_instances():
    with pytest.raises(ValueError, match="Feature instances"):
        sc.make_env(features=[object()])
