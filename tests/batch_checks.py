"""Checks shared by the batch tests of the features: a vectorised batch against B single tile envs, bit for bit."""

import numpy as np

import swarm_clean as sc
from swarm_clean.task.batch import BatchEnv, episode_seed
from swarm_clean.task.environment import make_env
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


def play(arena, n_robots, options, happened, B=3, seed=7, max_steps=12):
    """Steps a vectorised batch and B single tile envs side by side through next-step auto-reset, checking every
    observation (its entries, in order), reward, ending, state, stats and private map; ``happened(stats)`` must be
    > 0 in some episode."""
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
            assert list(observation) == list(timestep.observation[0])  # the same entries, in the task's order
            for key, value in observation.items():
                assert value.dtype == timestep.observation[0][key].dtype, key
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
                assert reward[b].tolist() == [0.0] * n_robots and not terminated[b] and not truncated[b]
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


def same_step_against_next_step(kwargs, actions, steps):
    """Two batches of ``kwargs``, next-step and same-step auto-reset, stepped ``steps`` times with ``actions`` until
    their episodes end together: the same-step batch keeps the last observation and stats and starts the next
    episode at once, as the next-step batch does one step later. Returns (next-step batch, same-step batch, the
    same-step batch's first observation of the next episode)."""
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
    return nxt, same, restarted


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
