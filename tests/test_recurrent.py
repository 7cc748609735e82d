"""experiments/recurrent.py: RecurrentPPO on tiles at a toy size, and its policy in the physics."""

import json
import subprocess
import sys

import numpy as np
import pytest
import torch

pytest.importorskip("sb3_contrib")

TOY = ["--seeds", "1", "--timesteps", "64", "--n-arenas", "2", "--n-steps", "16", "--lstm-hidden", "8",
       "--floor", "5x5", "--max-steps", "12", "--eval-episodes", "2"]


def _run(out, *extra):
    """The script as a user runs it."""
    return subprocess.run([sys.executable, "experiments/recurrent.py", *TOY, "--out", str(out), *extra],
                          check=False, capture_output=True, text=True, timeout=300)


@pytest.fixture(scope="module")
def recurrent(experiment_script):
    return experiment_script("recurrent")


@pytest.fixture(scope="module")
def toy_model(recurrent, tmp_path_factory):
    """An untrained RecurrentPPO on the toy floor's observation (its weights are random but seeded)."""
    from sb3_contrib import RecurrentPPO

    from swarm_clean.interfaces.vector import sb3_vec_env

    learner = recurrent.learner_settings("5x5", 12)
    env = sb3_vec_env(learner.arena, learner.robots, n_arenas=1, seed=0, **recurrent.vec_options(learner))
    model = RecurrentPPO("MlpLstmPolicy", env, n_steps=4, batch_size=8, seed=0, device="cpu",
                         policy_kwargs={"lstm_hidden_size": 8})
    path = tmp_path_factory.mktemp("recurrent") / "model.zip"
    model.save(path)
    env.close()
    return path


def _toy_env(recurrent, seed, **changes):
    learner = recurrent.learner_settings("5x5", 12)
    settings = recurrent.judge_settings(learner).replace(observation="portable", **changes)
    return settings.make_env(seed=seed)


def _spec(env, seed):
    from swarm_clean.policies.base import EnvSpec

    return EnvSpec.from_env(env, seed=seed)


def test_the_same_seed_gives_the_same_model_and_evaluation_and_a_finished_seed_is_skipped(tmp_path, recurrent):
    first = _run(tmp_path / "a")
    assert first.returncode == 0, first.stderr
    seed = tmp_path / "a" / "seed_1"
    for name in ("model.zip", "progress.csv", "metrics.csv", "evaluation.json", "timing.json", "config.json"):
        assert (seed / name).exists(), name
    evaluation = json.loads((seed / "evaluation.json").read_text())
    assert [e["seed"] for e in evaluation["episodes"]] == [5000, 5001]  # the unseen evaluation seeds
    assert evaluation["backend"] == "physics"  # trained on tiles, judged in MuJoCo
    assert all(e["steps"] <= 12 for e in evaluation["episodes"])
    timing = json.loads((seed / "timing.json").read_text())
    assert timing["timesteps"] >= 64 and len(timing["load_before"]) == 3

    again = _run(tmp_path / "b")  # the same seed in another folder: the same weights, the same figures
    assert again.returncode == 0, again.stderr
    weights = [recurrent.load_model(folder / "seed_1" / "model.zip").policy.state_dict() for folder in
               (tmp_path / "a", tmp_path / "b")]
    assert weights[0].keys() == weights[1].keys()
    assert all(torch.equal(weights[0][key], weights[1][key]) for key in weights[0])
    repeated = json.loads((tmp_path / "b" / "seed_1" / "evaluation.json").read_text())
    assert repeated["episodes"] == evaluation["episodes"] and repeated["team"] == evaluation["team"]

    other = _run(tmp_path / "c", "--seeds", "2")  # seed 2 is another model
    assert other.returncode == 0, other.stderr
    weights_2 = recurrent.load_model(tmp_path / "c" / "seed_2" / "model.zip").policy.state_dict()
    assert not all(torch.equal(weights[0][key], weights_2[key]) for key in weights_2)

    modified = (seed / "model.zip").stat().st_mtime_ns
    skipped = _run(tmp_path / "a")
    assert skipped.returncode == 0, skipped.stderr
    assert "seed 1: finished, skipped" in skipped.stdout
    assert (seed / "model.zip").stat().st_mtime_ns == modified


def test_the_control_without_memory_is_sb3s_own_ppo_judged_in_the_physics(tmp_path):
    from stable_baselines3 import PPO

    done = _run(tmp_path, "--lstm-hidden", "0")
    assert done.returncode == 0, done.stderr
    model = PPO.load(tmp_path / "seed_1" / "model.zip", device="cpu")
    assert not any("lstm" in name for name in model.policy.state_dict())
    evaluation = json.loads((tmp_path / "seed_1" / "evaluation.json").read_text())
    assert evaluation["backend"] == "physics" and [e["seed"] for e in evaluation["episodes"]] == [5000, 5001]


def test_each_robot_keeps_its_own_lstm_state(recurrent, toy_model):
    env = _toy_env(recurrent, seed=3)
    timestep = env.reset()
    spec = _spec(env, 3)
    robots = [recurrent.RecurrentRobot(toy_model) for _ in range(2)]
    alone = recurrent.RecurrentRobot(toy_model)
    for robot, policy in enumerate(robots):
        policy.reset(robot, spec)
    alone.reset(0, spec)
    assert robots[0].model is robots[1].model  # one network ...
    zero = [s.clone() for s in robots[0].state]
    observations = timestep.observation
    for _ in range(3):
        robots[0].act(observations[0])
        robots[1].act(observations[1])
        alone.act(observations[0])
    # ... two states: robot 0's is what it is without robot 1 acting beside it, and robot 1's differs
    assert all(torch.equal(a, b) for a, b in zip(robots[0].state, alone.state))
    assert not all(torch.equal(a, b) for a, b in zip(robots[0].state, robots[1].state))
    assert not all(torch.equal(a, b) for a, b in zip(robots[0].state, zero))  # acting moved it


def test_the_state_carries_memory_and_an_episode_start_resets_it(recurrent, toy_model):
    env = _toy_env(recurrent, seed=4)
    observations = env.reset().observation
    spec = _spec(env, 4)
    robot = recurrent.RecurrentRobot(toy_model)
    robot.reset(0, spec)
    robot.act(observations[0])
    after_first = [s.clone() for s in robot.state]
    robot.act(observations[0])  # the same input again: the state moves on, it is not a function of the input
    assert not all(torch.equal(a, b) for a, b in zip(robot.state, after_first))

    robot.reset(0, spec)
    assert all(not s.any() for s in robot.state) and robot.episode_start
    robot.act(observations[0])  # after a reset: as if the episode had just begun
    assert all(torch.equal(a, b) for a, b in zip(robot.state, after_first))


def test_the_team_acts_in_the_physics_and_an_episode_replays_exactly(recurrent, toy_model):
    from swarm_clean.analysis.evaluate import run_episode

    team = [recurrent.RecurrentRobot(toy_model) for _ in range(2)]
    first = run_episode(_toy_env(recurrent, seed=7), team, seed=7)
    assert first.steps == 12  # the untrained team does not clean the toy floor in 12 steps
    ended = [[s.clone() for s in robot.state] for robot in team]
    # The same robots again: were the LSTM states not reset at the episode's start, they would end elsewhere.
    again = run_episode(_toy_env(recurrent, seed=7), team, seed=7)
    assert np.array_equal(first.cleaned_fraction, again.cleaned_fraction)
    assert first.stats == again.stats
    assert all(torch.equal(a, b) for robot, states in zip(team, ended) for a, b in zip(robot.state, states))


def test_the_registry_loads_it_from_the_file_and_the_model_variable(recurrent, toy_model, monkeypatch):
    from swarm_clean.analysis.evaluate import evaluate

    monkeypatch.setenv(recurrent.MODEL_VARIABLE, str(toy_model))
    settings = recurrent.judge_settings(recurrent.learner_settings("5x5", 12))
    spec = f"{recurrent.HERE / 'recurrent.py'}:RecurrentRobot"
    evaluation = evaluate(spec, settings=settings, episodes=1, seed=5000)
    assert evaluation.settings.observation == "portable" and evaluation.settings.backend == "physics"
    assert evaluation.episodes[0].steps == 12
    assert evaluate(spec, settings=settings, episodes=1, seed=5000).summary()["episodes"] == \
        evaluation.summary()["episodes"]
    monkeypatch.setenv(recurrent.MODEL_VARIABLE, str(toy_model.parent / "elsewhere.zip"))  # the variable is read
    with pytest.raises(ValueError, match="elsewhere.zip not found"):
        evaluate(spec, settings=settings, episodes=1, seed=5000)


def test_a_wrong_env_or_a_missing_model_is_a_one_line_error(recurrent, toy_model, tmp_path):
    robot = recurrent.RecurrentRobot(toy_model)
    env = _toy_env(recurrent, seed=0, compass=False)  # portable, but without the compass
    with pytest.raises(ValueError, match=r"compass, ego_map and blocked .*values\), the env gives 'portable'"):
        robot.reset(0, _spec(env, 0))
    with pytest.raises(ValueError, match="act before reset"):
        recurrent.RecurrentRobot(toy_model).act({})
    with pytest.raises(ValueError, match="not found; train one"):
        recurrent.RecurrentRobot(tmp_path / "none.zip")
