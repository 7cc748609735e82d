"""Marks in a batch of tile arenas: B arenas equal B single tile envs with marks, seed for seed, bit for bit."""

import numpy as np
import pytest

import swarm_clean as sc
from swarm_clean.task.batch import BatchEnv, episode_seed
from swarm_clean.task.environment import make_env
from swarm_clean.task.looped import LoopedBatchEnv
from swarm_clean.task.observations import global_state
from tests.test_batch import _same

FLOORS = {2: sc.ArenaSpec(rows=6, cols=7, dirt=0.3, obstacles=3, seed=4),
          6: sc.ArenaSpec(rows=7, cols=8, dirt=0.3, obstacles=2, seed=5)}


def _single(arena, n_robots, seed, b, k, **options):
    """Arena b's k-th episode as its own tile env, reset: (env, first timestep)."""
    env = make_env(arena, n_robots, seed=episode_seed(seed, b, k), backend="tiles", **options)
    return env, env.reset()


def _same_state_and_stats(batch, b, env):
    assert np.array_equal(batch.state()[b], global_state(env))
    assert batch.stats(b) == env.task.stats()


@pytest.mark.parametrize("n_robots", [2, 6])
@pytest.mark.parametrize("marks, options", [
    (sc.MarkConfig(kind="visited", decay=0.1), {}),
    (sc.MarkConfig(kind="target", decay=0.05), {"perception": "tile", "patch_radius": 1}),
    (sc.MarkConfig(kind="dirt_seen", decay=0.3, strength=2.0), {"compass": True, "blocked": True}),
    (sc.MarkConfig(kind="target", decay=0.0), {"observation": "portable", "ego_map": True}),
])
def test_batched_marks_equal_separate_tile_envs_step_by_step_through_autoreset(n_robots, marks, options):
    B, seed, max_steps = 3, 7, 12
    arena = FLOORS[n_robots]
    batch = sc.make_batch_env(arena, n_robots, n_arenas=B, seed=seed, max_steps=max_steps, marks=marks, **options)
    assert isinstance(batch, BatchEnv) and batch.marks is not None  # vectorised, not LoopedBatchEnv
    options = dict(options, max_steps=max_steps, marks=marks)
    singles = [_single(arena, n_robots, seed, b, 0, **options) for b in range(B)]
    episodes = [0] * B
    observation = batch.reset()
    rng = np.random.default_rng(1)
    deposits = restarts = ends = 0
    for _ in range(3 * max_steps):
        for b, (env, timestep) in enumerate(singles):
            _same(observation, b, timestep.observation)
            for key, value in observation.items():
                assert value.dtype == timestep.observation[0][key].dtype, key
            _same_state_and_stats(batch, b, env)
        actions = rng.integers(0, 3, size=(B, n_robots))
        observation, reward, terminated, truncated = batch.step(actions)
        for b in range(B):
            env, _ = singles[b]
            if batch.first[b]:  # next-step autoreset: this step started its next episode
                episodes[b] += 1
                singles[b] = env, timestep = _single(arena, n_robots, seed, b, episodes[b], **options)
                assert reward[b].tolist() == [0.0] * n_robots and not terminated[b] and not truncated[b]
                restarts += 1
                continue
            timestep = env.step(actions[b])
            singles[b] = env, timestep
            assert np.array_equal(reward[b], timestep.reward)
            assert terminated[b] == (timestep.last() and timestep.discount == 0.0)
            assert truncated[b] == (timestep.last() and timestep.discount == 1.0)
            ends += int(timestep.last())
            deposits = max(deposits, env.task.stats()["marks"]["deposits"])
    assert restarts >= B and ends >= B and deposits > 0


@pytest.mark.parametrize("kind", ["visited", "target", "dirt_seen"])
def test_same_step_autoreset_keeps_the_marks_last_observation_and_stats(kind):
    marks = sc.MarkConfig(kind=kind, decay=0.2)
    kwargs = {"arena": FLOORS[2], "n_robots": 2, "n_arenas": 2, "seed": 3, "max_steps": 6, "marks": marks}
    nxt, same = sc.make_batch_env(**kwargs), sc.make_batch_env(**kwargs, autoreset="same_step")
    nxt.reset(), same.reset()
    actions = np.array([[0, 1], [2, 0]])
    for _ in range(5):
        nxt.step(actions), same.step(actions)
    last, _, _, _ = nxt.step(actions)
    restarted, _, _, _ = same.step(actions)
    assert same.first.all()
    for key in last:
        assert np.array_equal(same.final_observation[key], last[key]), key
    assert same.final_stats[0] == nxt.stats(0) and same.final_stats[0]["marks"]["deposits"] > 0
    assert same.stats(0)["marks"] == {"deposits": 0, "reads": 0, "tiles_marked": 0, "tiles_ever_marked": 0}
    assert not restarted["marks"].any()  # a new episode starts on a bare floor
    first, _, _, _ = nxt.step(actions)
    for key in first:
        assert np.array_equal(restarted[key], first[key]), key


def test_begin_plays_each_arenas_own_seed_with_marks():
    marks = sc.MarkConfig(kind="dirt_seen", decay=0.1)
    batch = sc.make_batch_env(FLOORS[2], 2, n_arenas=2, autoreset="off", marks=marks, max_steps=8)
    observation = batch.begin([5, 9])
    singles = [make_env(FLOORS[2], 2, seed=seed, backend="tiles", marks=marks, max_steps=8) for seed in (5, 9)]
    timesteps = [env.reset() for env in singles]
    actions = np.array([[0, 0], [1, 0]])
    for _ in range(8):
        for b, env in enumerate(singles):
            _same(observation, b, timesteps[b].observation)
            _same_state_and_stats(batch, b, env)
        observation, _, _, _ = batch.step(actions)
        timesteps = [env.step(actions[b]) for b, env in enumerate(singles)]


def test_marks_with_a_feature_the_batch_lacks_still_step_single_envs():
    batch = sc.make_batch_env(n_robots=2, n_arenas=2, seed=0, marks={"kind": "visited"}, comm={"mode": "ideal"})
    assert isinstance(batch, LoopedBatchEnv)


def test_a_bad_marks_value_is_a_one_line_error():
    with pytest.raises(ValueError, match="make_batch_env.marks") as error:
        sc.make_batch_env(n_robots=2, n_arenas=2, marks="visited")
    assert "\n" not in str(error.value)
    with pytest.raises(ValueError, match="unknown marks key"):
        sc.make_batch_env(n_robots=2, n_arenas=2, marks={"kind": "visited", "fade": 0.1})


def test_the_vec_env_view_flattens_the_marks_patch():
    venv = sc.sb3_vec_env(n_robots=2, n_arenas=3, seed=0, max_steps=5, marks={"kind": "target"})
    assert isinstance(venv.batch, BatchEnv)
    obs = venv.reset()
    assert obs.shape == (6, venv.observation_space.shape[0]) and venv.observation_space.contains(obs[0])
    for _ in range(6):
        venv.step_async(np.zeros(6, np.int64))
        obs, _, _, _ = venv.step_wait()
        assert all(venv.observation_space.contains(row) for row in obs)
