"""experiments/edge_coverage.py: where a trained team leaves the dirt, edge ring against inner tiles."""

import numpy as np
import pytest

from swarm_clean.learn.config import TrainConfig
from swarm_clean.learn.train import train
from swarm_clean.maps.arena import ArenaSpec


@pytest.fixture(scope="module")
def edge_coverage(experiment_script):
    return experiment_script("edge_coverage")


def test_the_edge_ring_is_the_outermost_rows_and_columns(edge_coverage):
    ring = edge_coverage.edge_ring((4, 5))
    assert ring.sum() == 2 * 5 + 2 * 2 and not ring[1:-1, 1:-1].any()


def test_coverage_splits_a_trained_teams_dirt_between_ring_and_inner(tmp_path, edge_coverage, capsys):
    config = TrainConfig(name="tiny", robots=2, arena=ArenaSpec(rows=4, cols=4, dirt="all", obstacles="none"),
                         steps=10, episodes=1)
    train(config, tmp_path / "run", progress=False)
    result = edge_coverage.coverage(str(tmp_path / "run"), episodes=2, steps=7)
    assert result["checkpoint"] == "episode_000001" and len(result["per_episode"]) == 2
    for row in result["per_episode"]:
        assert row["steps"] <= 7 and row["edge_dirt_initial"] == 12 and row["inner_dirt_initial"] == 4
        assert row["edge_dirt_left"] + row["inner_dirt_left"] == row["dirt_left"]  # the env's own count
        assert 0 < row["edge_entered"] + row["inner_entered"] and max(row["edge_entered"], row["inner_entered"]) <= 1
    assert result["mean"]["steps"] == np.mean([row["steps"] for row in result["per_episode"]])
    assert edge_coverage.main([str(tmp_path / "run"), "--steps", "7", "--episodes", "1"]) == 0
    assert "| episode_000001 |" in capsys.readouterr().out


def test_a_folder_without_a_run_is_named_in_one_line(tmp_path, edge_coverage, capsys):
    with pytest.raises(SystemExit) as stopped:
        edge_coverage.main([str(tmp_path)])
    assert stopped.value.code == 2 and "not a run folder (no config.yaml)" in capsys.readouterr().err
