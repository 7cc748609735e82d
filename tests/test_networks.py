"""The CNN and relational policies: the observation split, training, save/load, size independence, attention."""

import numpy as np
import pytest
import torch
from gymnasium import spaces

from swarm_clean.analysis import attention_maps
from swarm_clean.analysis.evaluate import evaluate
from swarm_clean.core import epuck
from swarm_clean.interfaces import cli
from swarm_clean.learn.acting import TeamActor
from swarm_clean.learn.config import PPOConfig, RelationalConfig, TrainConfig
from swarm_clean.learn.learner import RobotLearner, create_learners
from swarm_clean.learn.loop import LockstepArenas, Timings, play_round
from swarm_clean.learn.networks import ObservationSplit, PatchCNNExtractor, RelationalExtractor
from swarm_clean.learn.train import train
from swarm_clean.maps.arena import ArenaSpec
from swarm_clean.task.environment import make_env
from swarm_clean.task.observations import flat_entries, flat_observation_space, flatten_observation
from swarm_clean.task.tilemaps import TileState

POLICY_TYPES = ("mlp", "cnn", "relational")
SMALL = dict(conv_channels=(4, 8), relational=RelationalConfig(blocks=2, heads=2, width=16), n_epochs=1, batch_size=8)


def small_config(policy, **changes):
    """2 robots on a 6 x 6 floor, 12-step episodes, a small network of type ``policy``."""
    values = dict(name=f"tiny_{policy}", robots=2, arena=ArenaSpec(rows=6, cols=6), steps=12, episodes=2,
                  update="every:6", checkpoint_every=1, epsilon=None, ppo=PPOConfig(policy=policy, **SMALL))
    values.update(changes)
    return TrainConfig(**values)


def observations(env, steps=5, seed=0):
    """Flat observations of every robot over a few random steps of ``env``."""
    rng = np.random.default_rng(seed)
    timestep = env.reset()
    gathered = [flatten_observation(o) for o in timestep.observation]
    for _ in range(steps):
        timestep = env.step(rng.integers(0, 3, env.n_robots))
        gathered += [flatten_observation(o) for o in timestep.observation]
    return torch.as_tensor(np.stack(gathered))


def test_the_layout_slices_the_flat_vector_into_the_observation_entries():
    env = make_env(ArenaSpec(rows=5, cols=5), 2, compass=True, seed=0)
    observation = env.step(np.array([0, 1])).observation[1]
    flat = flatten_observation(observation)
    entries = {key: flat[offset:offset + int(np.prod(shape))].reshape(shape)
               for key, shape, offset in flat_entries(env.observation_spec()[0])}
    assert list(entries) == ["position", "heading", "proximity", "local_map", "nearest_target"]
    assert sum(v.size for v in entries.values()) == flat.size
    np.testing.assert_allclose(entries["position"], observation["position"], rtol=1e-6)
    np.testing.assert_allclose(entries["proximity"] * epuck.IR_MAX_RAW, observation["proximity"], rtol=1e-5)
    np.testing.assert_array_equal(np.round(entries["local_map"] * 3), observation["local_map"])
    np.testing.assert_allclose(entries["nearest_target"], observation["nearest_target"], rtol=1e-6)


def test_the_split_gives_back_the_patch_one_hot_and_the_scalars():
    env = make_env(ArenaSpec(rows=5, cols=5), 1, seed=0)
    timestep = env.reset()
    timestep = env.step(np.array([0]))
    observation = timestep.observation[0]
    split = ObservationSplit(flat_observation_space(env), flat_entries(env.observation_spec()[0]))
    patch, scalars = split(torch.as_tensor(flatten_observation(observation)[None]))
    assert patch.shape == (1, len(TileState), 5, 5)
    np.testing.assert_array_equal(patch[0].argmax(dim=0).numpy(), observation["local_map"])
    assert torch.all(patch.sum(dim=1) == 1)
    assert scalars.shape == (1, 2 + 2 + 8)
    np.testing.assert_allclose(scalars[0, :2].numpy(), observation["position"], rtol=1e-6)


def test_a_patch_shaped_entry_becomes_an_extra_channel():
    side = 5
    layout = [("position", (2,), 0), ("local_map", (side, side), 2), ("marks", (side, side), 2 + side * side)]
    size = 2 + 2 * side * side
    space = spaces.Box(np.zeros(size, np.float32), np.ones(size, np.float32))
    split = ObservationSplit(space, layout)
    marks = np.arange(side * side, dtype=np.float32).reshape(side, side) / 25
    flat = np.concatenate([[0.1, 0.2], np.full(side * side, 1 / 3), marks.ravel()]).astype(np.float32)
    patch, scalars = split(torch.as_tensor(flat[None]))
    assert split.channels == len(TileState) + 1
    np.testing.assert_allclose(patch[0, -1].numpy(), marks)
    assert torch.all(patch[0, int(TileState.DIRTY)] == 1)
    np.testing.assert_allclose(scalars[0].numpy(), [0.1, 0.2])
    assert PatchCNNExtractor(space, layout, conv_channels=(3,)).features_dim == 3 * side * side + 2


def test_relational_attention_is_a_distribution_over_the_cells_and_the_robot():
    env = make_env(ArenaSpec(rows=5, cols=5), 2, seed=0)
    extractor = RelationalExtractor(flat_observation_space(env), flat_entries(env.observation_spec()[0]),
                                    conv_channels=(4,), blocks=2, heads=4, width=16)
    extractor.keep_attention = True
    batch = observations(env, steps=2)
    features = extractor(batch)
    assert features.shape == (len(batch), 16)
    assert extractor.n_entities == 5 * 5 + 1
    assert extractor.attention.shape == (len(batch), 2, 4, 26, 26)
    torch.testing.assert_close(extractor.attention.sum(dim=-1), torch.ones(len(batch), 2, 4, 26))


@pytest.mark.parametrize("policy", POLICY_TYPES)
def test_each_policy_type_trains_and_saves_and_loads_with_identical_actions(policy, tmp_path):
    config = small_config(policy)
    torch.manual_seed(0)
    learners = create_learners(config)
    network = learners[0].model.policy
    before = [p.detach().clone() for p in network.parameters()]
    actor = TeamActor([learner.model.policy for learner in learners])
    arenas = LockstepArenas(config, actor)
    for episode in (1, 2):
        arenas.start([episode], [{}])
        play_round(arenas, learners, actor, config.update_interval, Timings())
    assert any(not torch.equal(a, b) for a, b in zip(before, network.parameters()))  # it learned
    learners[0].save(tmp_path / "robot.zip")
    loaded = RobotLearner.load(tmp_path / "robot.zip")
    expected = {"mlp": "FlattenExtractor", "cnn": "PatchCNNExtractor", "relational": "RelationalExtractor"}[policy]
    assert type(loaded.model.policy.features_extractor).__name__ == expected
    batch = observations(config.make_env(seed=9))
    with torch.no_grad():
        probs = network.get_distribution(batch).distribution.probs
        loaded_probs = loaded.model.policy.get_distribution(batch).distribution.probs
    torch.testing.assert_close(loaded_probs, probs, rtol=0, atol=0)
    assert torch.equal(probs.argmax(dim=1), loaded_probs.argmax(dim=1))


@pytest.mark.parametrize("policy", POLICY_TYPES)
def test_a_policy_trained_on_6x6_with_2_robots_runs_unchanged_on_12x12_with_4(policy, tmp_path):
    train(small_config(policy), tmp_path / "run", progress=False)
    torch.manual_seed(0)  # the robots sample their actions
    big = evaluate(f"ppo:{tmp_path / 'run'}@0", arena=ArenaSpec(rows=12, cols=12), n_robots=4, max_steps=15,
                   episodes=1)
    episode = big.episodes[0]
    assert big.settings.n_robots == 4 and episode.steps == 15
    assert len(episode.stats["cleaned_per_robot"]) == 4
    assert episode.coverage[-1] > episode.coverage[0]  # the robots drove onto new tiles of the bigger floor


@pytest.mark.parametrize("values, named", [
    ({"ppo": {"policy": "transformer"}}, "ppo.policy"),
    ({"ppo": {"policy": "relational", "relational": {"depth": 2}}}, "depth"),
    ({"ppo": {"relational": {"width": 30, "heads": 4}}}, "ppo.relational.width"),
    ({"ppo": {"relational": {"blocks": 0}}}, "ppo.relational.blocks"),
    ({"ppo": {"relational": [2, 2]}}, "ppo.relational"),
    ({"ppo": {"conv_channels": [16, 0]}}, "ppo.conv_channels"),
    ({"ppo": {"policy": "cnn"}, "observation": "paper"}, "ppo.policy"),
])
def test_bad_policy_keys_are_named(values, named):
    with pytest.raises(ValueError, match=named.replace(".", r"\.")):
        TrainConfig.from_dict(values)


def test_policy_settings_round_trip_through_plain_data():
    config = small_config("relational")
    assert TrainConfig.from_dict(config.to_dict()) == config
    assert config.to_dict()["ppo"]["relational"] == {"blocks": 2, "heads": 2, "width": 16}


@pytest.fixture(scope="module")
def relational_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("relational") / "run"
    train(small_config("relational", episodes=1), out, progress=False)
    return out


def test_evaluate_saves_the_attention_of_one_episode_and_draws_it(relational_run, tmp_path, capsys):
    out = tmp_path / "attention.npz"
    assert cli.main(["evaluate", "--policy", f"ppo:{relational_run}", "--episodes", "1", "--max-steps", "8",
                     "--deterministic", "--attention", str(out)]) == 0
    assert "attention weights" in capsys.readouterr().out
    record = attention_maps.load(out)
    assert record["attention"].shape == (8, 2, 2, 2, 26, 26)
    np.testing.assert_allclose(record["attention"].sum(axis=-1), 1.0, rtol=1e-5)
    assert record["tiles"].shape == (8, 2, 2) and record["local_maps"].shape == (8, 2, 5, 5)
    assert record["obstacles"].shape == (6, 6)
    floor = attention_maps.floor_attention(record)
    seen = ~np.isnan(floor)
    assert seen[tuple(record["tiles"][0, 0])] and np.all(floor[seen] > 0)
    assert (tmp_path / "attention.png").stat().st_size > 10_000


def test_attention_of_a_policy_without_it_is_one_line_error(relational_run, tmp_path, capsys):
    assert cli.main(["evaluate", "--policy", "grassfire", "--episodes", "1", "--max-steps", "3",
                     "--attention", str(tmp_path / "a.npz")]) == 2
    err = capsys.readouterr().err
    assert "ppo.policy 'relational'" in err and len(err.strip().splitlines()) == 1
    assert cli.main(["evaluate", "--policy", f"ppo:{relational_run}", "--attention", str(tmp_path / "a.png")]) == 2
    assert "must end in .npz" in capsys.readouterr().err


def test_live_attention_tints_each_robots_patch_in_its_colour(relational_run):
    from swarm_clean.analysis import render
    from swarm_clean.analysis.evaluate import load_fitted_team, resolve_settings, run_episode
    from swarm_clean.sim.mjcf import robot_color

    spec = f"ppo:{relational_run}"
    settings, team = load_fitted_team(spec, resolve_settings(spec, max_steps=3), deterministic=True)
    env = settings.make_env(seed=0)
    live = attention_maps.LiveAttention(team)
    run_episode(env, live.policies, seed=0, max_steps=3)
    tints = live.cells(env.task.layout.shape)
    for robot, policy in enumerate(live.policies):
        mine = [(ix, iy, rgba) for ix, iy, rgba in tints if rgba[:3] == robot_color(robot)[:3]]
        assert mine and all(abs(ix - policy.tile[0]) <= 2 and abs(iy - policy.tile[1]) <= 2 for ix, iy, _ in mine)
        assert max(rgba[3] for _, _, rgba in mine) == pytest.approx(attention_maps.LiveAttention.MAX_ALPHA)
        np.testing.assert_allclose(policy.weights.sum(), 1.0 - float(
            policy.extractor.attention[0, -1, :, -1, -1].mean()), rtol=1e-5)  # the cells' share; the rest is its own
    with render.FloorRenderer(env, (160, 160), overlay=False, tints=live) as renderer:
        tinted = renderer.frame()
        renderer.tints = None
        plain = renderer.frame()
    live.close()
    assert np.abs(tinted.astype(int) - plain).sum(axis=-1).max() > 60
    assert not any(policy.extractor.keep_attention for policy in live.policies)


def test_render_attention_overlay_changes_the_frames_and_needs_a_relational_team(relational_run, tmp_path, capsys):
    import imageio.v2 as imageio

    args = ["render", "--policy", f"ppo:{relational_run}", "--max-steps", "2", "--size", "96x96", "--fps", "5",
            "--deterministic", "--quiet"]
    assert cli.main(args + ["--out", str(tmp_path / "plain.gif")]) == 0
    assert cli.main(args + ["--attention", "--out", str(tmp_path / "tinted.gif")]) == 0
    plain, tinted = (np.stack(imageio.mimread(tmp_path / name)) for name in ("plain.gif", "tinted.gif"))
    assert plain.shape == tinted.shape and not np.array_equal(plain, tinted)
    capsys.readouterr()
    assert cli.main(["render", "--policy", "grassfire", "--robots", "2", "--arena", "6x6", "--max-steps", "1",
                     "--attention", "--quiet", "--out", str(tmp_path / "g.gif")]) == 2
    err = capsys.readouterr().err
    assert "ppo.policy 'relational'" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "g.gif").exists()
