"""experiments/converged.py: a run resumed in stages is the run trained to that total at once, and it stops where its curve is flat."""

import json
import sys
from pathlib import Path

import pytest

EXPERIMENTS = Path(__file__).resolve().parent.parent / "experiments"
sys.path.insert(0, str(EXPERIMENTS))

import converged  # noqa: E402

TINY = """name: tiny
robots: 1
arena: {rows: 4, cols: 4, dirt: 0.5, obstacles: 1, seed: 1}
steps: 12
episodes: 4
update: episode
seed: 3
"""


def _rows(folder):
    from swarm_clean.runs.folder import RunDir

    return [{k: v for k, v in r.items() if k != "wall_time"} for r in RunDir(folder).read_metrics()]


def _weights(folder):
    from swarm_clean.learn.trained import load_run

    return [p.detach().clone() for p in load_run(folder).policies[0].model.policy.parameters()]


def test_a_run_doubled_in_stages_is_the_run_trained_to_that_total_and_ends_evaluated_in_both_backends(tmp_path,
                                                                                                      monkeypatch):
    import dataclasses

    import torch
    from run_tiles import tile_config
    from swarm_clean.learn.train import train

    path = tmp_path / "tiny.yaml"
    path.write_text(TINY)
    monkeypatch.setattr(converged, "OUT", tmp_path / "converged")
    monkeypatch.setattr(converged, "PAPER", tmp_path / "paper")
    train(tile_config(path, 3, 2), tmp_path / "paper" / "tiny" / "seed_3", progress=False)  # the paper's budget
    record = converged.converge(path, [3], arenas=2, jobs=1, max_factor=2)

    assert [stage["episodes"] for stage in record["stages"]] == [8]
    stage = record["stages"][0]
    assert set(stage) >= {"before", "after", "flat", "tiles_cleaned", "steps_to_90"} and len(stage["after"]) == 1
    assert stage["checkpoints_before"] == ["episode_000006"]  # the round's end nearest 0.8 x 8, kept aside
    folder = tmp_path / "converged" / "tiny" / "seed_3"
    assert json.loads((folder / "summary.json").read_text())["episodes"] == 8
    evaluation = json.loads((folder / "evaluation.json").read_text())
    assert {"ppo", "random", "grassfire", "boustrophedon", "tiles"} <= set(evaluation)
    assert evaluation["backend"] == "physics" and evaluation["tiles"]["backend"] == "tiles"

    at_once = tmp_path / "at_once"
    train(dataclasses.replace(tile_config(path, 3, 2), episodes=8), at_once, progress=False)
    assert _rows(folder) == _rows(at_once)
    assert all(torch.equal(a, b) for a, b in zip(_weights(folder), _weights(at_once)))

    again = converged.converge(path, [3], arenas=2, jobs=1, max_factor=2)  # at its maximum: nothing more to train
    assert again["stages"] == record["stages"]


def test_the_middle_checkpoint_ends_the_round_nearest_four_fifths_of_the_stage():
    assert converged.middle(300, 600, 16) == 476  # run 1's first stage: 11 rounds of 16 after the paper's 300
    assert converged.middle(600, 1200, 16) == 952
    assert converged.middle(4, 8, 2) == 6
    assert converged.middle(4, 5, 16) == 4  # a stage shorter than a round: its start (before = the last stage's end)


def _seeds(tiles, steps):
    return [{"tiles_cleaned": t, "steps_to_90": s} for t, s in zip(tiles, steps)]


def test_a_curve_is_flat_unless_a_metric_improves_beyond_the_seed_spread():
    before = _seeds([20, 21, 22, 21, 20], [500, 520, 480, 510, 490])
    assert converged.flattened(before, _seeds([20.5, 21, 21.5, 21, 20], [505, 500, 490, 515, 480]))["flat"]
    gained = converged.flattened(before, _seeds([28, 29, 30, 29, 28], [500, 520, 480, 510, 490]))
    assert not gained["flat"] and gained["tiles_cleaned"]["gained"] and not gained["steps_to_90"]["gained"]
    faster = converged.flattened(before, _seeds([20, 21, 22, 21, 20], [300, 320, 280, 310, 290]))
    assert not faster["flat"] and faster["steps_to_90"]["gained"]
    worse = converged.flattened(before, _seeds([10, 11, 12, 11, 10], [900, 920, 880, 910, 890]))
    assert worse["flat"]  # a decline beyond the spread is not a gain: more of the same budget would not help


def test_a_finding_holds_only_beyond_the_spread_in_the_claimed_direction():
    assert converged._finding([20, 21, 22], [30, 31, 32], -1).startswith("holds (-10.0, p")
    assert converged._finding([30, 31, 32], [20, 21, 22], -1).startswith("does not hold (+10.0")
    assert converged._finding([20, 21, 22], [20.5, 21, 21.5], -1).startswith("does not hold")
    assert converged._finding([20], [30, 31], -1) == "not run"


def test_bad_arguments_are_one_line(capsys):
    with pytest.raises(SystemExit):
        converged.main(["--max-factor", "6"])
    assert "--max-factor must be a power of 2 from 2" in capsys.readouterr().err
    with pytest.raises(SystemExit, match="no reference config named"):
        converged.main(["run77"])
