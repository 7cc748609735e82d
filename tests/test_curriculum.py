"""The curriculum draws rooms of the unlocked level, unlocks the next on success, and records it."""

import csv

import numpy as np
import pytest

import swarm_clean as sc
from swarm_clean.learn.config import TrainConfig
from swarm_clean.learn.curriculum import Curriculum, CurriculumConfig, succeeded
from swarm_clean.learn.train import train
from swarm_clean.maps import rooms


def _stats(returned, dirty_remaining, collisions=3):
    return {"dirty_initial": 10, "dirty_remaining": dirty_remaining, "collisions_per_robot": [collisions],
            "battery": {"returned": [returned]}}


def test_success_needs_a_return_and_enough_cleaning():
    assert succeeded(_stats(True, 2), 0.8)
    assert not succeeded(_stats(True, 3), 0.8)
    assert not succeeded(_stats(False, 0), 0.8)
    assert not succeeded(_stats(True, 0, collisions=3), 0.8, max_collisions=0)


def test_a_level_unlocks_on_the_success_rate_and_is_recorded(tmp_path):
    curriculum = Curriculum(CurriculumConfig(levels=(0, 2, 4), threshold=0.5, eval_every=5), n_robots=1)
    assert curriculum.due(5) and not curriculum.due(6)
    assert not curriculum.record(5, 0.4) and curriculum.level == 0
    assert curriculum.record(10, 0.5) and curriculum.level == 2
    assert curriculum.record(15, 1.0) and curriculum.level == 4
    assert not curriculum.record(20, 1.0) and curriculum.level == 4  # the last level stays
    assert curriculum.unlock_episodes() == {0: 0, 2: 10, 4: 15}
    table, picture = curriculum.write(tmp_path)
    rows = list(csv.DictReader(table.open()))
    assert [(r["episode"], r["level"], r["unlocked"]) for r in rows] == [
        ("5", "0", "0"), ("10", "0", "1"), ("15", "2", "1"), ("20", "4", "0")]
    assert picture.stat().st_size > 0
    resumed = Curriculum(curriculum.config, 1)
    resumed.restore(curriculum.state())
    assert resumed.level == 4 and resumed.history == curriculum.history


def test_evaluation_counts_successes_on_the_held_out_rooms():
    curriculum = Curriculum(CurriculumConfig(held_out=4), n_robots=1)
    seen = []

    def fake_episode(arena):
        seen.append(arena)
        return _stats(len(seen) % 2 == 0, 0)

    assert curriculum.evaluate(fake_episode) == 0.5
    training = {curriculum.arena(e).map for e in range(1, 30)}
    assert not training & {a.map for a in seen}  # held-out rooms are never trained on


def test_training_rooms_are_the_levels_rooms_turned_and_mirrored():
    curriculum = Curriculum(CurriculumConfig(levels=(2,), maps_per_level=2), n_robots=1, seed=3)
    assert curriculum.arena(7) == curriculum.arena(7)
    shapes = {(curriculum.arena(e).cols, curriculum.arena(e).rows) for e in range(1, 20)}
    plain = {(rooms.generate(2, s).cols, rooms.generate(2, s).rows) for s in range(2)}
    assert {(r, c) for c, r in plain} <= shapes  # some were turned by 90 degrees
    arena = curriculum.arena(4)
    assert len(arena.layout().bases) == 1
    sc.make_env(arena, 1, battery=sc.BatteryConfig(), seed=0).reset()


def test_augment_keeps_the_room_and_its_dirt():
    room = rooms.load_map("l_room")
    turned = rooms.augment(room, np.random.RandomState(1))
    assert len(turned.layout().dirt) in (len(room.layout().dirt), len(room.layout().dirt) + 1)
    assert len(turned.layout().free_tiles()) == len(room.layout().free_tiles())


def test_a_curriculum_run_unlocks_levels_and_writes_its_record(tmp_path):
    config = TrainConfig.from_dict({
        "name": "curriculum_smoke", "steps": 12, "episodes": 2, "battery": {}, "lidar": {"beams": 12},
        "reward": {"return_bonus": 10.0},
        "curriculum": {"levels": [0, 1, 2], "threshold": 0.0, "eval_every": 1, "held_out": 1},
        "ppo": {"batch_size": 4, "n_epochs": 1}, "checkpoint_every": 2})
    train(config, tmp_path / "run", progress=False)
    rows = list(csv.DictReader((tmp_path / "run" / "curriculum.csv").open()))
    assert [(r["episode"], r["level"]) for r in rows] == [("1", "0"), ("2", "1")]
    assert (tmp_path / "run" / "curriculum.png").is_file()
    assert TrainConfig.from_dict(config.to_dict()) == config


def test_metrics_carry_the_level_the_success_rate_and_the_unlocks(tmp_path):
    config = TrainConfig.from_dict({
        "name": "curriculum_metrics", "steps": 10, "episodes": 3, "battery": {}, "lidar": {"beams": 12},
        "curriculum": {"levels": [0, 1], "threshold": 0.0, "eval_every": 2, "held_out": 1},
        "ppo": {"batch_size": 4, "n_epochs": 1}})
    summary = train(config, tmp_path / "run", progress=False)
    rows = list(csv.DictReader((tmp_path / "run" / "metrics.csv").open()))
    assert [(r["episode"], r["curriculum_level"], r["success_rate"], r["unlocked"]) for r in rows] == [
        ("1", "0", "", "0"), ("2", "0", "0.0", "1"), ("3", "1", "", "0")]
    assert (tmp_path / "run" / "plots" / "curriculum.png").is_file()
    assert summary["curriculum"]["level"] == 1
    assert summary["curriculum"]["unlock_episodes"] == {0: 0, 1: 2}


def test_a_run_without_curriculum_leaves_its_columns_empty(tmp_path):
    train(TrainConfig.from_dict({"steps": 5, "episodes": 1, "ppo": {"batch_size": 4, "n_epochs": 1}}),
          tmp_path / "run", progress=False)
    row = next(csv.DictReader((tmp_path / "run" / "metrics.csv").open()))
    assert (row["curriculum_level"], row["success_rate"], row["unlocked"]) == ("", "", "0")
    assert not (tmp_path / "run" / "plots" / "curriculum.png").exists()


def test_a_curriculum_needs_a_battery():
    with pytest.raises(ValueError, match="battery"):
        TrainConfig.from_dict({"curriculum": {}})
    with pytest.raises(ValueError, match="levels"):
        CurriculumConfig(levels=(7,))
