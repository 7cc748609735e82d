"""experiments/bench_train.py's replay: the bare env stepping the very actions training chose."""

import tempfile

import numpy as np
import pytest

from swarm_clean.learn.config import TrainConfig
from swarm_clean.learn.loop import LockstepArenas
from swarm_clean.learn.train import train
from swarm_clean.maps.arena import ArenaSpec


def test_the_replay_steps_the_training_episodes_again_on_the_same_trajectories(monkeypatch, experiment_script):
    bench = experiment_script("bench_train")
    monkeypatch.setattr(LockstepArenas, "start", LockstepArenas.start)  # undone after the test
    monkeypatch.setattr(LockstepArenas, "step", LockstepArenas.step)
    played = bench.record_actions()
    # The floor is clean before the step cap in some episodes, so episodes end where training ended them.
    config = TrainConfig(name="replay", robots=2, arena=ArenaSpec(rows=3, cols=3, dirt=[(1, 1)], obstacles="none"),
                         steps=40, episodes=3, checkpoint_every=3)
    with tempfile.TemporaryDirectory() as out:
        summary = train(config, out, progress=False)
    assert sorted(played) == [1, 2, 3]
    assert any(len(actions) < config.steps for actions in played.values()), "no episode ended before the cap"
    assert sum(len(actions) for actions in played.values()) == summary["env_steps"]
    assert all(action.shape == (2,) for actions in played.values() for action in actions)
    assert bench.replay(config, played)["env_steps"] == summary["env_steps"]
    played[2] = played[2][:-1] + [np.array([1, 1])] * 41  # other actions: the episode ends elsewhere
    with pytest.raises(RuntimeError, match="episode 2"):
        bench.replay(config, played)
