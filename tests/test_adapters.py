"""The Gymnasium and PettingZoo adapters pass their libraries' own API checks."""

import numpy as np
from gymnasium.utils.env_checker import check_env
from pettingzoo.test import parallel_api_test

import swarm_clean as sc
from swarm_clean.adapters import flatten_observation


def test_gymnasium_check_env_passes():
    env = sc.gym_env(arena=sc.ArenaSpec(rows=5, cols=5), max_steps=15, seed=0)
    check_env(env, skip_render_check=True)


def test_gymnasium_wheels_mode_passes():
    env = sc.gym_env(arena=sc.ArenaSpec(rows=5, cols=5), action_mode="wheels", max_steps=15, seed=0)
    check_env(env, skip_render_check=True)


def test_pettingzoo_parallel_api_test_passes():
    env = sc.parallel_env(arena=sc.ArenaSpec(rows=5, cols=5), n_robots=3, max_steps=20, seed=0)
    parallel_api_test(env, num_cycles=30)


def test_gym_reset_with_seed_is_reproducible():
    env = sc.gym_env(arena=sc.ArenaSpec(rows=5, cols=5), max_steps=15, seed=0)
    a, _ = env.reset(seed=3)
    b, _ = env.reset(seed=3)
    np.testing.assert_array_equal(a, b)


def test_gym_env_refuses_a_team():
    import pytest
    with pytest.raises(ValueError, match="parallel_env"):
        sc.gym_env(n_robots=2)


def test_flat_observation_is_scaled_and_excludes_the_private_map():
    env = sc.make_env(sc.ArenaSpec(), 1, seed=0)
    obs = env.reset().observation[0]
    flat = flatten_observation(obs)
    assert flat.dtype == np.float32
    assert flat.size == 2 + 2 + 8 + 25  # position, heading, IR, 5 x 5 patch
    assert flat.min() >= -1.0 and flat.max() <= 1.0


def test_gym_step_refuses_a_non_integer_action():
    import pytest

    env = sc.gym_env(arena=sc.ArenaSpec(4, 4), seed=0)
    env.reset()
    with pytest.raises(ValueError, match="must be one int"):
        env.step(1.5)
    env.step(np.int64(1))  # numpy integers are actions too


def test_pettingzoo_step_needs_exactly_the_agents():
    import pytest

    env = sc.parallel_env(arena=sc.ArenaSpec(4, 4), n_robots=2, seed=0)
    env.reset()
    with pytest.raises(ValueError, match="map every agent"):
        env.step({"robot_0": 0, "robot_1": 0, "robot_7": 1})
    with pytest.raises(ValueError, match="map every agent"):
        env.step({"robot_0": 0})
