"""swarm-clean train: flags over configs, dry runs, errors on bad input, resume and Ctrl-C."""

import re
import shlex
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from swarm_clean.interfaces.cli import main
from swarm_clean.learn.config import TrainConfig
from swarm_clean.learn.train import train
from swarm_clean.runs.folder import RunDir

TINY = ["--arena", "3x3", "--dirt", "all", "--obstacles", "none", "--steps", "5", "--quiet"]


def dry_run(capsys, *flags):
    assert main(["train", "--dry-run", *flags]) == 0
    out = capsys.readouterr().out
    return yaml.safe_load(out)


def test_dry_run_without_config_prints_reference_run_1(capsys):
    config = dry_run(capsys)
    assert (config["robots"], config["steps"], config["episodes"], config["update"]) == (1, 1000, 300, "episode")
    assert (config["arena"]["rows"], config["arena"]["cols"], config["arena"]["dirt"]) == (10, 10, "reference")


def test_flags_override_the_config_file(tmp_path, capsys):
    path = tmp_path / "c.yaml"
    path.write_text("name: mine\nrobots: 2\nsteps: 300\narena: {rows: 6, cols: 6, obstacles: none}\n")
    config = dry_run(capsys, "--config", str(path), "--robots", "3", "--arena", "8x9", "--dirt", "0.5",
                     "--update", "every:50", "--episodes", "12", "--seed", "4", "--envs", "2")
    assert (config["name"], config["robots"], config["steps"], config["episodes"]) == ("mine", 3, 300, 12)
    assert (config["arena"]["rows"], config["arena"]["cols"]) == (8, 9)
    assert config["arena"]["dirt"] == 0.5 and config["arena"]["obstacles"] == "none"
    assert config["update"] == "every:50" and config["seed"] == 4 and config["n_envs"] == 2


@pytest.mark.parametrize("flags, named", [
    (["--update", "hourly"], "--update"),
    (["--arena", "ten"], "--arena"),
    (["--dirt", "lots"], "--dirt"),
    (["--robots", "0"], "robots"),
    (["--steps", "0"], "steps"),
    (["--envs", "0"], "--envs"),
    (["--resume"], "--out"),
])
def test_bad_flags_fail_in_one_line_naming_them(capsys, flags, named):
    assert main(["train", "--dry-run", *flags]) == 2
    err = capsys.readouterr().err
    assert named in err and "Traceback" not in err and len(err.strip().splitlines()) == 1


def test_config_errors_fail_before_anything_runs(tmp_path, capsys):
    path = tmp_path / "c.yaml"
    path.write_text("robots: 1\nppo: {learning_rat: 0.1}\n")
    out = tmp_path / "run"
    assert main(["train", "--config", str(path), "--out", str(out)]) == 2
    assert "learning_rat" in capsys.readouterr().err
    assert not out.exists()


def test_train_then_resume_to_more_episodes(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["train", *TINY, "--episodes", "2", "--out", str(out)]) == 0
    assert "done: 2 episodes" in capsys.readouterr().out
    assert main(["train", *TINY, "--episodes", "2", "--out", str(out)]) == 2
    assert "--resume" in capsys.readouterr().err
    assert main(["train", "--out", str(out), "--resume", "--episodes", "3", "--quiet"]) == 0
    run = RunDir(out)
    assert [r["episode"] for r in run.read_metrics()] == [1, 2, 3]
    assert TrainConfig.from_run(run).episodes == 3
    assert main(["train", "--out", str(out), "--resume", "--steps", "9", "--quiet"]) == 2
    assert "steps" in capsys.readouterr().err


def test_marks_flags_set_and_clear_the_configs_marks(capsys):
    config = dry_run(capsys, "--marks", "dirt_seen", "--mark-decay", "0.05")
    assert config["marks"] == {"kind": "dirt_seen", "decay": 0.05, "strength": 1.0}
    marked = str(Path(__file__).parent.parent / "experiments" / "marks_ppo_2robots_visited.yaml")
    assert dry_run(capsys, "--config", marked, "--mark-decay", "0")["marks"]["kind"] == "visited"
    assert dry_run(capsys, "--config", marked, "--mark-decay", "0")["marks"]["decay"] == 0
    assert dry_run(capsys, "--config", marked, "--marks", "off")["marks"] is None
    assert main(["train", "--dry-run", "--marks", "trail"]) == 2
    err = capsys.readouterr().err
    assert "--marks" in err and "'visited', 'target', 'dirt_seen'" in err and len(err.strip().splitlines()) == 1


def test_a_run_trained_with_marks_is_evaluated_on_a_marked_floor(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["train", *TINY, "--episodes", "1", "--marks", "visited", "--out", str(out)]) == 0
    capsys.readouterr()
    assert main(["evaluate", "--policy", f"ppo:{out}", "--episodes", "1"]) == 0
    assert "marks visited" in capsys.readouterr().out


def _advised_command(stderr: str) -> list[str]:
    """The arguments of the swarm-clean command an interrupted run's message tells the user to run."""
    line = stderr.strip().splitlines()[-1]
    command = re.search(r"(?:start it again with|start it with|continue with) (swarm-clean .*?)(?: \(|$)", line)
    assert command, line
    return shlex.split(command.group(1))[1:]


def _metrics_without_time(out: Path) -> list[dict]:
    return [{k: v for k, v in row.items() if k != "wall_time"} for row in RunDir(out).read_metrics()]


@pytest.mark.parametrize("moment", ["before the run began", "before the first episode ended", "in episode 2"])
def test_ctrl_c_at_any_moment_says_what_was_kept_and_its_advice_finishes_the_run(tmp_path, capsys, monkeypatch,
                                                                                 moment):
    args = ["train", *TINY, "--episodes", "3", "--seed", "3"]
    assert main([*args, "--out", str(tmp_path / "reference")]) == 0
    out = tmp_path / "run"
    if moment == "before the run began":
        def interrupt(*_, **__):
            raise KeyboardInterrupt
        monkeypatch.setattr("swarm_clean.learn.train.train", interrupt)
    else:
        from swarm_clean.learn import train as train_module

        play, rounds = train_module.play_round, []

        def interrupt(*a, **k):
            rounds.append(1)
            if len(rounds) == (1 if moment == "before the first episode ended" else 2):
                raise KeyboardInterrupt
            return play(*a, **k)
        monkeypatch.setattr("swarm_clean.learn.train.play_round", interrupt)
    capsys.readouterr()
    assert main([*args, "--out", str(out)]) == 130
    message = capsys.readouterr().err.strip().splitlines()[-1]
    assert f"interrupted {moment}" in message if moment != "in episode 2" else "episodes 1-1 are saved" in message
    monkeypatch.undo()
    assert main(_advised_command(message)) == 0
    assert _metrics_without_time(out) == _metrics_without_time(tmp_path / "reference")


@pytest.fixture
def run_all(experiment_script):
    return experiment_script("run_all")


def test_experiment_configs_are_the_nine_reference_runs(run_all):
    from swarm_clean.learn.config import TrainConfig

    configs = {p.stem: TrainConfig.from_yaml(p) for p in run_all.select([])}
    assert len(configs) == 9
    shape = {name.split("_")[0]: (c.robots, c.arena.rows, c.steps, c.episodes, c.update) for name, c in configs.items()}
    assert shape == {
        "run1": (1, 10, 1000, 300, "episode"), "run2": (1, 10, 1000, 600, "episode"),
        "run3": (1, 10, 2000, 300, "episode"), "run4": (1, 10, 1000, 600, "step"),
        "run5": (1, 10, 50000, 100, "episode"), "run6": (2, 10, 1000, 600, "episode"),
        "run7": (6, 20, 1000, 150, "episode"), "run8": (2, 10, 50000, 150, "every:1000"),
        "run9": (2, 10, 1000, 600, "episode")}
    assert configs["run9_2robots_proximity_penalty"].reward.proximity == -0.5
    assert len({c.seed for c in configs.values()}) == 9


def test_each_variant_config_differs_from_its_reference_run_only_in_what_it_tests(run_all):
    import dataclasses

    from swarm_clean.learn.config import TrainConfig
    from swarm_clean.task.rewards import RewardConfig

    variants = sorted(run_all.HERE.glob("variant_run*.yaml"))
    tested = {}
    for path in variants:
        variant = TrainConfig.from_yaml(path)
        reference = TrainConfig.from_yaml(run_all.select([path.stem.split("_")[1]])[0])
        differs = {f.name for f in dataclasses.fields(variant)
                   if getattr(variant, f.name) != getattr(reference, f.name)} - {"name", "description"}
        if "reward" in differs:
            differs.remove("reward")
            differs |= {f"reward.{f.name}" for f in dataclasses.fields(RewardConfig)
                        if getattr(variant.reward, f.name) != getattr(reference.reward, f.name)}
        tested[path.stem] = differs
    assert tested == {"variant_run5_compass": {"compass"}, "variant_run5_finish_reward": {"reward.finish"},
                      "variant_run5_no_wall_penalty": {"reward.out_of_bounds"}, "variant_run8_compass": {"compass"},
                      "variant_run8_no_wall_penalty": {"reward.out_of_bounds"}}
    assert TrainConfig.from_yaml(run_all.HERE / "variant_run5_no_wall_penalty.yaml").reward.out_of_bounds == 0.0


def test_run_all_selects_by_prefix_and_plans_seeded_folders(tmp_path, run_all):
    picked = run_all.select(["run6", "run1"])
    assert [p.stem.split("_")[0] for p in picked] == ["run6", "run1"]
    with pytest.raises(ValueError, match="run99"):
        run_all.select(["run99"])
    own = tmp_path / "mine.yaml"
    own.write_text("robots: 2\n")
    assert run_all.select([str(own)]) == [own.resolve()]
    jobs = run_all.jobs_for(picked[:1], tmp_path, 0.1, seeds=2)
    assert [(j[1].split("/")[-2:], j[3]) for j in jobs] == [
        (["run6_2robots_1000x600-scale0.1", "seed_6"], 6), (["run6_2robots_1000x600-scale0.1", "seed_7"], 7)]


def test_comm_sweep_conditions_are_twins_of_runs_6_and_7_that_differ_only_in_what_they_compare(tmp_path, run_all):
    import dataclasses

    from swarm_clean.learn.config import TrainConfig

    jobs = run_all.comm_jobs(tmp_path)
    assert len(jobs) == 3 * len(run_all.COMM_SUITE)
    twins = {2: TrainConfig.from_yaml(run_all.select(["run6"])[0]), 6: TrainConfig.from_yaml(run_all.select(["run7"])[0])}
    seen = {2: set(), 6: set()}
    for path, folder, scale, seed in jobs:
        config = TrainConfig.from_yaml(path)
        twin = twins[config.robots]
        assert scale == 1.0 and Path(folder).name == f"seed_{seed}"
        assert seed in range(twin.seed, twin.seed + 3), "the same seeds as the no-communication runs"
        budget = dict(episodes=250) if config.robots == 2 else {}  # 2 robots: where run 6's curve has flattened
        differs = {f.name for f in dataclasses.fields(config)
                   if getattr(config, f.name) != getattr(dataclasses.replace(twin, **budget), f.name)}
        assert differs <= {"name", "description", "comm", "marks", "ppo", "seed"}, (path, differs)
        seen[config.robots].add((config.comm is not None, config.marks is not None, config.ppo != twin.ppo))
    assert seen[2] == {(False, False, False), (True, False, False), (False, True, False), (False, True, True)}
    assert seen[6] == {(True, False, False), (False, True, False), (False, True, True)}  # none: run 7 itself


def test_report_evaluates_each_seed_and_takes_the_baselines_from_a_sibling_seed(tmp_path, run_all, monkeypatch):
    import dataclasses
    import json

    from swarm_clean.analysis import evaluate
    from swarm_clean.learn.config import TrainConfig
    from swarm_clean.maps.arena import ArenaSpec

    config = TrainConfig(name="tiny", robots=2, arena=ArenaSpec(rows=3, cols=3, dirt="all", obstacles="none"),
                         steps=12, episodes=2, checkpoint_every=2)
    for seed in (1, 2):
        train(dataclasses.replace(config, seed=seed), tmp_path / "tiny" / f"seed_{seed}", progress=False)
    ran = []
    real_evaluate = evaluate.evaluate
    monkeypatch.setattr(evaluate, "evaluate", lambda spec, **kw: ran.append(spec) or real_evaluate(spec, **kw))

    entries = run_all.report(tmp_path, evaluate=True)

    assert len(entries) == 2 and all(set(e["evaluation"]) == {"ppo", *run_all.EVAL_POLICIES} for e in entries)
    assert sorted(ran) == sorted([f"ppo:{tmp_path / 'tiny' / 'seed_1'}", f"ppo:{tmp_path / 'tiny' / 'seed_2'}",
                                  *run_all.EVAL_POLICIES])  # the baselines ran once, for seed 1
    first, second = (json.loads((tmp_path / "tiny" / f"seed_{s}" / "evaluation.json").read_text()) for s in (1, 2))
    assert first.pop("checkpoint") == second.pop("checkpoint") == "episode_000002"  # what was evaluated
    # the full entries of what each seed ran, per-episode values included, for swarm-clean runs check
    assert set(first.pop("policies")) == {f"ppo:{tmp_path / 'tiny' / 'seed_1'}", *run_all.EVAL_POLICIES}
    assert set(second.pop("policies")) == {f"ppo:{tmp_path / 'tiny' / 'seed_2'}"}
    assert all(first[p] == second[p] for p in run_all.EVAL_POLICIES)
    # a later report without --evaluate reads the cached evaluations and evaluates nothing
    ran.clear()
    assert [e["evaluation"] for e in run_all.report(tmp_path, evaluate=False)] == [first, second] and not ran
    # the seeds table: PPO over the 2 seeds against random over its 10 episodes
    row = next(line for line in run_all.seeds_table(entries).splitlines() if "| tiny | 1, 2 | tiles_cleaned |" in line)
    delta = np.mean([first["ppo"]["tiles_cleaned"]["mean"], second["ppo"]["tiles_cleaned"]["mean"]]) - \
        first["random"]["tiles_cleaned"]["mean"]
    assert row.split(" | ")[5] == f"{delta:+.1f}"
    (tmp_path / "tiny" / "seed_1" / "evaluation.json").unlink()  # no sibling left: seed 1 runs them itself again
    (tmp_path / "tiny" / "seed_2" / "evaluation.json").rename(tmp_path / "seed_2_evaluation.json")
    run_all.report(tmp_path / "tiny" / "seed_1", evaluate=True)
    again = json.loads((tmp_path / "tiny" / "seed_1" / "evaluation.json").read_text())
    assert all(again[p] == second[p] for p in run_all.EVAL_POLICIES)


def test_seeds_table_judges_ppo_against_random_over_the_seeds_and_leaves_one_seed_unjudged(run_all):
    def entry(config, seed, ppo_tiles):
        evaluation = {"ppo": {"tiles_cleaned": {"mean": ppo_tiles, "std": 1.0}},
                      "random": {"tiles_cleaned": {"mean": 20.0, "std": 3.0}}}
        return {"config": config, "seed": seed, "evaluation": evaluation}

    entries = [entry("three", s, t) for s, t in ((1, 30.0), (2, 31.0), (3, 30.5))] + [entry("one", 4, 40.0)]
    entries.append({"config": "unfinished", "seed": 5})  # no evaluation: no row
    rows = {line.split(" | ")[0].strip("| "): line.split(" | ") for line in run_all.seeds_table(entries).splitlines()[2:]}
    assert set(rows) == {"three", "one"}
    assert rows["three"][1:6] == ["1, 2, 3", "tiles_cleaned", "30.5 ± 0.5", "20.0 ± 3.2", "+10.5"]
    assert rows["three"][7] == "yes" and rows["three"][8] == "< 0.001 |"  # 10.5 tiles, t = 10.2 on ~10 dof
    assert rows["one"][3] == "40.0 (one seed)" and rows["one"][7] == "n/a (one seed)"


def test_resume_restarts_a_folder_stopped_before_its_first_checkpoint(tmp_path, run_all):
    import shutil

    path = _tiny_yaml(tmp_path, episodes=3)
    whole = run_all.run_one(path, str(tmp_path / "whole"), 1.0, 3, resume=False)
    stopped = tmp_path / "stopped"
    run_all.run_one(path, str(stopped), 1.0, 3, resume=False)
    shutil.rmtree(RunDir(stopped).checkpoints_dir)  # as a run stopped before its first checkpoint leaves it
    again = run_all.run_one(path, str(stopped), 1.0, 3, resume=True)
    assert again["episodes"] == whole["episodes"] == 3
    strip = lambda rows: [{k: v for k, v in r.items() if k != "wall_time"} for r in rows]
    assert strip(RunDir(stopped).read_metrics()) == strip(RunDir(tmp_path / "whole").read_metrics())


def _tiny_yaml(tmp_path, episodes=2, checkpoint_every=10):
    import yaml as _yaml

    from swarm_clean.learn.config import TrainConfig
    from swarm_clean.maps.arena import ArenaSpec

    config = TrainConfig(name="tiny", robots=1, arena=ArenaSpec(rows=3, cols=3, dirt="all", obstacles="none"),
                         steps=8, episodes=episodes, checkpoint_every=checkpoint_every)
    path = tmp_path / "tiny.yaml"
    path.write_text(_yaml.safe_dump(config.to_dict()))
    return str(path)


def test_comm_long_continues_each_2_robot_condition_from_its_first_stage_folder(tmp_path, run_all):
    jobs = run_all.comm_long_jobs(tmp_path / "long", first=tmp_path / "first")
    assert len(jobs) == 3 * run_all.COMM_SEEDS
    for config_path, folder, scale, seed, episodes, start in jobs:
        assert episodes == run_all.COMM_LONG_EPISODES == 600 and scale == 1.0
        assert Path(start) == tmp_path / "first" / Path(folder).relative_to(tmp_path / "long")
        assert "2robots" in config_path and "none" not in config_path  # run 6 is the no-communication condition


def test_a_run_continued_from_a_copy_of_a_finished_run_is_the_longer_run_and_leaves_the_original(tmp_path, run_all):
    path = _tiny_yaml(tmp_path, episodes=2, checkpoint_every=1)
    straight = run_all.run_one(path, str(tmp_path / "straight"), 1.0, 4, resume=False, episodes=4)
    first = run_all.run_one(path, str(tmp_path / "first"), 1.0, 4, resume=False)
    before = (tmp_path / "first" / "metrics.csv").read_text()
    longer = run_all.run_one(path, str(tmp_path / "longer"), 1.0, 4, resume=True, episodes=4,
                             start_from=str(tmp_path / "first"))
    assert first["episodes"] == 2 and longer["episodes"] == straight["episodes"] == 4
    assert (tmp_path / "first" / "metrics.csv").read_text() == before  # the first stage is kept as it was
    strip = lambda rows: [{k: v for k, v in r.items() if k != "wall_time"} for r in rows]
    assert strip(RunDir(tmp_path / "longer").read_metrics()) == strip(RunDir(tmp_path / "straight").read_metrics())
    assert not list(tmp_path.glob(".*partial"))
    # an unfinished first stage is refused, naming it, and nothing is created
    unfinished = tmp_path / "unfinished"
    run_all.run_one(path, str(unfinished), 1.0, 4, resume=False)
    (unfinished / "metrics.csv").write_text(before.splitlines(keepends=True)[0] + before.splitlines(keepends=True)[1])
    with pytest.raises(ValueError, match="unfinished has not finished its 2 episodes"):
        run_all.run_one(path, str(tmp_path / "nope"), 1.0, 4, resume=True, episodes=4, start_from=str(unfinished))
    assert not (tmp_path / "nope").exists()


def test_an_evaluation_of_an_earlier_checkpoint_is_not_reported_for_a_run_that_went_on(tmp_path, run_all):
    import json

    path = _tiny_yaml(tmp_path, episodes=2, checkpoint_every=1)
    run_all.run_one(path, str(tmp_path / "tiny" / "seed_4"), 1.0, 4, resume=False)
    [entry] = run_all.report(tmp_path, evaluate=True)
    evaluation_path = tmp_path / "tiny" / "seed_4" / "evaluation.json"
    assert json.loads(evaluation_path.read_text())["checkpoint"] == "episode_000002" and "checkpoint" not in entry["evaluation"]
    run_all.run_one(path, str(tmp_path / "tiny" / "seed_4"), 1.0, 4, resume=True, episodes=3)
    [entry] = run_all.report(tmp_path, evaluate=False)
    assert entry["finished"] and "evaluation" not in entry  # episode 2's evaluation is stale
    [entry] = run_all.report(tmp_path, evaluate=True)
    assert json.loads(evaluation_path.read_text())["checkpoint"] == "episode_000003" and entry["evaluation"]


def test_a_sweep_into_a_folder_keeps_the_results_of_the_runs_it_did_not_run(tmp_path):
    import json

    first = _tiny_yaml(tmp_path, episodes=1)
    second = tmp_path / "other.yaml"
    second.write_text(Path(first).read_text().replace("name: tiny", "name: other"))
    out = tmp_path / "out"
    script = Path(__file__).resolve().parents[1] / "experiments" / "run_all.py"
    for flags in ([first], [str(second)], [first, "--resume"]):  # tiny twice: one row, not two
        done = subprocess.run([sys.executable, str(script), *flags, "--out", str(out)], capture_output=True, text=True)
        assert done.returncode == 0, done.stderr
    table = (out / "results.md").read_text()
    assert table.count("| tiny |") == 1 and table.count("| other |") == 1
    assert sorted(entry["config"] for entry in json.loads((out / "results.json").read_text())) == ["other", "tiny"]


@pytest.mark.slow
@pytest.mark.parametrize("use_ray", [False, True])
def test_run_all_runs_a_small_sweep(tmp_path, use_ray):
    if use_ray:
        pytest.importorskip("ray")
    script = Path(__file__).resolve().parents[1] / "experiments" / "run_all.py"
    flags = ["run1", "--scale", "0.005", "--seeds", "2", "--jobs", "2", "--out", str(tmp_path)]
    done = subprocess.run([sys.executable, str(script), *flags, *(["--ray"] if use_ray else [])],
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    results = (tmp_path / "results.md").read_text()
    assert results.count("| run1_1robot_1000x300 |") == 2
    assert RunDir(tmp_path / "run1_1robot_1000x300-scale0.005" / "seed_2").read_metrics()


def test_train_video_films_an_evaluation_episode_after_training(tmp_path):
    import imageio.v2 as imageio

    from swarm_clean.interfaces.cli import main

    video = tmp_path / "film" / "trained.gif"
    code = main(["train", "--robots", "1", "--arena", "3x3", "--dirt", "all", "--obstacles", "none", "--steps", "5",
                 "--episodes", "2", "--out", str(tmp_path / "run"), "--quiet", "--video", str(video)])
    assert code == 0
    assert len(imageio.mimread(video)) > 5
    assert (video.parent / "floor.png").is_file() and (video.parent / "coverage.png").is_file()


def test_run_all_names_a_missing_report_or_prune_folder_in_one_line(tmp_path, run_all, capsys):
    for flag in ("--report", "--prune"):
        with pytest.raises(SystemExit) as stopped:
            run_all.main([flag, str(tmp_path / "nothing")])
        assert stopped.value.code == 2
        assert f"{flag} {tmp_path / 'nothing'}: no such folder" in capsys.readouterr().err
    with pytest.raises(SystemExit) as stopped:  # alone it would have started the default sweep
        run_all.main(["--evaluate"])
    assert stopped.value.code == 2 and "--evaluate goes with --report DIR" in capsys.readouterr().err
    with pytest.raises(SystemExit) as stopped:
        run_all.main(["--comm", "--comm-long"])
    assert stopped.value.code == 2 and "--comm and --comm-long are separate sweeps" in capsys.readouterr().err
