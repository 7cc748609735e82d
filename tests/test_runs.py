"""TrainConfig (YAML, validation, swarm_clean.learn.config) and the run folder: checkpoints, metrics, summary, plots."""

from pathlib import Path

import pytest

from swarm_clean.learn.config import EpsilonSchedule, PPOConfig, TrainConfig, parse_update
from swarm_clean.maps.arena import ArenaSpec
from swarm_clean.runs.folder import METRIC_COLUMNS, RunDir, cached_result, store_result
from swarm_clean.runs.report import episode_rows, plot_run, summarize
from swarm_clean.task.rewards import COMPONENTS, RewardConfig


def test_defaults_are_reference_run_1():
    config = TrainConfig()
    assert (config.robots, config.steps, config.episodes, config.update) == (1, 1000, 300, "episode")
    layout = config.arena.layout()
    assert layout.shape == (10, 10) and len(layout.dirt) == 32 and layout.obstacles == {(2, 2), (7, 7)}
    ppo = config.ppo
    assert (ppo.learning_rate, ppo.gamma, ppo.clip_range, ppo.ent_coef, ppo.net_arch) == (3e-4, 0.99, 0.2, 0.01,
                                                                                          (128, 128))
    assert config.epsilon == EpsilonSchedule(0.9, 0.05, 0.995)


def test_yaml_round_trip_keeps_every_setting(tmp_path):
    config = TrainConfig(name="two", robots=2, arena=ArenaSpec(rows=6, cols=7, dirt=[(1, 1), (2, 3)], obstacles=2),
                         steps=50, episodes=7, update="every:25", observation="paper",
                         reward=RewardConfig(proximity=-0.5), comm={"mode": "ideal", "range": 3.0},
                         epsilon=None, ppo=PPOConfig(n_epochs=4, net_arch=(64,)), seed=3, checkpoint_every=2)
    path = tmp_path / "c.yaml"
    path.write_text(config.to_yaml())
    assert TrainConfig.from_yaml(path) == config


def test_yaml_may_give_only_some_keys(tmp_path):
    path = tmp_path / "c.yaml"
    path.write_text("robots: 2\narena: {rows: 5, cols: 5}\nupdate: {every: 100}\nppo: {n_epochs: 3}\n")
    config = TrainConfig.from_yaml(path)
    assert config.robots == 2 and config.arena.rows == 5 and config.update == "every:100"
    assert config.update_interval == 100 and config.ppo.n_epochs == 3 and config.ppo.gamma == 0.99


@pytest.mark.parametrize("text, named", [
    ("robts: 2", "robts"),
    ("arena: {rows: 5, colums: 5}", "colums"),
    ("reward: {clean: 5}", "clean"),
    ("ppo: {lr: 0.1}", "lr"),
    ("epsilon: {begin: 0.5}", "begin"),
    ("comm: {mode: ideal, rnage: 2}", "rnage"),
])
def test_unknown_keys_are_named(tmp_path, text, named):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(ValueError, match=named):
        TrainConfig.from_yaml(path)


@pytest.mark.parametrize("values, named", [
    ({"robots": 0}, "robots"),
    ({"robots": 2.5}, "robots"),
    ({"steps": -1}, "steps"),
    ({"update": "weekly"}, "update"),
    ({"update": "every:0"}, "update"),
    ({"observation": "camera"}, "observation"),
    ({"ppo": {"gamma": 1.5}}, "gamma"),
    ({"ppo": {"net_arch": [128, 0]}}, "net_arch"),
    ({"ppo": {"batch_size": 1}}, "batch_size"),
    ({"epsilon": {"start": 0.1, "end": 0.5}}, "epsilon.end"),
    ({"arena": {"rows": 0}}, "rows"),
    ({"reward": {"step": "a lot"}}, "step"),
    ({"comm": {"mode": "telepathy"}}, "mode"),
    ({"marks": {"kind": "scent"}}, "MarkConfig.kind"),
    ({"marks": {"kind": "visited", "fade": 1}}, "fade"),
    ({"ppo": {"critic_arch": [256, 0]}}, "critic_arch"),
    ({"robots": 30, "arena": {"rows": 5, "cols": 5}}, "robots"),
])
def test_bad_values_are_named(values, named):
    with pytest.raises(ValueError, match=named):
        TrainConfig.from_dict(values)


def test_bad_yaml_names_the_file(tmp_path):
    path = tmp_path / "broken.yaml"
    path.write_text("robots: [1,\n")
    with pytest.raises(ValueError, match="broken.yaml"):
        TrainConfig.from_yaml(path)
    with pytest.raises(ValueError, match="does not exist"):
        TrainConfig.from_yaml(tmp_path / "missing.yaml")


def test_update_schedules():
    assert parse_update("episode") == "episode" and parse_update({"every": 7}) == "every:7"
    assert TrainConfig(update="step").update_interval == 1
    assert TrainConfig(update="episode").update_interval is None
    with pytest.raises(ValueError, match="every:N"):
        parse_update("every:two")


def test_epsilon_decays_per_episode_to_its_floor():
    schedule = EpsilonSchedule(0.9, 0.05, 0.995)
    assert schedule.value(1) == pytest.approx(0.9)
    assert schedule.value(2) == pytest.approx(0.9 * 0.995)
    assert schedule.value(5000) == 0.05


def test_scaled_shrinks_episodes_steps_and_interval():
    config = TrainConfig(steps=50_000, episodes=150, update="every:1000", checkpoint_every=10).scaled(0.01)
    assert (config.steps, config.episodes, config.update, config.checkpoint_every) == (500, 2, "every:10", 1)
    assert TrainConfig(update="step").scaled(0.1).update == "step"
    full, quick = TrainConfig(), TrainConfig().scaled(0.1)
    assert quick.epsilon.value(quick.episodes + 1) == pytest.approx(full.epsilon.value(full.episodes + 1))
    with pytest.raises(ValueError, match="scale"):
        TrainConfig().scaled(0)


def test_episode_seeds_are_fixed_by_the_run_seed_and_distinct():
    a, b = TrainConfig(seed=1), TrainConfig(seed=2)
    assert a.episode_seed(3) == TrainConfig(seed=1).episode_seed(3)
    assert len({a.episode_seed(e) for e in range(1, 200)} | {b.episode_seed(1)}) == 200


def test_make_env_builds_what_the_config_says():
    config = TrainConfig(robots=2, arena=ArenaSpec(rows=4, cols=5, dirt="all", obstacles="none"), steps=7,
                         observation="paper")
    env = config.make_env(seed=0)
    assert env.n_robots == 2 and env.max_steps == 7 and env.task.layout.shape == (5, 4)
    assert list(env.reset().observation[0]) == ["grid_position"]


def _write_robot_files(n):
    def write(folder):
        for i in range(n):
            (folder / f"robot_{i}.zip").write_text("weights")
    return write


def test_checkpoints_are_complete_or_absent(tmp_path):
    run = RunDir(tmp_path)
    run.write_checkpoint(5, _write_robot_files(2))

    def crash(folder):
        (folder / "robot_0.zip").write_text("half")
        raise OSError("disk full")

    with pytest.raises(OSError):
        run.write_checkpoint(10, crash)
    assert run.latest_checkpoint().name == "episode_000005"
    assert run.robot_checkpoint(1).read_text() == "weights"
    for episode in (10, 15, 20):
        run.write_checkpoint(episode, _write_robot_files(2))
    assert [p.name for p in run.checkpoints()] == ["episode_000015", "episode_000020"]
    with pytest.raises(ValueError, match="robot 2"):
        run.robot_checkpoint(2)


def test_rewriting_a_checkpoint_replaces_it(tmp_path):
    run = RunDir(tmp_path)
    run.write_checkpoint(3, _write_robot_files(1))
    run.write_checkpoint(3, lambda folder: (folder / "robot_0.zip").write_text("newer"))
    assert run.robot_checkpoint(0).read_text() == "newer"


def _stats(reward, cleaned, steps=10):
    return {"steps": steps, "reward_per_robot": reward, "cleaned_per_robot": cleaned,
            "collisions_per_robot": [0] * len(reward),
            "reward_components": {name: [0.0] * len(reward) for name in COMPONENTS}}


def test_metrics_rows_have_the_documented_columns_and_survive_truncation(tmp_path):
    run = RunDir(tmp_path)
    log = run.open_metrics()
    for episode in (1, 2, 3):
        log.write_episode(episode_rows(episode, _stats([float(episode), -1.0], [episode, 0]), wall_time=episode))
    assert [r["episode"] for r in run.read_metrics()] == [1, 1, 2, 2, 3, 3]  # flushed while still open
    log.close()
    assert tuple(run.metrics_path.read_text().splitlines()[0].split(",")) == METRIC_COLUMNS
    run.truncate_metrics(2)
    rows = run.read_metrics()
    assert [(r["episode"], r["robot"]) for r in rows] == [(1, 0), (1, 1), (2, 0), (2, 1)]
    log = run.open_metrics()
    log.write_episode(episode_rows(3, _stats([3.0, 0.0], [1, 1]), wall_time=3))
    log.close()
    assert run.metrics_path.read_text().count("episode,robot") == 1


def test_summary_averages_the_last_tenth_of_episodes():
    rows = []
    for episode in range(1, 21):
        rows += episode_rows(episode, _stats([float(episode), 1.0], [episode, 2]), wall_time=episode)
    summary = summarize(rows, 2, wall_time=20.0)
    assert summary["episodes"] == 20 and summary["last_episodes_averaged"] == 2
    assert summary["robots"][0]["mean_reward"] == pytest.approx(19.5)
    assert summary["robots"][1]["mean_tiles_cleaned"] == 2
    assert summary["team"]["mean_tiles_cleaned"] == pytest.approx(21.5)
    assert summary["env_steps"] == 200 and summary["steps_per_second"] == 10


def test_plots_are_written(tmp_path):
    run = RunDir(tmp_path)
    log = run.open_metrics()
    for episode in range(1, 30):
        log.write_episode(episode_rows(episode, _stats([float(episode), 0.0], [episode, 1], steps=episode), episode))
    log.close()
    paths = plot_run(run, 2)
    assert sorted(p.name for p in paths) == ["cumulative_steps.png", "tiles_cleaned.png", "total_reward.png"]
    assert all(p.stat().st_size > 1000 for p in paths)


def test_marks_and_a_larger_critic_round_trip_and_reach_the_env_and_the_learner(tmp_path):
    from swarm_clean.learn.learner import RobotLearner
    from swarm_clean.task.observations import flat_observation_space, robot_action_space

    config = TrainConfig(name="marks", robots=2, arena=ArenaSpec(rows=5, cols=5), steps=20, episodes=2,
                         marks={"kind": "target", "decay": 0.05},
                         ppo=PPOConfig(net_arch=(128, 128), critic_arch=(256, 256)))
    path = tmp_path / "c.yaml"
    path.write_text(config.to_yaml())
    assert TrainConfig.from_yaml(path) == config
    env = config.make_env(seed=0)
    assert env.task.feature("marks").config.kind == "target"
    learner = RobotLearner.create(flat_observation_space(env), robot_action_space(env), config.ppo)
    extractor = learner.model.policy.mlp_extractor
    assert [m.out_features for m in extractor.policy_net if hasattr(m, "out_features")] == [128, 128]
    assert [m.out_features for m in extractor.value_net if hasattr(m, "out_features")] == [256, 256]


def test_a_cached_condition_is_reused_only_under_the_same_settings(tmp_path):
    path = tmp_path / "condition.json"
    settings = {"seeds": 10, "max_steps": 4000}
    assert cached_result(path, settings) is None
    store_result(path, settings, {"steps": [120, 130]})
    assert cached_result(path, settings) == {"steps": [120, 130]}
    assert cached_result(path, {**settings, "seeds": 3}) is None
    assert [p.name for p in tmp_path.iterdir()] == ["condition.json"]


# --- swarm-clean runs check: summary, metrics and evaluation agree ----------------------------------

@pytest.fixture(scope="module")
def evaluated_run(tmp_path_factory):
    """A 3-episode run on a 3 x 3 floor (seconds) with its evaluation.json, as ``--json`` writes it."""
    from swarm_clean.analysis.evaluate import compare, write_json
    from swarm_clean.learn.train import train

    config = TrainConfig(name="tiny", robots=1, arena=ArenaSpec(rows=3, cols=3, dirt="all", obstacles="none"),
                         steps=4, episodes=3, checkpoint_every=1, ppo=PPOConfig(n_epochs=1, batch_size=4))
    out = tmp_path_factory.mktemp("runs") / "run"
    train(config, out, progress=False)
    write_json(compare([f"ppo:{out}", "grassfire"], episodes=2, seed=100), out / "evaluation.json")
    return out


@pytest.fixture
def run_copy(evaluated_run, tmp_path):
    import shutil

    return Path(shutil.copytree(evaluated_run, tmp_path / "run"))


def test_runs_check_passes_a_fresh_run_with_its_evaluation(evaluated_run):
    from swarm_clean.interfaces.commands.runs import check_run

    problems, notes = check_run(evaluated_run)
    assert problems == []
    assert "evaluation.json: 2 policy entries recompute from their episodes" in notes


def test_runs_check_audits_the_full_entries_run_all_keeps_under_policies(run_copy):
    import json

    from swarm_clean.interfaces.commands.runs import check_run

    full = json.loads((run_copy / "evaluation.json").read_text())
    run_all = {name.split(":")[0]: entry["team"] for name, entry in full.items()}
    full["grassfire"]["robots"][0]["tiles_cleaned"]["mean"] += 0.5
    (run_copy / "evaluation.json").write_text(json.dumps({**run_all, "checkpoint": "episode_000003", "policies": full}))
    problems, _ = check_run(run_copy)
    assert [p.split(" is ")[0] for p in problems] == ["evaluation.json: grassfire: robot 0 tiles_cleaned mean"]


def test_runs_check_flags_a_metrics_row_the_summary_does_not_say(run_copy, capsys):
    from swarm_clean.interfaces import cli

    metrics = RunDir(run_copy).metrics_path
    lines = metrics.read_text().splitlines(keepends=True)
    header = lines[0].rstrip("\n").split(",")
    last = lines[-1].rstrip("\n").split(",")
    last[header.index("tiles_cleaned")] = str(int(last[header.index("tiles_cleaned")]) + 1)
    metrics.write_text("".join(lines[:-1]) + ",".join(last) + "\n")
    assert cli.main(["runs", "check", str(run_copy)]) == 1
    captured = capsys.readouterr()
    assert "problem: summary.json says robots.0.mean_tiles_cleaned = " in captured.err
    assert "problem: summary.json says team.mean_tiles_cleaned = " in captured.err
    assert len(captured.err.splitlines()) == 2  # one line per problem
    assert "2 problem(s)" in captured.out


def test_runs_check_flags_an_edited_episode_of_the_evaluation(run_copy):
    import json

    from swarm_clean.interfaces.commands.runs import check_run

    path = run_copy / "evaluation.json"
    stored = json.loads(path.read_text())
    stored["grassfire"]["episodes"][0]["team"]["collisions"] += 3
    path.write_text(json.dumps(stored))
    problems, _ = check_run(run_copy)
    assert problems and all(p.startswith("evaluation.json: grassfire: team collisions ") for p in problems)


def test_runs_check_flags_a_checkpoint_that_changed_after_the_evaluation(run_copy):
    import torch

    from swarm_clean.interfaces.commands.runs import check_run

    state_path = RunDir(run_copy).latest_checkpoint() / "state.pt"
    state = torch.load(state_path, weights_only=False)
    state["wall_time"] += 1.0  # still a sound checkpoint, no longer the one evaluated
    torch.save(state, state_path)
    problems, _ = check_run(run_copy)
    assert len(problems) == 1  # the copy's own checkpoint is hashed, though the spec names the original folder
    assert problems[0].startswith("evaluation.json: ppo:")
    assert problems[0].endswith("episode_000003's files changed after the evaluation (sha256 differs); evaluate it again")


def test_runs_check_notes_an_evaluation_written_before_per_episode_values(run_copy):
    import json

    from swarm_clean.interfaces.commands.runs import check_run

    stored = json.loads((run_copy / "evaluation.json").read_text())
    old = {name.split(":")[0]: entry["team"] for name, entry in stored.items()} | {"checkpoint": "episode_000003"}
    (run_copy / "evaluation.json").write_text(json.dumps(old))  # what experiments/results/ holds
    problems, notes = check_run(run_copy)
    assert problems == []
    assert any(n.startswith("evaluation.json: written before evaluations kept their per-episode values, so it "
                            "cannot be audited; rewrite it: remove it, then python experiments/run_all.py "
                            f"--report {run_copy} --evaluate") for n in notes)
