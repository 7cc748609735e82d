"""experiments/comm_tiles.py: the radio and marks conditions pair up with run 6's seeds, and the report compares them with it."""

import json
import shutil
import sys
from pathlib import Path

import pytest

EXPERIMENTS = Path(__file__).resolve().parent.parent / "experiments"
sys.path.insert(0, str(EXPERIMENTS))

import comm_tiles  # noqa: E402


def test_every_condition_trains_run_6_with_the_radio_or_marks_on_run_6s_seeds():
    from swarm_clean.learn.config import TrainConfig

    planned = comm_tiles.jobs(list(comm_tiles.CONDITIONS), 5)
    assert len(planned) == 20
    reference = TrainConfig.from_yaml(EXPERIMENTS / "run6_2robots_1000x600.yaml")
    seeds = sorted(int(p.name.split("_")[1]) for p in comm_tiles.NONE.glob("seed_*"))
    for path, folder, seed in planned:
        config = TrainConfig.from_yaml(path)
        feature = config.comm.mode if config.comm is not None else config.marks.kind
        assert feature in folder and seed in seeds
        assert (config.robots, config.steps, config.episodes, config.update, config.arena) == \
            (reference.robots, reference.steps, reference.episodes, reference.update, reference.arena)


def test_the_report_puts_each_condition_beside_no_marks_with_the_spread_verdict(tmp_path, monkeypatch):
    none, out = tmp_path / "none", tmp_path / "out"
    for source in sorted(comm_tiles.NONE.glob("seed_*/evaluation.json")):
        (none / source.parent.name).mkdir(parents=True)
        shutil.copy(source, none / source.parent.name / "evaluation.json")
        values = json.loads(source.read_text())
        values["ppo"]["steps_to_90"]["mean"] += 400  # far slower than run 6 on every seed
        (out / "marks_ppo_2robots_visited" / source.parent.name).mkdir(parents=True)
        (out / "marks_ppo_2robots_visited" / source.parent.name / "evaluation.json").write_text(json.dumps(values))
    monkeypatch.setattr(comm_tiles, "NONE", none)
    monkeypatch.setattr(comm_tiles, "OUT", out)
    rows = {line.split(" | ")[0]: line for line in comm_tiles.report().splitlines() if line.startswith("| ")}
    assert "| marks `target`" not in rows and "| radio rt-ALOHA p = 0.3, range 2" not in rows  # not run: no row
    visited = rows["| marks `visited`"].split(" | ")
    assert visited[1] == "5"
    assert visited[5].startswith("**+400.0 (p")  # steps vs none: beyond the spread
    assert not visited[4].startswith("**")  # tiles vs none: the same values


def test_an_unknown_condition_is_one_line(capsys):
    with pytest.raises(SystemExit):
        comm_tiles.main(["walls"])
    assert "no condition ['walls']" in capsys.readouterr().err
