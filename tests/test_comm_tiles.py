"""experiments/comm_tiles.py: each team's radio and marks conditions pair up with its no-communication seeds, and the report compares them."""

import dataclasses
import json
import shutil
import sys
from pathlib import Path

import pytest

EXPERIMENTS = Path(__file__).resolve().parent.parent / "experiments"
sys.path.insert(0, str(EXPERIMENTS))

import comm_tiles  # noqa: E402


def _without_feature(config, none):
    return dataclasses.replace(config, name=none.name, description=none.description, comm=None, marks=None)


def test_every_condition_is_its_teams_no_communication_run_with_the_radio_or_marks_on_the_same_seeds():
    from swarm_clean.learn.config import TrainConfig

    planned = comm_tiles.jobs(comm_tiles.CONDITIONS, 5)
    assert len(planned) == 4 * 5 + 2 * 5 + 3 * 5  # 10 robots: their no-communication runs too
    for team in comm_tiles.TEAMS.values():
        none = TrainConfig.from_yaml(EXPERIMENTS / f"{team.none}.yaml")
        assert none.robots == team.robots and none.comm is None and none.marks is None
        mine = [job for job in planned if TrainConfig.from_yaml(job[0]).robots == team.robots]
        seeds = {job[2] for job in mine}
        assert seeds == set(range(team.first_seed, team.first_seed + 5))
        if not team.trains_none:  # the tile suite's runs: the same seeds
            assert seeds == {int(p.name.split("_")[1]) for p in team.none_folder.glob("seed_*")}
        for path, folder, seed, baselines_from in mine:
            config = TrainConfig.from_yaml(path)
            assert folder.endswith(f"{Path(path).stem}/seed_{seed}") and baselines_from == team.baselines_from
            assert _without_feature(config, none) == none
            if Path(path).stem != team.none:
                feature = config.comm.mode if config.comm is not None else config.marks.kind
                assert team.conditions[feature] == Path(path).stem


def test_a_partial_run_has_every_condition_for_its_first_seeds():
    planned = comm_tiles.jobs(["rt_aloha", "visited"], 3, [10])
    assert [(Path(p).stem, seed) for p, _, seed, _ in planned[:3]] == \
        [("team10_20x20", 7), ("comm_ppo_10robots_rt_aloha", 7), ("marks_ppo_10robots_visited", 7)]


def test_the_report_puts_each_condition_beside_none_with_the_spread_verdict_and_the_gains_by_team(tmp_path,
                                                                                                monkeypatch):
    two = comm_tiles.TEAMS[2]
    none, out = tmp_path / "none", tmp_path / "out"
    for source in sorted(two.none_folder.glob("seed_*/evaluation.json")):
        (none / source.parent.name).mkdir(parents=True)
        shutil.copy(source, none / source.parent.name / "evaluation.json")
        values = json.loads(source.read_text())
        values["ppo"]["steps_to_90"]["mean"] += 400  # far slower than none on every seed
        (out / "marks_ppo_2robots_visited" / source.parent.name).mkdir(parents=True)
        (out / "marks_ppo_2robots_visited" / source.parent.name / "evaluation.json").write_text(json.dumps(values))
    monkeypatch.setattr(comm_tiles, "OUT", out)
    monkeypatch.setattr(comm_tiles, "TEAMS", {2: dataclasses.replace(two, none_folder=none),
                                              10: dataclasses.replace(comm_tiles.TEAMS[10], none_folder=out / "x")})
    text = comm_tiles.report()
    rows = {line.split(" | ")[0]: line for line in text.splitlines() if line.startswith("| ")}
    assert not any(line.startswith("| marks `target` | ") and "not run" not in line for line in text.splitlines())
    assert "### 10 robots" not in text  # nothing run: no section
    visited = [line for line in text.splitlines() if line.startswith("| marks `visited` | 5 |")][0].split(" | ")
    assert visited[5].startswith("**+400.0 (p")  # steps vs none: beyond the spread
    assert not visited[4].startswith("**")  # tiles vs none: the same values
    gains = rows["| marks `visited`"].split(" | ")  # the last row of that name: the gains table
    assert gains[1].startswith("**+400.0") and gains[2].strip(" |") == "not run"


def test_an_unknown_condition_or_team_is_one_line(capsys):
    with pytest.raises(SystemExit):
        comm_tiles.main(["walls"])
    assert "no condition ['walls']" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        comm_tiles.main(["--robots", "4"])
    assert "no team of [4] robots; choose from [2, 6, 10]" in capsys.readouterr().err


def test_the_critic_table_appears_once_a_larger_critic_ran_and_compares_marks_with_none_at_each_size(tmp_path,
                                                                                                    monkeypatch):
    two = comm_tiles.TEAMS[2]
    out = tmp_path / "out"
    monkeypatch.setattr(comm_tiles, "OUT", out)
    assert comm_tiles.critic_report() == []  # 2 x 128 alone: the 2-robot table has it
    for source in sorted(two.none_folder.glob("seed_*/evaluation.json")):
        for name, slower in (("critic256_ppo_2robots", 0), ("marks_ppo_2robots_visited_critic256", 300)):
            values = json.loads(source.read_text())
            values["ppo"]["steps_to_90"]["mean"] += slower
            (out / name / source.parent.name).mkdir(parents=True)
            (out / name / source.parent.name / "evaluation.json").write_text(json.dumps(values))
    rows = [line.split(" | ") for line in comm_tiles.critic_report() if line.startswith("| 2 × ")]
    assert [row[0] for row in rows] == ["| 2 × 128", "| 2 × 256"]  # 512 not run: no row
    assert rows[0][3] == "not run"  # no visited marks at 2 x 128 under this OUT
    assert rows[1][1] == "5 / 5" and rows[1][5].startswith("**+300.0") and rows[1][6].startswith("+0.0")
