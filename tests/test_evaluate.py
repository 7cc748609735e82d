"""The evaluation harness and `swarm-clean evaluate`: fair comparisons, the JSON shape, clear errors."""

import csv
import hashlib
import importlib.metadata
import json

import numpy as np
import pytest

import swarm_clean as sc
from swarm_clean.analysis.evaluate import METRICS, audit_problems, compare, evaluate, run_episode, steps_to
from swarm_clean.analysis.registry import load_team
from swarm_clean.interfaces import cli

SMALL = sc.ArenaSpec(6, 6, dirt="all", obstacles="reference")


@pytest.fixture(scope="module")
def baselines():
    return compare(["grassfire", "boustrophedon", "random"], arena=SMALL, max_steps=120, episodes=2, seed=0)


def test_random_is_clearly_worse_than_the_planners_on_the_same_seeds(baselines):
    summary = {spec: e.summary()["team"] for spec, e in baselines.items()}
    for planner in ("grassfire", "boustrophedon"):
        assert summary[planner]["reached_100"] == 1.0
        assert summary["random"]["tiles_cleaned"]["mean"] < 0.6 * summary[planner]["tiles_cleaned"]["mean"]
        assert summary["random"]["steps_to_90"]["mean"] > summary[planner]["steps_to_90"]["mean"]
    starts = {spec: [e.cleaned_fraction[0] for e in ev.episodes] for spec, ev in baselines.items()}
    assert starts["grassfire"] == starts["random"]  # same seeds, same start tiles


def test_the_json_summary_has_the_documented_shape(baselines):
    summary = baselines["grassfire"].summary()
    assert set(summary) == {"team", "robots", "episodes", "backend", "version"}  # "checkpoint" only for ppo:
    assert summary["backend"] == "physics" and summary["version"] == importlib.metadata.version("swarm_clean")
    assert len(summary["robots"]) == 1
    for entry in [summary["team"], *summary["robots"]]:
        assert set(entry) == set(METRICS)
        assert isinstance(entry["reached_100"], float)
        for metric in ("tiles_cleaned", "steps_to_90", "steps_to_100", "collisions"):
            assert set(entry[metric]) == {"mean", "std"}
    assert summary["robots"][0] == summary["team"]  # one robot: its own figures are the team's


def test_the_json_keeps_every_episode_with_its_seed_and_the_means_recompute_from_them():
    evaluation = evaluate("grassfire", arena=sc.ArenaSpec(5, 5, obstacles="none"), n_robots=2, max_steps=30,
                          episodes=3, seed=4, comm={"mode": "ideal"})
    summary = json.loads(json.dumps(evaluation.summary()))  # what a file holds
    episodes = summary["episodes"]
    assert [e["seed"] for e in episodes] == [4, 5, 6]
    assert [e["team"] for e in episodes] == [e.team_metrics() for e in evaluation.episodes]
    assert all(len(e["robots"]) == 2 and set(e["robots"][0]) == set(METRICS) for e in episodes)
    assert all(e["features"]["comm"]["slots"] == e["steps"] for e in episodes)  # the radio's figures, per episode
    for metric in ("tiles_cleaned", "steps_to_90", "collisions"):
        values = [e["team"][metric] for e in episodes]
        assert summary["team"][metric] == {"mean": pytest.approx(np.mean(values)), "std": pytest.approx(np.std(values))}
    robot_1 = [e["robots"][1]["tiles_cleaned"] for e in episodes]
    assert summary["robots"][1]["tiles_cleaned"]["mean"] == pytest.approx(np.mean(robot_1))
    assert summary["team"]["reached_100"] == pytest.approx(np.mean([e["team"]["reached_100"] for e in episodes]))
    assert audit_problems(summary) == []
    episodes[1]["team"]["tiles_cleaned"] += 1  # a value edited after the fact
    assert [p.split(",")[0] for p in audit_problems(summary)] == [
        f"team tiles_cleaned {part} is {summary['team']['tiles_cleaned'][part]}" for part in ("mean", "std")]


def test_same_seed_gives_the_same_evaluation():
    runs = [evaluate("random", arena=sc.ArenaSpec(5, 5, obstacles="none"), max_steps=40, episodes=2, seed=7)
            for _ in range(2)]
    assert runs[0].summary() == runs[1].summary()
    other = evaluate("random", arena=sc.ArenaSpec(5, 5, obstacles="none"), max_steps=40, episodes=2, seed=8)
    assert other.summary() != runs[0].summary()


def test_steps_to_counts_a_run_that_never_gets_there_as_max_steps():
    curve = np.array([0.0, 0.5, 0.92, 0.95])
    assert steps_to(curve, 0.9, 100) == 2
    assert steps_to(curve, 1.0, 100) == 100


def test_a_mixed_team_runs_and_reports_each_robot():
    evaluation = evaluate("0=grassfire,1=random", arena=SMALL, n_robots=2, max_steps=60, episodes=1)
    robots = evaluation.summary()["robots"]
    assert len(robots) == 2
    assert robots[0]["tiles_cleaned"]["mean"] > robots[1]["tiles_cleaned"]["mean"]
    team = evaluation.summary()["team"]["tiles_cleaned"]["mean"]
    assert team == robots[0]["tiles_cleaned"]["mean"] + robots[1]["tiles_cleaned"]["mean"]


def test_the_harness_picks_the_wheels_mode_braitenberg_declares():
    evaluation = evaluate("braitenberg", arena=sc.ArenaSpec(5, 5, obstacles="none"), max_steps=30, episodes=1)
    assert evaluation.settings.action_mode == "wheels"
    assert evaluation.episodes[0].steps == 30


def test_run_episode_refuses_a_team_that_does_not_fit_the_env():
    env = sc.make_env(sc.ArenaSpec(5, 5), 2, max_steps=5, seed=0)
    with pytest.raises(ValueError, match="1 policies for 2 robots"):
        run_episode(env, [sc.load_policy("grassfire")])
    with pytest.raises(ValueError, match="'wheels' mode but the env was built with action_mode='discrete'"):
        run_episode(env, load_team("braitenberg", 2))


def test_a_malformed_action_names_the_robot_and_what_is_expected():
    class TwoNumbers:
        def reset(self, robot_id, env_spec):
            pass

        def act(self, observation):
            return [0, 1]

    env = sc.make_env(sc.ArenaSpec(5, 5), 1, max_steps=5, seed=0)
    with pytest.raises(ValueError, match="robot 0's policy TwoNumbers returned .*one int"):
        run_episode(env, [TwoNumbers()])


def test_private_map_timing_lags_the_team_without_radio():
    """Per robot, steps_to_100 is when that robot knows the floor is clean: later than the team, alone."""
    evaluation = evaluate("grassfire", arena=sc.ArenaSpec(5, 5, dirt="all", obstacles="none"), n_robots=2,
                          max_steps=80, episodes=1)
    summary = evaluation.summary()
    assert summary["team"]["reached_100"] == 1.0
    for robot in summary["robots"]:
        assert robot["steps_to_100"]["mean"] >= summary["team"]["steps_to_100"]["mean"]


# --- command line --------------------------------------------------------------------------------

CUSTOM_POLICY = '''
import swarm_clean as sc

class TurnAtWalls:
    def reset(self, robot_id, env_spec):
        pass

    def act(self, observation):
        ahead = observation["local_map"][3, 2] if observation["heading"][1] > 0.5 else 0
        return sc.TURN_LEFT if ahead == sc.TileState.OBSTACLE else sc.FORWARD
'''


def test_cli_runs_a_policy_file_outside_the_repository_and_writes_json_and_csv(tmp_path, capsys):
    policy_file = tmp_path / "outside.py"
    policy_file.write_text(CUSTOM_POLICY)
    spec = f"{policy_file}:TurnAtWalls"
    out_json, out_csv, out_plot = tmp_path / "r.json", tmp_path / "r.csv", tmp_path / "r.png"
    code = cli.main(["evaluate", "--policy", spec, "--policy", "grassfire", "--robots", "2", "--arena", "5x5",
                     "--dirt", "all", "--obstacles", "none", "--max-steps", "30", "--episodes", "2",
                     "--json", str(out_json), "--csv", str(out_csv), "--plot", str(out_plot)])
    assert code == 0
    printed = capsys.readouterr().out
    assert spec in printed and "robot 1" in printed
    results = json.loads(out_json.read_text())
    assert list(results) == [spec, "grassfire"]
    assert len(results[spec]["robots"]) == 2
    rows = list(csv.DictReader(out_csv.open()))
    assert len(rows) == 2 * 2 * 3  # policies x episodes x (team + 2 robots)
    assert out_plot.stat().st_size > 0


@pytest.mark.parametrize("argv, message", [
    (["--policy", "no_such_policy"], "not a built-in"),
    (["--policy", "missing_file.py:Cls"], "file 'missing_file.py' not found"),
    (["--policy", "grassfire", "--arena", "5by5"], "--arena"),
    (["--policy", "grassfire", "--dirt", "lots"], "--dirt"),
    (["--policy", "0=grassfire,1=braitenberg", "--robots", "2"], "mixes action modes"),
])
def test_cli_reports_a_bad_spec_in_one_line_without_a_traceback(argv, message, capsys):
    assert cli.main(["evaluate", *argv, "--episodes", "1", "--max-steps", "5"]) == 2
    error = capsys.readouterr().err
    assert message in error
    assert len(error.strip().splitlines()) == 1 and "Traceback" not in error


def test_compare_needs_two_policies(capsys):
    assert cli.main(["compare", "grassfire"]) == 2
    assert "at least two" in capsys.readouterr().err


# --- trained PPO robots --------------------------------------------------------------------------

@pytest.fixture(scope="module")
def ppo_run(tmp_path_factory):
    """A one-episode, 2-robot run on a 3 x 3 floor (seconds): enough to load its checkpoints."""
    from swarm_clean.learn.config import PPOConfig, TrainConfig
    from swarm_clean.learn.train import train

    config = TrainConfig(name="tiny", robots=2, arena=sc.ArenaSpec(rows=3, cols=3, dirt="all", obstacles="none"),
                         steps=6, episodes=1, update="episode", ppo=PPOConfig(n_epochs=1, batch_size=4))
    out = tmp_path_factory.mktemp("ppo") / "run"
    train(config, out, progress=False)
    return out


def test_a_ppo_run_is_evaluated_on_the_arena_and_team_it_trained_on(ppo_run, tmp_path, capsys):
    out_json = tmp_path / "ppo.json"
    assert cli.main(["evaluate", "--policy", f"ppo:{ppo_run}", "--episodes", "1", "--deterministic",
                     "--json", str(out_json)]) == 0
    assert "2 robot(s) on 3x3 tiles" in capsys.readouterr().out
    assert len(json.loads(out_json.read_text())[f"ppo:{ppo_run}"]["robots"]) == 2


def test_ppo_robots_join_mixed_teams_and_lend_one_robot_to_all(ppo_run):
    arena = sc.ArenaSpec(4, 4, dirt="all", obstacles="none")
    mixed = evaluate(f"0=ppo:{ppo_run},1=grassfire", max_steps=10, episodes=1, deterministic=True)
    assert mixed.settings.n_robots == 2 and mixed.settings.arena.rows == 3
    team = evaluate(f"ppo:{ppo_run}@1", arena=arena, n_robots=3, max_steps=10, episodes=1, deterministic=True)
    assert len(team.summary()["robots"]) == 3
    with pytest.raises(ValueError, match="has no robot 2; use ppo:.*@K"):
        evaluate(f"ppo:{ppo_run}", arena=arena, n_robots=3, max_steps=10, episodes=1)


def test_baselines_beside_a_ppo_run_play_the_env_it_trained_in_compass_and_perception_included(tmp_path):
    from swarm_clean.analysis.evaluate import compare, shared_settings
    from swarm_clean.learn.config import PPOConfig, TrainConfig
    from swarm_clean.learn.train import train

    config = TrainConfig(name="compass", robots=1, arena=sc.ArenaSpec(rows=3, cols=3, dirt="all", obstacles="none"),
                         steps=6, episodes=1, update="episode", ppo=PPOConfig(n_epochs=1, batch_size=4),
                         compass=True, perception="tile", patch_radius=1)
    train(config, tmp_path / "run", progress=False)
    spec = f"ppo:{tmp_path / 'run'}"
    settings = shared_settings([spec, "random"])
    assert (settings.compass, settings.perception, settings.patch_radius) == (True, "tile", 1)
    assert settings.action_mode is None and settings.observation is None
    results = compare([spec, "random", "grassfire"], settings=settings, episodes=1, max_steps=6)
    assert all(evaluation.settings.compass and evaluation.settings.perception == "tile"
               for evaluation in results.values())


def test_a_ppo_folder_without_a_run_says_so(tmp_path):
    with pytest.raises(ValueError, match="no training run"):
        evaluate(f"ppo:{tmp_path}", episodes=1)


def test_comm_flag_builds_the_radio_and_names_a_bad_key():
    import math

    from swarm_clean.interfaces.commands.evaluate import parse_comm_arg

    radio = parse_comm_arg("rt_aloha,p=0.3,range=inf,carrier_sense=false")
    assert (radio.mode, radio.p, radio.range, radio.carrier_sense) == ("rt_aloha", 0.3, math.inf, False)
    assert parse_comm_arg("off") is None
    with pytest.raises(ValueError, match=r"--comm=.*unknown comm key\(s\) \['q'\]"):
        parse_comm_arg("ideal,q=1")
    with pytest.raises(ValueError, match="KEY=VALUE"):
        parse_comm_arg("ideal,range")


def test_evaluate_video_films_the_first_episode_with_pictures(tmp_path):
    import imageio.v2 as imageio

    from swarm_clean.interfaces.cli import main

    video = tmp_path / "eval" / "first.gif"
    assert main(["evaluate", "--policy", "grassfire", "--arena", "4x4", "--dirt", "all", "--obstacles", "none",
                 "--max-steps", "8", "--episodes", "1", "--video", str(video)]) == 0
    frames = imageio.mimread(video)
    assert len(frames) > 8  # frames during the motion, not one per decision
    assert (video.parent / "floor.png").is_file() and (video.parent / "coverage.png").is_file()


def test_a_ppo_evaluation_records_the_checkpoint_it_loaded_and_its_hash(ppo_run):
    from swarm_clean.learn.trained import load_run

    summary = evaluate(f"ppo:{ppo_run}@1", episodes=1, seed=0).summary()
    folder = load_run(ppo_run).checkpoint
    assert summary["checkpoint"]["path"] == str(folder)
    digest = hashlib.sha256()
    for name in ("robot_0.zip", "robot_1.zip", "state.pt"):  # the documented order: robots by id, then state.pt
        digest.update(name.encode() + b"\0" + (folder / name).read_bytes())
    assert summary["checkpoint"]["sha256"] == digest.hexdigest()


def test_ppo_evaluation_gives_the_same_numbers_on_every_call(ppo_run):
    import torch

    first = evaluate(f"ppo:{ppo_run}", episodes=2, seed=0)
    torch.rand(1000)  # whatever else drew from torch's global generator in between
    again = evaluate(f"ppo:{ppo_run}", episodes=2, seed=0)
    assert [e.stats for e in first.episodes] == [e.stats for e in again.episodes]
    assert first.summary() == again.summary()
    other_seed = evaluate(f"ppo:{ppo_run}", episodes=2, seed=7)
    assert [e.stats for e in other_seed.episodes] != [e.stats for e in first.episodes]


def test_cli_evaluate_of_a_ppo_run_writes_the_same_json_twice(ppo_run, tmp_path, capsys):
    outputs = []
    for name in ("a.json", "b.json"):
        assert cli.main(["evaluate", "--policy", f"ppo:{ppo_run}", "--episodes", "3", "--seed", "0",
                         "--json", str(tmp_path / name)]) == 0
        outputs.append((tmp_path / name).read_text())
    assert outputs[0] == outputs[1]


@pytest.mark.parametrize("argv, flag", [
    (["--seed", "-5"], "--seed"),
    (["--episodes", "0"], "--episodes"),
    (["--max-steps", "0"], "--max-steps"),
    (["--robots", "0"], "--robots"),
    (["--tile-size", "inf"], "--tile-size"),
    (["--arena", "3x3", "--rows", "4"], "--rows"),
])
def test_cli_evaluate_names_the_bad_flag_in_one_line(argv, flag, capsys):
    assert cli.main(["evaluate", "--policy", "grassfire", *argv]) == 2
    error = capsys.readouterr().err
    assert flag in error and len(error.strip().splitlines()) == 1 and "Traceback" not in error


@pytest.mark.parametrize("flag, name", [("--json", "r.json"), ("--csv", "r.csv"), ("--plot", "r.png"),
                                        ("--video", "r.mp4")])
def test_unwritable_outputs_fail_before_the_evaluation_runs(tmp_path, capsys, monkeypatch, flag, name):
    from swarm_clean.interfaces.commands import evaluate as command

    monkeypatch.setattr(command, "compare", lambda *a, **k: pytest.fail("evaluated before checking the paths"))
    for path in (f"/proc/{name}", str(tmp_path)):  # not creatable; a folder
        assert cli.main(["evaluate", "--policy", "grassfire", flag, path]) == 2
        error = capsys.readouterr().err
        assert flag in error and len(error.strip().splitlines()) == 1


def test_a_huge_team_range_is_refused_before_it_is_expanded():
    import tracemalloc

    tracemalloc.start()
    with pytest.raises(ValueError, match=r"assigns robot\(s\) 2\.\.9999999, but the team has 2") as caught:
        load_team("0-9999999=random", 2)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert peak < 10 ** 7 and len(str(caught.value)) < 300


def test_load_policy_names_a_spec_that_is_not_a_string():
    with pytest.raises(ValueError, match="policy spec must be a non-empty string"):
        sc.load_policy(None)


def test_marks_flags_lay_marks_of_the_kind_and_decay_given():
    from swarm_clean.interfaces.commands.evaluate import settings_from_args
    from swarm_clean.task.features.marks import MarkConfig

    args = cli.build_parser().parse_args(["evaluate", "--policy", "grassfire", "--arena", "4x4", "--dirt", "all",
                                          "--obstacles", "none", "--marks", "target", "--mark-decay", "0.2"])
    settings = settings_from_args(args, args.policy)
    assert settings.marks == MarkConfig(kind="target", decay=0.2)
    result = evaluate("grassfire", settings=settings, max_steps=6, episodes=1)
    assert result.episodes[0].stats["marks"]["deposits"] == 6  # one robot, one deposit per step
    unmarked = settings_from_args(cli.build_parser().parse_args(["evaluate", "--policy", "grassfire"]), ["grassfire"])
    assert unmarked.marks is None


@pytest.mark.parametrize("argv, named", [
    (["--marks", "pheromone"], "'visited', 'target', 'dirt_seen'"),
    (["--mark-decay", "-0.1", "--marks", "visited"], "--mark-decay"),
    (["--mark-decay", "0.1"], "--marks KIND (visited | target | dirt_seen)"),
    (["--marks", "off", "--mark-decay", "0.1"], "--marks off"),
])
def test_bad_marks_flags_fail_in_one_line_naming_the_kinds(argv, named, capsys):
    assert cli.main(["evaluate", "--policy", "grassfire", "--episodes", "1", *argv]) == 2
    error = capsys.readouterr().err
    assert named in error and len(error.strip().splitlines()) == 1 and "Traceback" not in error
