"""swarm-clean demo: a short variant writes the learning check it prints, with the numbers behind it."""

import json

from swarm_clean.interfaces import cli
from swarm_clean.interfaces.commands import demo


def test_a_short_demo_writes_the_learning_check_and_its_numbers(tmp_path, capsys):
    out = tmp_path / "demo"
    assert cli.main(["demo", "--out", str(out), "--scale", "0.02", "--no-video"]) == 0
    printed = capsys.readouterr().out
    report = json.loads((out / "evaluation.json").read_text())
    learning, policies = report["learning"], report["policies"]
    trained_spec = next(spec for spec in policies if spec.startswith("ppo:"))
    assert learning["trained"] == policies[trained_spec]["team"]["tiles_cleaned"]
    assert learning["random"] == policies["random"]["team"]["tiles_cleaned"]
    assert learning["gap"] == learning["trained"]["mean"] - learning["random"]["mean"]
    spread = max(learning["trained"]["std"], learning["random"]["std"])
    assert learning["shown"] == (learning["gap"] > spread and learning["gap"] >= demo.MIN_GAP)
    assert learning["seeds"] == list(range(1000, 1000 + demo.DEMO_EVAL_EPISODES))
    assert learning["training"]["episodes"] == max(2, round(demo.DEMO_EPISODES * 0.02))
    verdict = f"trained {learning['trained']['mean']:.1f} ± {learning['trained']['std']:.1f} tiles"
    assert verdict in printed and ("learning shown" in printed) == learning["shown"]
    assert not (out / "episode.mp4").exists()  # --no-video skips the rendering step
