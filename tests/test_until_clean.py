"""experiments/until_clean.py: how until-clean runs end their episodes, per bracket and over seeds."""

import csv

import pytest

from swarm_clean.learn.config import PPOConfig, TrainConfig
from swarm_clean.learn.train import train
from swarm_clean.maps.arena import ArenaSpec
from swarm_clean.task.rewards import RewardConfig


@pytest.fixture(scope="module")
def until_clean(experiment_script):
    return experiment_script("until_clean")


def _config(seed: int, wall: float = -5.0) -> TrainConfig:
    return TrainConfig(name="tiny" if wall else "tiny_free_wall", robots=2, seed=seed, steps=40, episodes=12,
                       arena=ArenaSpec(rows=3, cols=3, dirt="all", obstacles="none"),
                       reward=RewardConfig(out_of_bounds=wall), ppo=PPOConfig(n_epochs=1, batch_size=8))


@pytest.fixture(scope="module")
def sweep(tmp_path_factory):
    """Two seeds of a tiny until-clean config, and one seed of it without the wall penalty."""
    root = tmp_path_factory.mktemp("until_clean")
    for folder, config in (("tiny/seed_1", _config(1)), ("tiny/seed_2", _config(2)), ("free/seed_1", _config(1, 0.0))):
        train(config, root / folder, progress=False)
    return root


def _team_rows(run_dir):
    rows = {}
    with open(run_dir / "metrics.csv") as f:
        for row in csv.DictReader(f):
            entry = rows.setdefault(int(row["episode"]), {"steps": int(row["steps"]), "tiles": 0.0, "oob": 0.0})
            entry["tiles"] += float(row["tiles_cleaned"])
            entry["oob"] += float(row["out_of_bounds"])
    return rows


def test_brackets_count_every_episode_once_with_its_ending_and_wall_bumps(sweep, until_clean):
    run = sweep / "tiny/seed_1"
    rows, facts = until_clean.episodes(run)
    assert (facts["cap"], facts["dirt"], facts["wall_penalty"], len(rows)) == (40, 9, -5.0, 12)
    team = _team_rows(run)
    for row in rows:  # an episode that cleaned the floor ended before the cap; the others ran to it
        assert row["clean"] == (team[row["episode"]]["tiles"] >= 9)
        assert row["capped"] == (not row["clean"]) and (row["clean"] or row["steps"] == 40)
    brackets = until_clean.brackets(rows, facts)
    assert [(b["first"], b["last"]) for b in brackets] == [(1, 10), (11, 12)]
    assert sum(b["episodes"] for b in brackets) == 12
    assert sum(b["clean"] + b["capped"] for b in brackets) == 12
    first = [team[e] for e in range(1, 11)]
    assert brackets[0]["mean_steps"] == pytest.approx(sum(r["steps"] for r in first) / 10)
    bumps = sum(r["oob"] for r in first) / -5.0  # each bump of either robot pays -5 once
    assert brackets[0]["wall_bumps_per_1000"] == pytest.approx(1000 * bumps / sum(r["steps"] for r in first))


def test_a_run_that_pays_nothing_for_the_wall_reports_no_bump_rate(sweep, until_clean, capsys):
    rows, facts = until_clean.episodes(sweep / "free/seed_1")
    assert all(b["wall_bumps_per_1000"] is None for b in until_clean.brackets(rows, facts))
    assert until_clean.main([str(sweep / "free/seed_1"), str(sweep / "tiny/seed_1")]) == 0
    table = capsys.readouterr().out
    assert "| tiny_free_wall | 1 | 1–10 |" in table and table.count("| – |") == 2


def test_seed_summaries_are_over_each_seeds_figures_and_test_against_the_first(sweep, until_clean):
    summaries = until_clean.seeds_summary([sweep / "tiny", sweep / "free"])
    tiny, free = summaries
    assert [s["seed"] for s in tiny["seeds"]] == [1, 2] and tiny["figures"]["mean_steps"]["n"] == 2
    rows, _ = until_clean.episodes(sweep / "tiny/seed_2")
    assert tiny["seeds"][1]["mean_steps"] == pytest.approx(sum(r["steps"] for r in rows) / 12)
    assert tiny["seeds"][1]["last_steps"] == pytest.approx(sum(r["steps"] for r in rows[-5:]) / 5)
    assert tiny["seeds"][1]["clean_percent"] == pytest.approx(100 * sum(r["clean"] for r in rows) / 12)
    assert "against" not in tiny
    assert free["against"]["config"] == "tiny"
    assert free["against"]["mean_steps"]["delta"] == pytest.approx(
        free["figures"]["mean_steps"]["mean"] - tiny["figures"]["mean_steps"]["mean"])
    assert free["against"]["mean_steps"]["welch_p"] is None  # one seed: no spread to judge by
    assert "n/a (one seed)" in until_clean.seeds_markdown(summaries)


def test_bad_folders_are_named_in_one_line(tmp_path, until_clean, capsys):
    with pytest.raises(SystemExit) as stopped:
        until_clean.main([str(tmp_path)])
    assert stopped.value.code == 2 and "not a run folder (no config.yaml)" in capsys.readouterr().err
    assert until_clean.main(["--seeds", str(tmp_path)]) == 2
    assert "no seed_*/ run folders below it" in capsys.readouterr().err


def test_an_unfinished_seed_is_left_out_of_the_summary_and_named(sweep, until_clean, tmp_path, capsys):
    import shutil

    from swarm_clean.runs.folder import RunDir

    folder = tmp_path / "tiny"
    shutil.copytree(sweep / "tiny", folder)
    RunDir(folder / "seed_2").truncate_metrics(6)  # seed 2 stopped at 6 of its 12 episodes
    [summary] = until_clean.seeds_summary([folder])
    assert [s["seed"] for s in summary["seeds"]] == [1]
    assert summary["unfinished"] == [{"seed": 2, "episodes": 6, "planned": 12}]
    assert summary["seeds"][0] == until_clean.seeds_summary([sweep / "tiny"])[0]["seeds"][0]
    assert "Left out, not finished: tiny seed 2 (6/12 episodes)." in until_clean.seeds_markdown([summary])
    RunDir(folder / "seed_1").truncate_metrics(3)
    assert until_clean.main(["--seeds", str(folder)]) == 2
    assert "has finished its episodes yet" in capsys.readouterr().err
