"""The Gymnasium and PettingZoo adapters pass their libraries' own API checks; seeding, copies, closing, errors."""

import copy
import pickle
import warnings

import numpy as np
import pytest
from gymnasium.error import ResetNeeded
from gymnasium.utils.env_checker import check_env
from pettingzoo.test import parallel_api_test

import swarm_clean as sc
from swarm_clean.task.environment import ClosedEnvironmentError
from swarm_clean.task.observations import flatten_observation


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
    env = sc.gym_env(arena=sc.ArenaSpec(4, 4), seed=0)
    env.reset()
    with pytest.raises(ValueError, match="must be one int"):
        env.step(1.5)
    env.step(np.int64(1))  # numpy integers are actions too


def test_pettingzoo_step_needs_exactly_the_agents():
    env = sc.parallel_env(arena=sc.ArenaSpec(4, 4), n_robots=2, seed=0)
    env.reset()
    with pytest.raises(ValueError, match=r"unknown agent key\(s\) \['robot_7'\]"):
        env.step({"robot_0": 0, "robot_1": 0, "robot_7": 1})
    with pytest.raises(ValueError, match=r"no entry for agent\(s\) \['robot_1'\]"):
        env.step({"robot_0": 0})


# --- dm_env specs, seeding, copies and closing ---------------------------------------------------
SMALL = sc.ArenaSpec(rows=5, cols=5)
RADIO = sc.CommConfig(mode="rt_aloha", range=3.0, p=0.5, error=0.1)


def _team_rollout(env, steps=6):
    """Rewards, IR readings and radio counters of ``steps`` all-FORWARD/TURN steps after a reset."""
    out = [env.reset().observation[0]["proximity"]]
    for k in range(steps):
        timestep = env.step(np.array([k % 3] * env.n_robots))
        out += [timestep.reward, timestep.observation[0]["proximity"]]
    out.append(np.array(list(env.task.stats()["comm"].values()) if env.task.feature("comm") else []))
    return out


def _same(a, b):
    return len(a) == len(b) and all(np.array_equal(x, y) for x, y in zip(a, b))


def test_reward_spec_describes_one_reward_per_robot():
    env = sc.make_env(SMALL, 3, seed=0)
    assert env.reward_spec().shape == (3,)
    env.reset()
    env.reward_spec().validate(env.step(np.zeros(3, dtype=int)).reward)


def test_per_robot_specs_follow_dm_controls_multi_agent_convention_with_the_same_rollout():
    env = sc.make_env(SMALL, 3, seed=4, per_robot_specs=True)
    team = sc.make_env(SMALL, 3, seed=4)
    assert len(env.action_spec()) == 3 and env.action_spec()[0].num_values == 3
    assert [spec.shape for spec in env.reward_spec()] == [()] * 3
    env.reset(), team.reset()
    for k in range(6):
        actions = [(k + i) % 3 for i in range(3)]
        timestep, team_timestep = env.step(actions), team.step(np.array(actions))
        assert isinstance(timestep.reward, list)
        for spec, reward in zip(env.reward_spec(), timestep.reward):
            spec.validate(reward)
        np.testing.assert_array_equal(timestep.reward, team_timestep.reward)
    with pytest.raises(ValueError, match="one action per robot"):
        env.step([0, 0])
    with pytest.raises(ValueError, match="give one of them"):
        sc.make_env(SMALL, 1, single_agent=True, per_robot_specs=True)


def test_reseed_gives_the_streams_of_make_env_with_that_seed_radio_included():
    fresh = _team_rollout(sc.make_env(SMALL, 3, comm=RADIO, seed=5))
    other = sc.make_env(SMALL, 3, comm=RADIO, seed=1)
    _team_rollout(other)
    other.task.reseed(5)
    assert _same(_team_rollout(other), fresh)
    assert fresh[-1][1] > 0  # the radio attempted transmissions, so its stream mattered


def test_task_random_is_the_stream_dm_control_converters_replace():
    env = sc.make_env(SMALL, 1, seed=0)
    env.task._random = np.random.RandomState(11)  # what Shimmy and torchrl do to seed
    assert env.task.random is env.task._random
    assert _same(_team_rollout(env), _team_rollout(sc.make_env(SMALL, 1, seed=11)))


def test_single_agent_env_has_plain_specs_and_refuses_a_team():
    env = sc.make_env(SMALL, 1, single_agent=True, seed=0)
    assert isinstance(env.observation_spec(), dict) and "proximity" in env.observation_spec()
    assert env.action_spec().num_values == 3 and env.reward_spec().shape == ()
    timestep = env.step(2)  # a fresh env starts an episode first
    assert timestep.first()
    assert np.ndim(env.step(2).reward) == 0
    with pytest.raises(ValueError, match="one int"):
        env.step([0, 1, 0])
    with pytest.raises(ValueError, match="single_agent"):
        sc.make_env(SMALL, 2, single_agent=True)


@pytest.mark.parametrize("copier", [copy.deepcopy, lambda env: pickle.loads(pickle.dumps(env))],
                         ids=["deepcopy", "pickle"])
def test_a_copied_dm_env_carries_on_the_episode(copier):
    env = sc.make_env(SMALL, 3, comm=RADIO, seed=2)
    env.reset()
    for _ in range(3):
        env.step(np.array([0, 1, 0]))
    twin = copier(env)
    for _ in range(4):
        a, b = env.step(np.array([0, 0, 2])), twin.step(np.array([0, 0, 2]))
        np.testing.assert_array_equal(a.reward, b.reward)
        np.testing.assert_array_equal(a.observation[1]["proximity"], b.observation[1]["proximity"])
    assert env.task.stats() == twin.task.stats()
    twin.reset()  # the copy's physics is its own: resetting it leaves the original alone
    assert env.task.stats()["steps"] == 7 and twin.task.stats()["steps"] == 0


@pytest.mark.parametrize("copier", [copy.deepcopy, lambda env: pickle.loads(pickle.dumps(env))],
                         ids=["deepcopy", "pickle"])
def test_copied_adapters_carry_on_their_episodes(copier):
    gym = sc.gym_env(arena=SMALL, max_steps=20, seed=0)
    gym.reset(seed=4)
    gym.step(0)
    gym_twin = copier(gym)
    for action in (0, 1, 0):
        np.testing.assert_array_equal(gym.step(action)[0], gym_twin.step(action)[0])
    team = sc.parallel_env(arena=SMALL, n_robots=2, max_steps=20, comm=RADIO)
    team.reset(seed=4)
    team_twin = copier(team)
    actions = {"robot_0": 0, "robot_1": 2}
    for _ in range(3):
        np.testing.assert_array_equal(team.step(actions)[0]["robot_1"], team_twin.step(actions)[0]["robot_1"])
    assert team_twin.agents == team.agents


def test_close_frees_the_physics_and_a_closed_env_says_so():
    env = sc.make_env(SMALL, 1, seed=0)
    env.reset()
    env.close()
    assert not hasattr(env.physics, "_data")
    env.close()  # closing twice is harmless
    with pytest.raises(ClosedEnvironmentError, match="closed"):
        env.step(np.array([0]))
    with pytest.raises(ClosedEnvironmentError, match="make_env"):
        env.reset()
    with pytest.raises(ClosedEnvironmentError):
        copy.deepcopy(env)  # nothing left to copy: said at copy time
    for adapter in (sc.gym_env(arena=SMALL, max_steps=5), sc.parallel_env(arena=SMALL, n_robots=2, max_steps=5)):
        adapter.reset(seed=0)
        adapter.close()
        with pytest.raises(ClosedEnvironmentError):
            adapter.reset(seed=0)


def test_wheel_speeds_beyond_the_limit_are_clipped_with_one_warning():
    env = sc.make_env(SMALL, 1, action_mode="wheels", seed=0)
    env.reset()
    with pytest.warns(UserWarning, match="clipped"):
        env.step(np.array([[20.0, 20.0]]))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        env.step(np.array([[20.0, -20.0]]))  # once per env
    np.testing.assert_allclose(env.physics.data.ctrl[env.physics._ctrl_idx[0]], [6.28, -6.28])
    gym = sc.gym_env(arena=SMALL, action_mode="wheels", max_steps=5, seed=0)
    gym.reset(seed=0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        gym.step(gym.action_space.high)  # the float32 space's limit is not "beyond"


# --- Gymnasium adapter ---------------------------------------------------------------------------
def test_stepping_after_the_episode_ended_asks_for_reset():
    env = sc.gym_env(arena=SMALL, max_steps=2, seed=0)
    with pytest.raises(ResetNeeded, match="reset"):
        env.step(0)
    env.reset(seed=0)
    env.step(0)
    assert env.step(0)[3]  # truncated at max_steps
    with pytest.raises(ResetNeeded, match=r"call reset\(\)"):
        env.step(0)
    env.reset()
    env.step(0)


def test_an_unsupported_render_mode_is_a_value_error():
    with pytest.raises(ValueError, match="render_mode='ansi'.*rgb_array.*human"):
        sc.gym_env(render_mode="ansi")
    with pytest.raises(ValueError, match="render_mode='rgb_array_list'"):
        sc.parallel_env(render_mode="rgb_array_list")


def test_render_without_a_render_mode_returns_none():
    env = sc.gym_env(arena=SMALL, max_steps=5, seed=0)
    env.reset(seed=0)
    assert env.render() is None and env._renderer is None


# --- PettingZoo adapter --------------------------------------------------------------------------
def test_every_agent_has_its_own_space_objects():
    env = sc.parallel_env(arena=SMALL, n_robots=3, max_steps=5)
    assert len({id(env.action_space(a)) for a in env.possible_agents}) == 3
    assert len({id(env.observation_space(a)) for a in env.possible_agents}) == 3
    assert env.action_spaces == {a: env.action_space(a) for a in env.possible_agents}
    env.action_space("robot_1").seed(1)
    expected = [env.action_space("robot_1").sample() for _ in range(20)]
    env.action_space("robot_1").seed(1)
    env.action_space("robot_0").seed(99)  # seeding one agent's space leaves the others' streams alone
    assert [env.action_space("robot_1").sample() for _ in range(20)] == expected
    with pytest.raises(ValueError, match="robot_7"):
        env.observation_space("robot_7")


def test_missing_or_unknown_agent_keys_are_value_errors_naming_them():
    env = sc.parallel_env(arena=SMALL, n_robots=2, max_steps=5)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="robot_1"):
        env.step({"robot_0": 0})
    with pytest.raises(ValueError, match="robot_9"):
        env.step({"robot_0": 0, "robot_1": 0, "robot_9": 0})
    with pytest.raises(ValueError, match="dict"):
        env.step([0, 0])
    env.step({"robot_0": 0, "robot_1": 1})


def test_max_cycles_is_max_steps():
    env = sc.parallel_env(arena=SMALL, n_robots=2, max_cycles=3)
    assert env.env.max_steps == 3
    env.reset(seed=0)
    for _ in range(3):
        _, _, _, truncations, _ = env.step({a: 1 for a in env.agents})
    assert all(truncations.values()) and env.agents == []
    with pytest.raises(ResetNeeded):
        env.step({"robot_0": 0, "robot_1": 0})
    with pytest.raises(ValueError, match="max_cycles"):
        sc.parallel_env(max_cycles=3, max_steps=4)


def test_state_is_the_ground_truth_tiles_and_every_pose():
    env = sc.parallel_env(arena=SMALL, n_robots=2, max_steps=5)
    with pytest.raises(ResetNeeded):
        env.state()
    env.reset(seed=0)
    env.step({"robot_0": 0, "robot_1": 0})
    state = env.state()
    assert state.dtype == np.float32 and env.state_space.contains(state)
    task, physics = env.env.task, env.env.physics
    np.testing.assert_allclose(state[:25], task.tile_states().ravel() / 3, rtol=1e-6)
    x, y, yaw = physics.robot_pose(1)
    np.testing.assert_allclose(state[25 + 4:], [x / 0.5, y / 0.5, np.sin(yaw), np.cos(yaw)], rtol=1e-5, atol=1e-6)
