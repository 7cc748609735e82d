"""The radio in a batch of tile arenas: B arenas equal B single tile envs with a radio, seed for seed, bit for bit."""

import math

import numpy as np
import pytest

import swarm_clean as sc
from swarm_clean.task.batch import BatchEnv
from swarm_clean.task.environment import make_env
from swarm_clean.task.features.radio import CommConfig
from tests.test_batch import _same
from tests.test_batch_marks import FLOORS, _same_state_and_stats, _single

MODES = {
    "ideal": CommConfig(mode="ideal", range=2.0),
    "ideal_everyone": CommConfig(mode="ideal", range=math.inf, max_age=3),
    "random_error": CommConfig(mode="random_error", range=3.0, error=0.4),
    "random_error_everyone": CommConfig(mode="random_error", range=math.inf, error=0.2, slots_per_step=2),
    "rt_aloha": CommConfig(mode="rt_aloha", range=2.5, p=0.3),
    "rt_aloha_everyone": CommConfig(mode="rt_aloha", range=math.inf, p=0.5, error=0.1, slots_per_step=3),
    "rt_aloha_no_sense": CommConfig(mode="rt_aloha", range=3.0, p=0.4, carrier_sense=False, max_age=5),
    "rt_aloha_no_sense_everyone": CommConfig(mode="rt_aloha", range=math.inf, p=0.3, carrier_sense=False),
}


def _play(comm, n_robots, options, B=3, seed=7, max_steps=12):
    """A batch with the radio ``comm`` against B single envs (``play``), on ``FLOORS[n_robots]``; the radio delivers."""
    options = dict(options, comm=comm)
    play(FLOORS[n_robots], n_robots, options, lambda stats: stats["comm"]["deliveries"], B, seed, max_steps)


def play(arena, n_robots, options, happened, B=3, seed=7, max_steps=12):
    """Steps a vectorised batch and B single tile envs side by side through next-step auto-reset, checking every
    observation, reward, ending, state, stats and private map; ``happened(stats)`` must be > 0 in some episode."""
    batch = sc.make_batch_env(arena, n_robots, n_arenas=B, seed=seed, max_steps=max_steps, **options)
    assert isinstance(batch, BatchEnv)  # vectorised, not LoopedBatchEnv
    options = dict(options, max_steps=max_steps)
    singles = [_single(arena, n_robots, seed, b, 0, **options) for b in range(B)]
    episodes = [0] * B
    observation = batch.reset()
    rng = np.random.default_rng(1)
    seen = restarts = ends = 0
    for _ in range(3 * max_steps):
        for b, (env, timestep) in enumerate(singles):
            _same(observation, b, timestep.observation)
            _same_state_and_stats(batch, b, env)
            r, (cols, rows) = batch.patch_radius, batch.shape
            assert np.array_equal(batch.knowledge[b, :, r:r + cols, r:r + rows], env.task.maps.knowledge)
            if batch.learned_at is not None:
                assert np.array_equal(batch.learned_at[b], env.task.maps.learned_at)
        actions = rng.integers(0, 3, size=(B, n_robots))
        observation, reward, terminated, truncated = batch.step(actions)
        for b in range(B):
            env, _ = singles[b]
            if batch.first[b]:  # next-step autoreset: this step started its next episode
                episodes[b] += 1
                singles[b] = _single(arena, n_robots, seed, b, episodes[b], **options)
                restarts += 1
                continue
            timestep = env.step(actions[b])
            singles[b] = env, timestep
            assert np.array_equal(reward[b], timestep.reward)
            assert terminated[b] == (timestep.last() and timestep.discount == 0.0)
            assert truncated[b] == (timestep.last() and timestep.discount == 1.0)
            ends += int(timestep.last())
            seen = max(seen, happened(env.task.stats()))
    assert restarts >= B and ends >= B and seen > 0


@pytest.mark.parametrize("n_robots", [2, 6])
@pytest.mark.parametrize("mode", sorted(MODES))
def test_batched_radio_equals_separate_tile_envs_step_by_step_through_autoreset(n_robots, mode):
    _play(MODES[mode], n_robots, {})


@pytest.mark.parametrize("comm, options", [
    (MODES["rt_aloha"], {"perception": "tile", "patch_radius": 1, "compass": True}),
    (MODES["random_error"], {"marks": sc.MarkConfig(kind="dirt_seen", decay=0.2), "ego_map": True}),
    (MODES["rt_aloha_everyone"], {"observation": "portable", "blocked": True}),
])
def test_the_radio_with_other_vectorised_features_equals_separate_tile_envs(comm, options):
    _play(comm, 2, options)


def same_step_against_next_step(kwargs, actions, steps):
    """Two batches of ``kwargs``, next-step and same-step auto-reset, stepped ``steps`` times with ``actions`` until
    their episodes end together: the same-step batch keeps the last observation and stats and starts the next
    episode at once, as the next-step batch does one step later. Returns (next-step batch, same-step batch)."""
    nxt, same = sc.make_batch_env(**kwargs), sc.make_batch_env(**kwargs, autoreset="same_step")
    nxt.reset(), same.reset()
    for _ in range(steps - 1):
        nxt.step(actions), same.step(actions)
    last, _, _, _ = nxt.step(actions)
    restarted, _, _, _ = same.step(actions)
    assert same.first.all()
    for key in last:
        assert np.array_equal(same.final_observation[key], last[key]), key
    assert same.final_stats[0] == nxt.stats(0)
    first, _, _, _ = nxt.step(actions)
    for key in first:
        assert np.array_equal(restarted[key], first[key]), key
    return nxt, same


def begin_against_singles(arena, n_robots, options, seeds, actions, steps):
    """``begin(seeds)`` plays arena b as ``make_env(seed=seeds[b])``'s first episode, ``steps`` steps of ``actions``."""
    batch = sc.make_batch_env(arena, n_robots, n_arenas=len(seeds), autoreset="off", max_steps=steps, **options)
    observation = batch.begin(seeds)
    singles = [make_env(arena, n_robots, seed=seed, backend="tiles", max_steps=steps, **options) for seed in seeds]
    timesteps = [env.reset() for env in singles]
    for _ in range(steps):
        for b, env in enumerate(singles):
            _same(observation, b, timesteps[b].observation)
            _same_state_and_stats(batch, b, env)
        observation, _, _, _ = batch.step(actions)
        timesteps = [env.step(actions[b]) for b, env in enumerate(singles)]


def test_same_step_autoreset_keeps_the_radios_last_stats_and_starts_the_next_episode_idle():
    kwargs = {"arena": FLOORS[2], "n_robots": 2, "n_arenas": 2, "seed": 3, "max_steps": 6,
              "comm": {"mode": "rt_aloha", "range": "inf", "p": 0.5}}
    _, same = same_step_against_next_step(kwargs, np.array([[0, 1], [2, 0]]), 6)
    assert same.final_stats[0]["comm"]["slots"] == 6
    assert same.stats(0)["comm"] == {"slots": 0, "attempts": 0, "deliveries": 0, "collisions": 0, "link_errors": 0,
                                     "mean_age": 0.0}


def test_begin_plays_each_arenas_own_seed_with_the_radio():
    comm = CommConfig(mode="random_error", range=math.inf, error=0.5)
    begin_against_singles(FLOORS[6], 6, {"comm": comm}, [5, 9], np.array([[0, 0, 1, 2, 0, 0], [1, 0, 0, 0, 2, 0]]), 8)


def test_a_bad_comm_value_is_a_one_line_error():
    with pytest.raises(ValueError, match="make_batch_env.comm") as error:
        sc.make_batch_env(n_robots=2, n_arenas=2, comm="ideal")
    assert "\n" not in str(error.value)
    with pytest.raises(ValueError, match="CommConfig.p"):
        sc.make_batch_env(n_robots=2, n_arenas=2, comm={"mode": "rt_aloha", "p": 2.0})
