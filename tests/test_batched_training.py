"""Batched training on the tile backend: n_envs arenas in one batch learn exactly as the same envs stepped one by one."""

import subprocess
import sys
import zipfile

import numpy as np
import pytest

from swarm_clean.learn import loop
from swarm_clean.learn.config import PPOConfig, TrainConfig
from swarm_clean.learn.train import train
from swarm_clean.maps.arena import ArenaSpec
from swarm_clean.runs.folder import RunDir


def tiles_config(**changes):
    values = dict(name="tiles", robots=2, arena=ArenaSpec(rows=4, cols=4, dirt=0.5, obstacles=1, seed=1), steps=12,
                  episodes=6, n_envs=3, backend="tiles", update="episode", checkpoint_every=3,
                  ppo=PPOConfig(n_epochs=2, batch_size=8))
    values.update(changes)
    return TrainConfig(**values)


def _comparable(rows):
    return [{k: v for k, v in r.items() if k != "wall_time"} for r in rows]


def _weights(folder):
    run = RunDir(folder)
    out = []
    for path in sorted(run.latest_checkpoint().glob("robot_*.zip")):
        with zipfile.ZipFile(path) as archive:
            out.append({name: archive.read(name) for name in archive.namelist() if name.endswith(".pth")})
    return out


@pytest.mark.parametrize("changes", [{}, {"update": "every:5"}, {"update": "step", "ppo": PPOConfig(n_epochs=1)},
                                     {"sharing": "shared"}, {"robots": 1, "n_envs": 4, "episodes": 8}])
def test_a_batch_learns_update_for_update_as_its_arenas_stepped_one_by_one(tmp_path, monkeypatch, changes):
    config = tiles_config(**changes)
    train(config, tmp_path / "batched", progress=False)
    monkeypatch.setattr("swarm_clean.learn.train.BatchArenas", loop.LockstepArenas)  # B single tile envs
    train(config, tmp_path / "one_by_one", progress=False)
    batched, one_by_one = RunDir(tmp_path / "batched").read_metrics(), RunDir(tmp_path / "one_by_one").read_metrics()
    assert len(batched) == config.episodes * config.robots
    assert _comparable(batched) == _comparable(one_by_one)
    assert _weights(tmp_path / "batched") == _weights(tmp_path / "one_by_one")


@pytest.mark.parametrize("changes", [{}, {"ppo": PPOConfig(n_epochs=2, batch_size=8, normalize_reward=True),
                                          "update": "every:5", "sharing": "shared"}])
def test_a_batched_run_resumes_exactly(tmp_path, changes):
    train(tiles_config(**changes), tmp_path / "straight", progress=False)
    train(tiles_config(episodes=3, **changes), tmp_path / "resumed", progress=False)
    train(tiles_config(**changes), tmp_path / "resumed", resume=True, progress=False)
    assert _comparable(RunDir(tmp_path / "resumed").read_metrics()) == \
        _comparable(RunDir(tmp_path / "straight").read_metrics())
    assert _weights(tmp_path / "resumed") == _weights(tmp_path / "straight")


def test_a_batched_run_resumes_exactly_after_sigkill(tmp_path):
    out = tmp_path / "killed"
    script = ("import sys; from tests.test_batched_training import tiles_config; from swarm_clean.learn.train import "
              "train; train(tiles_config(episodes=60, checkpoint_every=3), sys.argv[1], progress=False, resume="
              "len(sys.argv) > 2)")
    child = subprocess.Popen([sys.executable, "-c", script, str(out)])
    run = RunDir(out)
    while child.poll() is None and not (run.checkpoints_dir.is_dir() and len(run.checkpoints()) >= 2):
        pass
    child.kill()
    child.wait()
    subprocess.run([sys.executable, "-c", script, str(out), "resume"], check=True)
    train(tiles_config(episodes=60, checkpoint_every=3), tmp_path / "straight", progress=False)
    assert _comparable(run.read_metrics()) == _comparable(RunDir(tmp_path / "straight").read_metrics())
    assert _weights(out) == _weights(tmp_path / "straight")


def test_a_tile_trained_team_drives_in_the_physics(tmp_path):
    from swarm_clean.analysis.evaluate import evaluate
    from swarm_clean.task.settings import EnvSettings

    train(tiles_config(episodes=3), tmp_path / "run", progress=False)
    settings = EnvSettings(arena=tiles_config().arena, n_robots=2, max_steps=12, backend="physics")
    result = evaluate(f"ppo:{tmp_path / 'run'}", settings=settings, episodes=2, seed=7)
    assert len(result.episodes) == 2 and result.settings.backend == "physics"
    assert all(episode.stats["steps"] <= 12 for episode in result.episodes)


def test_batched_tile_runs_refuse_what_they_cannot_play():
    with pytest.raises(ValueError, match="n_envs"):
        TrainConfig(n_envs=65, backend="physics")
    assert TrainConfig(n_envs=4096, backend="tiles").n_envs == 4096
    with pytest.raises(ValueError, match="torch_threads"):
        TrainConfig(torch_threads=0)


def test_shared_and_independent_act_alike_for_the_same_weights():
    from swarm_clean.learn.acting import TeamActor
    from swarm_clean.learn.learner import create_learners

    shared = create_learners(tiles_config(sharing="shared"))
    independent = create_learners(tiles_config(sharing="independent"))
    for learner in independent:
        learner.model.policy.load_state_dict(shared[0].model.policy.state_dict())
    observations = np.random.default_rng(0).random((2, 5, shared[0].model.observation_space.shape[0]),
                                                   dtype=np.float32)
    np.random.seed(3)
    a = TeamActor([learner.model.policy for learner in shared]).act(observations)
    np.random.seed(3)
    b = TeamActor([learner.model.policy for learner in independent]).act(observations)
    for x, y in zip(a, b):
        np.testing.assert_allclose(x, y, rtol=1e-6)
    assert np.array_equal(a[0], b[0])


def test_ctrl_c_in_a_batched_round_keeps_the_finished_rounds_and_resume_is_exact(tmp_path, monkeypatch):
    from swarm_clean.learn.loop import play_round

    calls = []

    def interrupted_in_round_2(*args, **kwargs):
        calls.append(1)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return play_round(*args, **kwargs)

    monkeypatch.setattr("swarm_clean.learn.train.play_round", interrupted_in_round_2)
    out = tmp_path / "run"
    with pytest.raises(KeyboardInterrupt):
        train(tiles_config(checkpoint_every=100), out, progress=False)
    run = RunDir(out)
    assert run.latest_checkpoint().name == "episode_000003"  # the first round of 3 arenas, finished
    assert [r["episode"] for r in run.read_metrics() if r["robot"] == 0] == [1, 2, 3]
    monkeypatch.setattr("swarm_clean.learn.train.play_round", play_round)
    train(tiles_config(checkpoint_every=100), out, resume=True, progress=False)
    train(tiles_config(checkpoint_every=100), tmp_path / "straight", progress=False)
    assert _comparable(run.read_metrics()) == _comparable(RunDir(tmp_path / "straight").read_metrics())
    assert _weights(out) == _weights(tmp_path / "straight")


@pytest.mark.parametrize("changes", [{}, {"update": "every:5", "update_min": 20}, {"robots": 3},
                                     {"ppo": PPOConfig(n_epochs=2, batch_size=8, target_kl=0.01)}])
def test_learners_updated_in_threads_learn_what_they_learn_one_by_one(tmp_path, changes):
    train(tiles_config(**changes), tmp_path / "one_by_one", progress=False)
    train(tiles_config(update_threads=2, **changes), tmp_path / "threads", progress=False)
    assert _comparable(RunDir(tmp_path / "threads").read_metrics()) == \
        _comparable(RunDir(tmp_path / "one_by_one").read_metrics())
    assert _weights(tmp_path / "threads") == _weights(tmp_path / "one_by_one")
