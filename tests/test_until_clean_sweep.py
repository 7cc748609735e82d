"""experiments/until_clean_sweep.py: a tiny sweep on a 5 x 5 floor writes its results, keeps its seeds apart, resumes."""

import json
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "experiments"))

import until_clean_sweep

from swarm_clean.learn.config import TrainConfig

TINY = """name: run5_tiny
robots: 1
arena: {rows: 5, cols: 5}
steps: 30
episodes: 2
update: episode
seed: 5
"""
FLAGS = ["--steps", "30", "--episodes", "2", "--validation", "2", "--seed-base", "1000"]


@pytest.fixture
def config(tmp_path):
    path = tmp_path / "run5_tiny.yaml"
    path.write_text(TINY)
    return path


def test_a_sweep_writes_its_trials_and_best_config_and_resumes(config, tmp_path, monkeypatch):
    out = tmp_path / "sweep"
    assert until_clean_sweep.main([str(config), "--trials", "1", *FLAGS, "--out", str(out)]) == 0
    assert until_clean_sweep.main([str(config), "--trials", "2", *FLAGS, "--out", str(out)]) == 0  # one more
    stored = json.loads((out / "sweep.json").read_text())
    assert [t["trial"] for t in stored["trials"]] == [0, 1] and stored["finished"]
    best = TrainConfig.from_yaml(out / "best.yaml")
    assert best.backend == "tiles" and best.name == "run5_working"
    assert best.reward.out_of_bounds == pytest.approx(stored["best"]["out_of_bounds"])
    assert best.ppo.ent_coef == pytest.approx(stored["best"]["ent_coef"])

    validation = {e["seed"] for t in stored["trials"] for e in t["episodes"]}
    assert validation == {7000, 7001}
    training = {TrainConfig(seed=t["seed"]).episode_seed(e) for t in stored["trials"] for e in (1, 2)}
    assert not validation & training and not validation & set(range(5000, 5010))

    chosen = tmp_path / "run5_chosen.yaml"
    assert until_clean_sweep.main([str(config), "--best-of", str(out), "--trial", "1", "--name", "run5_chosen",
                                   "--write", str(chosen)]) == 0
    picked = TrainConfig.from_yaml(chosen)
    assert picked.name == "run5_chosen" and picked.backend == "tiles" and picked.steps == 30  # the config's own cap
    assert picked.reward.collision == pytest.approx(stored["trials"][1]["params"]["collision"])

    def no_training(*args, **kwargs):
        raise AssertionError("a finished sweep trained again")

    monkeypatch.setattr(until_clean_sweep, "run_trial", no_training)
    assert until_clean_sweep.main([str(config), "--trials", "2", *FLAGS, "--out", str(out)]) == 0
    assert json.loads((out / "sweep.json").read_text())["trials"] == stored["trials"]


def test_epsilon_halves_over_its_share_of_the_run():
    point = {**until_clean_sweep.REFERENCE_POINT, "epsilon_half_life": 0.5, "epsilon_end": 0.0}
    schedule = until_clean_sweep.epsilon_schedule(point, episodes=100)
    assert schedule["start"] * schedule["decay"] ** 50 == pytest.approx(0.45)
    assert until_clean_sweep.epsilon_schedule({**point, "epsilon_start": 0.0}, episodes=100) is None


@pytest.mark.parametrize("flags, message", [
    (["--trials", "0"], "--trials must be at least 1"),
    (["--enqueue", json.dumps({**until_clean_sweep.REFERENCE_POINT, "out_of_bounds": -9.0})],
     "lies outside the search space"),
    (["--enqueue", '{"out_of_bounds": -1}'], "--enqueue needs exactly the parameters"),
])
def test_a_bad_flag_is_one_line(config, flags, message, capsys):
    with pytest.raises(SystemExit) as stop:
        until_clean_sweep.main([str(config), *flags])
    assert stop.value.code == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert message in lines[-1] and lines[-1].startswith("usage") is False


def test_another_sweeps_folder_is_refused_in_one_line(config, tmp_path, capsys):
    out = tmp_path / "sweep"
    out.mkdir()
    (out / "sweep.json").write_text(json.dumps({"config": "elsewhere.yaml", "trials": []}))
    with pytest.raises(SystemExit):
        until_clean_sweep.main([str(config), *FLAGS, "--out", str(out)])
    assert "holds another sweep" in capsys.readouterr().err.strip().splitlines()[-1]
