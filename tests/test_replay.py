"""The HTML episode replay page: its counters are the episode's stats, it is self-contained and small,
and it plays in a real browser (Debian's headless Chromium, driven by Playwright) without a request."""

import importlib
import json
import os
import re
import shutil

import pytest

import swarm_clean as sc
from swarm_clean.analysis import replay
from swarm_clean.analysis.evaluate import run_episode
from swarm_clean.analysis.registry import load_team
from swarm_clean.maps import rooms
from swarm_clean.task.features.battery import BatteryConfig
from swarm_clean.task.features.marks import MarkConfig
from swarm_clean.task.features.radio import CommConfig

CHROMIUM = "/usr/bin/chromium"


def vacuum_episode(policy: str = "grassfire", steps: int = 60):
    """A recorded episode with every layer on: 3 robots in a generated room, ideal radio, marks, battery."""
    arena = rooms.generate(1, 3, bases=3)
    env = sc.make_env(arena, 3, max_steps=steps, seed=1, comm=CommConfig(mode="ideal", range=4),
                      marks=MarkConfig(kind="visited"), battery=BatteryConfig())
    return env, replay.record_episode(env, load_team(policy, 3), seed=1, title=policy)


def test_the_counters_at_the_last_step_are_the_episodes_stats():
    env, record = vacuum_episode("random")
    stats = env.task.stats()
    counters = replay.final_counters(record.data)
    assert counters["cleaned"] == stats["cleaned_per_robot"]
    assert counters["collisions"] == stats["collisions_per_robot"]
    assert counters["reward"] == [round(r, 2) for r in stats["reward_per_robot"]]
    assert counters["battery"] == [round(100 * level) for level in stats["battery"]["level"]]
    assert record.result.stats == stats and record.data["steps"] == stats["steps"]
    # With one slot per step, a delivery is one (receiver, sender) pair of that step.
    assert sum(len(links) for links in record.data["radio"]["links"]) == stats["comm"]["deliveries"]


def test_recording_changes_nothing_in_the_episode():
    arena = sc.ArenaSpec(rows=6, cols=6, seed=2)
    plain = run_episode(sc.make_env(arena, 2, max_steps=40, seed=4), load_team("random", 2), seed=4)
    recorded = replay.record_episode(sc.make_env(arena, 2, max_steps=40, seed=4), load_team("random", 2), seed=4)
    assert recorded.result.stats == plain.stats
    assert (recorded.result.cleaned_fraction == plain.cleaned_fraction).all()


def test_the_page_is_self_contained(tmp_path):
    _, record = vacuum_episode()
    path = replay.write_page(record, tmp_path / "episode.html")
    text = path.read_text()
    assert "http://" not in text and "https://" not in text and "src=" not in text
    assert "<canvas" in text and "@import" not in text and "url(" not in text
    embedded = re.search(r"const DATA = (.*);\n", text).group(1)
    assert json.loads(embedded.replace("<\\/", "</")) == json.loads(json.dumps(record.data))


def test_a_name_without_html_is_refused(tmp_path):
    with pytest.raises(ValueError, match=r"must end in \.html"):
        replay.write_page({}, tmp_path / "episode.mp4")


@pytest.mark.slow
def test_a_1000_step_6_robot_20x20_episode_fits_in_2_mb(tmp_path):
    # Random robots never finish, and an all-range radio delivers between every pair every step: the
    # largest such page.
    arena = sc.ArenaSpec(rows=20, cols=20, seed=0)
    env = sc.make_env(arena, 6, max_steps=1000, seed=0, comm=CommConfig(mode="ideal"), marks=MarkConfig())
    record = replay.write_episode(env, load_team("random", 6), tmp_path / "big.html", seed=0)
    size = (tmp_path / "big.html").stat().st_size
    print(f"replay page of {record.data['steps']} steps, 6 robots, 20x20 tiles, radio and marks: {size / 1e6:.2f} MB")
    assert record.data["steps"] == 1000
    assert size < 2_000_000


def browser():
    """Playwright's sync API and the path of Debian's chromium; skips without either unless
    SWARM_CLEAN_REQUIRE_CLIENTS is set (CI sets it, so there a missing browser fails the test)."""
    required = bool(os.environ.get("SWARM_CLEAN_REQUIRE_CLIENTS"))
    try:
        sync_api = importlib.import_module("playwright.sync_api")
    except ImportError:
        if required:
            raise
        pytest.skip("playwright is not installed (pip install playwright; it drives Debian's chromium)")
    if shutil.which(CHROMIUM) is None:
        if required:
            raise FileNotFoundError(f"{CHROMIUM} is missing: apt-get install chromium")
        pytest.skip(f"{CHROMIUM} is missing (apt-get install chromium)")
    return sync_api, CHROMIUM


def test_the_page_plays_in_a_browser_and_shows_the_stats_at_the_last_step(tmp_path):
    sync_api, chromium = browser()
    env, record = vacuum_episode()
    stats = env.task.stats()
    path = replay.write_page(record, tmp_path / "episode.html")
    requests, errors = [], []
    with sync_api.sync_playwright() as playwright:
        browser_ = playwright.chromium.launch(executable_path=chromium, args=["--no-sandbox"])
        try:
            page = browser_.new_page()
            page.on("request", lambda request: requests.append(request.url))
            page.on("pageerror", lambda error: errors.append(str(error)))
            page.goto(path.as_uri())
            replay_state = page.evaluate("window.replay")
            cols, rows = env.task.layout.shape
            assert (replay_state["robots"], replay_state["tiles"]) == (3, cols * rows)
            assert replay_state["drawn"]["robots"] == 3 and replay_state["drawn"]["tiles"] == cols * rows
            page.locator("#step").fill(str(record.data["steps"]))
            assert page.evaluate("window.replay.step") == stats["steps"]

            def shown(field):
                return [page.locator(f"td[data-robot='{r}'][data-field='{field}']").inner_text().strip()
                        for r in range(3)]

            assert shown("cleaned") == [str(c) for c in stats["cleaned_per_robot"]]
            assert shown("collisions") == [str(c) for c in stats["collisions_per_robot"]]
            assert shown("reward") == [f"{r:.2f}" for r in stats["reward_per_robot"]]
            assert shown("battery") == [str(round(100 * level)) for level in stats["battery"]["level"]]
            assert page.evaluate("window.replay.drawn.links") == len(record.data["radio"]["links"][-1])
            page.locator("#play").click()  # plays from the start again
            page.wait_for_function("window.replay.step > 0")
            page.screenshot(path=str(tmp_path / "episode.png"))
        finally:
            browser_.close()
    assert (tmp_path / "episode.png").stat().st_size > 0
    assert errors == []
    assert requests == [path.as_uri()]


def test_render_and_evaluate_write_replay_pages(tmp_path, capsys):
    from swarm_clean.interfaces.cli import main

    out = tmp_path / "render.html"
    assert main(["render", "--policy", "grassfire", "--robots", "2", "--arena", "6x6", "--max-steps", "30",
                 "--out", str(out)]) == 0
    assert f"wrote {out}" in capsys.readouterr().out and "<canvas" in out.read_text()
    out = tmp_path / "evaluate.html"
    assert main(["evaluate", "--policy", "grassfire", "--policy", "random", "--robots", "2", "--arena", "6x6",
                 "--max-steps", "30", "--episodes", "2", "--replay", str(out)]) == 0
    data = json.loads(re.search(r"const DATA = (.*);\n", out.read_text()).group(1))
    assert data["title"] == "grassfire" and data["seed"] == 0  # the first policy's first episode


@pytest.mark.parametrize("argv, named", [
    (["render", "--policy", "random", "--out", "{tmp}/x.htm"], "--out"),
    (["render", "--policy", "random", "--episodes", "2", "--out", "{tmp}/x.html"], "--episodes"),
    (["evaluate", "--policy", "random", "--replay", "{tmp}/x.mp4"], "--replay"),
])
def test_a_bad_replay_path_is_one_line(tmp_path, capsys, argv, named):
    from swarm_clean.interfaces.cli import main

    assert main([a.format(tmp=tmp_path) for a in argv]) == 2
    error = capsys.readouterr().err
    assert named in error and len(error.strip().splitlines()) == 1 and "Traceback" not in error
    assert not list(tmp_path.iterdir())
