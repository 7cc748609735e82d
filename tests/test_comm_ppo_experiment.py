"""experiments/comm_ppo_experiment.py: its reduced-scale conditions and its beyond-the-spread test."""

import pytest

from swarm_clean.analysis import spread


@pytest.fixture(scope="module")
def experiment(experiment_script):
    return experiment_script("comm_ppo_experiment")


def test_conditions_differ_only_in_radio_marks_and_critic(experiment):
    configs = {label: experiment.condition_config(2, label, 0.1, 500) for label in experiment.CONDITIONS_2}
    for config in configs.values():
        assert (config.robots, config.episodes, config.steps) == (2, 60, 500)
        assert config.epsilon.decay == pytest.approx(0.995 ** 10)  # explores as run 6 over the same share
    assert configs["none"].comm is None and configs["none"].marks is None
    assert configs["rt-ALOHA p=0.3"].comm.mode == "rt_aloha" and configs["rt-ALOHA p=0.3"].comm.p == 0.3
    assert configs["marks visited"].marks.kind == "visited" and configs["marks visited"].comm is None
    critic = configs["marks visited, critic 2x256"]
    assert critic.ppo.critic_layers == (256, 256) and critic.ppo.net_arch == configs["marks visited"].ppo.net_arch
    six = experiment.condition_config(6, "marks visited", 0.1, 500)
    assert six.robots == 6 and six.marks.kind == "visited" and six.arena.rows == 20
    six_critic = experiment.condition_config(6, "marks visited, critic 2x256", 0.1, 500)
    assert six_critic.ppo.critic_layers == (256, 256) and six_critic.ppo.net_arch == six.ppo.net_arch
    assert six_critic.marks == six.marks and six_critic.comm is None and six_critic.robots == 6
    assert six.ppo.critic_layers == six.ppo.net_arch  # the ablation's only change is the critic


def test_each_condition_is_compared_with_none_and_one_seed_is_not_judged(experiment):
    def row(condition, tiles):
        stats = spread.summary(tiles)
        return {"robots": 2, "condition": condition, "ppo_tiles_cleaned": stats, "ppo_steps_to_90": stats,
                "train_tiles_last10": stats}

    rows = [row("none", [20.0, 21.0, 22.0]), row("rt-ALOHA p=0.3", [26.0, 27.0, 28.0]),
            row("marks visited", [20.5, 21.5, 22.5]), row("marks visited, critic 2x256", [40.0])]
    pairs = {(p["condition"], p["metric"]): p for p in experiment.comparisons(rows)}
    radio, marks = pairs["rt-ALOHA p=0.3", "ppo_tiles_cleaned"], pairs["marks visited", "ppo_tiles_cleaned"]
    assert radio["delta"] == pytest.approx(6.0) and radio["beyond_spread"] is True
    assert marks["delta"] == pytest.approx(0.5) and marks["beyond_spread"] is False
    # one seed has no spread of its own: however large the difference, it is not judged
    critic = pairs["marks visited, critic 2x256", "ppo_tiles_cleaned"]
    assert critic["delta"] == pytest.approx(19.0) and critic["beyond_spread"] is None
    assert pairs["critic 2x256 vs 2x128 (marks visited)", "ppo_tiles_cleaned"]["beyond_spread"] is None
    assert "n/a (one seed)" in experiment.markdown([], list(pairs.values()), 5)


def test_full_mode_compares_the_conditions_of_run_all_folders(experiment, experiment_script, tmp_path, monkeypatch):
    """--full reads what run_all.py trains and evaluates: each seed's evaluation mean, per condition."""
    import dataclasses
    import json

    import numpy as np

    from swarm_clean.learn.config import TrainConfig
    from swarm_clean.learn.train import train
    from swarm_clean.maps.arena import ArenaSpec
    from swarm_clean.task.features.marks import MarkConfig

    run_all = experiment_script("run_all")
    out = tmp_path / "comm_full"
    none = TrainConfig(name="tiny_none", robots=2, arena=ArenaSpec(rows=3, cols=3, dirt="all", obstacles="none"),
                       steps=12, episodes=2, checkpoint_every=2)
    marks = dataclasses.replace(none, name="tiny_marks", marks=MarkConfig(kind="visited", decay=0.1))
    for config in (none, marks):
        for seed in (1, 2):
            train(dataclasses.replace(config, seed=seed), out / config.name / f"seed_{seed}", progress=False)
    run_all.report(out, evaluate=True)
    monkeypatch.setattr(experiment, "FULL_CONDITIONS", {"tiny_none": (2, "none"), "tiny_marks": (2, "marks visited")})
    monkeypatch.setattr(experiment, "FULL_SUITE", tmp_path / "no_suite")

    experiment.report(out, experiment.FULL_EVAL_EPISODES, full=True)

    stored = json.loads((out / "comparison.json").read_text())
    rows = {r["condition"]: r for r in stored["rows"]}

    def evaluated(name):
        return [json.loads((out / name / f"seed_{s}" / "evaluation.json").read_text()) for s in (1, 2)]

    for condition, name in (("none", "tiny_none"), ("marks visited", "tiny_marks")):
        per_seed = [e["ppo"]["tiles_cleaned"]["mean"] for e in evaluated(name)]
        assert rows[condition]["seeds"] == [1, 2]
        assert rows[condition]["ppo_tiles_cleaned"]["values"] == per_seed
        random = evaluated(name)[0]["random"]["tiles_cleaned"]
        assert rows[condition]["random_tiles_cleaned"] == {  # the spread over the episodes, ddof 1 as spread.summary's
            "mean": random["mean"], "std": pytest.approx(random["std"] * np.sqrt(10 / 9)), "n": 10}
    marks_vs_none = next(p for p in stored["comparisons"]
                         if p["condition"] == "marks visited" and p["metric"] == "ppo_tiles_cleaned")
    assert marks_vs_none["delta"] == pytest.approx(np.mean(rows["marks visited"]["ppo_tiles_cleaned"]["values"])
                                                   - np.mean(rows["none"]["ppo_tiles_cleaned"]["values"]))
    assert (out / "comparison.md").read_text().count("| 2 | ") >= 2 and (out / "learning_curves.png").is_file()
