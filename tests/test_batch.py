"""make_batch_env: B arenas at once equal B single-arena tile envs seed for seed; the views for SB3 and Gymnasium."""

import subprocess
import sys

import numpy as np
import pytest

import swarm_clean as sc
from swarm_clean.task.batch import BatchEnv, episode_seed, floor_spec
from swarm_clean.task.environment import make_env
from swarm_clean.task.looped import LoopedBatchEnv
from swarm_clean.task.observations import flatten_observation


def _singles_episode(arena, n, seed, b, k, steps_actions, **options):
    """Arena b's k-th episode as make_env(seed=episode_seed(...)) plays it: observations and rewards."""
    env = make_env(arena, n, seed=episode_seed(seed, b, k), backend="tiles", **options)
    timestep = env.reset()
    observations, rewards = [timestep.observation], []
    for actions in steps_actions:
        timestep = env.step(actions)
        observations.append(timestep.observation)
        rewards.append(timestep.reward)
        if timestep.last():
            break
    return env, observations, rewards


def _same(batch_obs, b, robots_obs):
    for key, value in batch_obs.items():
        expected = np.stack([robot[key] for robot in robots_obs])
        assert np.array_equal(value[b], expected), key


@pytest.mark.parametrize("n_robots, arena, options", [
    (2, sc.ArenaSpec(), {}),
    (3, sc.ArenaSpec(rows=6, cols=7, dirt=0.5, obstacles=3, seed=4), {"perception": "tile", "patch_radius": 1}),
    (1, sc.ArenaSpec(rows=5, cols=5, dirt="all", obstacles="none"), {"observation": "paper"}),
    (2, sc.ArenaSpec(rows=6, cols=8, dirt=0.6, obstacles=4, seed=2), {"compass": True}),
    (3, sc.ArenaSpec(rows=7, cols=5, dirt=0.7, obstacles=3, seed=3), {"compass": True, "ego_map": True,
                                                                      "blocked": True, "patch_radius": 3}),
    (2, sc.ArenaSpec(rows=5, cols=14, dirt=0.5, obstacles=3, seed=6), {"observation": "portable", "compass": True,
                                                                       "ego_map": True, "blocked": True}),
])
def test_batch_equals_separate_tile_envs_seed_for_seed_over_episodes(n_robots, arena, options):
    B, seed, max_steps = 3, 11, 25
    batch = sc.make_batch_env(arena, n_robots, n_arenas=B, seed=seed, max_steps=max_steps, **options)
    assert isinstance(batch, BatchEnv)  # vectorised: the compass, ego_map and blocked are the features it has
    rng = np.random.default_rng(5)
    actions = rng.integers(0, 3, size=(2 * max_steps + 4, B, n_robots))
    observation = batch.reset()
    rewards, firsts, stats = [], [], {}
    for t, step_actions in enumerate(actions):
        observation, reward, terminated, truncated = batch.step(step_actions)
        rewards.append(reward)
        firsts.append(batch.first.copy())
        for b in range(B):
            if terminated[b] or truncated[b]:
                stats.setdefault(b, batch.stats(b))
    for b in range(B):
        # Episode 0 of arena b: the steps until its first LAST, from its own seed.
        env, observations, single_rewards = _singles_episode(arena, n_robots, seed, b, 0, actions[:, b],
                                                             max_steps=max_steps, **options)
        steps = len(single_rewards)
        assert steps == max_steps or env.task.maps.dirty_remaining == 0
        for t in range(steps):
            assert np.array_equal(rewards[t][b], single_rewards[t])
        assert stats[b] == env.task.stats()
        # Its next step restarts it (next-step autoreset): that observation is episode 1's first.
        assert firsts[steps][b] and not firsts[steps - 1][b]
        assert rewards[steps][b].tolist() == [0.0] * n_robots
    observation_after = batch.reset()
    for b in range(B):
        _, observations, _ = _singles_episode(arena, n_robots, seed, b, int(batch.episodes[b]), [], **options)
        _same(observation_after, b, observations[0])


@pytest.mark.parametrize("arena, options", [
    (sc.ArenaSpec(), {}),
    (sc.ArenaSpec(rows=5, cols=14, dirt=0.5, obstacles=3, seed=6), {"observation": "portable", "compass": True}),
])
def test_batch_observations_equal_the_single_envs_step_by_step(arena, options):
    B, n, seed = 4, 2, 3
    batch = sc.make_batch_env(arena, n_robots=n, n_arenas=B, seed=seed, **options)
    singles = [make_env(arena, n_robots=n, seed=episode_seed(seed, b, 0), backend="tiles", **options)
               for b in range(B)]
    observation = batch.reset()
    timesteps = [env.reset() for env in singles]
    rng = np.random.default_rng(0)
    for _ in range(30):
        for b in range(B):
            _same(observation, b, timesteps[b].observation)
        actions = rng.integers(0, 3, size=(B, n))
        observation, reward, _, _ = batch.step(actions)
        timesteps = [env.step(actions[b]) for b, env in enumerate(singles)]


def test_same_step_autoreset_keeps_the_last_observation_and_stats():
    kwargs = dict(n_robots=2, n_arenas=2, seed=1, max_steps=6)
    nxt, same = sc.make_batch_env(**kwargs), sc.make_batch_env(**kwargs, autoreset="same_step")
    nxt.reset(), same.reset()
    actions = np.ones((2, 2), dtype=np.int64)
    for _ in range(5):
        nxt.step(actions), same.step(actions)
    last, _, _, truncated = nxt.step(actions)
    restarted, _, _, truncated_same = same.step(actions)
    assert truncated.all() and truncated_same.all() and same.first.all()  # restarted in the step that ended them
    for key in last:
        assert np.array_equal(same.final_observation[key], last[key])
    assert same.final_stats[0] == nxt.stats(0)
    first, _, _, _ = nxt.step(actions)  # next-step autoreset restarts now
    for key in first:
        assert np.array_equal(restarted[key], first[key])


def test_new_floors_draw_the_layout_they_say_and_each_episode_replays_alone():
    arena = sc.ArenaSpec(rows=6, cols=6, dirt=0.4, obstacles=3)
    batch = sc.make_batch_env(arena, 1, n_arenas=2, seed=9, new_floors=True, max_steps=3)
    batch.reset()
    for _ in range(4 * 4):
        batch.step(np.zeros((2, 1), dtype=np.int64))
    floors = set()
    for b in range(2):
        k = int(batch.episodes[b])
        layout = floor_spec(arena, 9, b, k).layout()
        assert np.array_equal(batch.initial_dirt[b], layout.dirt_mask())
        floors.add(layout.obstacles)
        env = make_env(floor_spec(arena, 9, b, k), 1, seed=episode_seed(9, b, k), backend="tiles")
        env.reset()
        assert env.task.tile_list[0] == tuple(batch.tiles[b, 0]) or batch.steps[b] > 0
    assert len(floors) == 2


def test_features_of_your_own_run_batched_through_single_tile_envs():
    own = ["swarm_clean.task.feature:Feature"]  # a feature the batch has no vectorised rules for
    batch = sc.make_batch_env(n_robots=2, n_arenas=2, seed=2, compass=True, features=own, max_steps=10)
    assert isinstance(batch, LoopedBatchEnv)
    observation = batch.reset()
    assert observation["nearest_target"].shape[:2] == (2, 2)
    single = make_env(n_robots=2, seed=episode_seed(2, 1, 0), compass=True, features=own, backend="tiles",
                      max_steps=10)
    timestep = single.reset()
    actions = np.array([[0, 1], [1, 0]])
    for _ in range(12):
        observation, reward, _, _ = batch.step(actions)
        timestep = single.step(actions[1])
        if timestep.first():
            break
        assert np.array_equal(reward[1], timestep.reward)
        _same(observation, 1, timestep.observation)


@pytest.mark.parametrize("kwargs, message", [
    ({"n_arenas": 0}, "n_arenas"), ({"n_arenas": -3}, "n_arenas"), ({"n_arenas": 2.5}, "n_arenas"),
    ({"n_arenas": 10 ** 9}, "GiB"), ({"backend": "gpu"}, "backend"), ({"device": "cuda"}, "device"),
    ({"autoreset": "never"}, "autoreset"), ({"start_poses": [(0, 0, 45)]}, "heading"),
])
def test_bad_batch_settings_are_one_line_errors(kwargs, message):
    with pytest.raises(ValueError, match=message) as error:
        sc.make_batch_env(n_robots=1, **kwargs)
    assert "\n" not in str(error.value)


def test_bad_batch_actions_are_refused():
    batch = sc.make_batch_env(n_robots=2, n_arenas=3, seed=0)
    batch.reset()
    for bad in (np.zeros((3, 3), int), np.full((3, 2), 3), np.zeros((3, 2)) + 0.5):
        with pytest.raises(ValueError, match=r"\(3, 2\)"):
            batch.step(bad)


def test_sb3_vec_env_view_trains_a_shared_ppo():
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecCheckNan, VecMonitor

    venv = sc.sb3_vec_env(n_robots=2, n_arenas=4, seed=0, max_steps=20)
    assert venv.num_envs == 8
    obs = venv.reset()
    single = make_env(n_robots=2, seed=episode_seed(0, 3, 0), backend="tiles", max_steps=20)
    first = single.reset().observation
    assert np.array_equal(obs[6], flatten_observation(first[0])) and np.array_equal(obs[7], flatten_observation(first[1]))
    assert venv.observation_space.contains(obs[0])
    dones_seen = infos_seen = 0
    for _ in range(21):
        venv.step_async(np.random.default_rng(0).integers(0, 3, 8))
        obs, rewards, dones, infos = venv.step_wait()
        assert obs.shape == (8, venv.observation_space.shape[0]) and rewards.shape == (8,)
        if dones.any():
            dones_seen += 1
            infos_seen += sum("terminal_observation" in info and info["TimeLimit.truncated"] for info in infos)
    assert dones_seen == 1 and infos_seen == 8
    model = PPO("MlpPolicy", VecMonitor(VecCheckNan(venv, raise_exception=True)), n_steps=16, batch_size=64,
                n_epochs=1, seed=0, device="cpu")
    model.learn(3 * 16 * 8)
    assert model.num_timesteps >= 3 * 16 * 8


def test_gymnasium_vector_env_view_autoresets_next_step():
    venv = sc.gym_vector_env(n_robots=2, n_arenas=3, seed=0, max_steps=4)
    obs, _ = venv.reset(seed=7)
    assert obs.shape == venv.observation_space.shape and venv.observation_space.contains(obs)
    for t in range(4):
        obs, rewards, terminated, truncated, _ = venv.step(venv.action_space.sample())
    assert truncated.all() and not terminated.any()
    obs, rewards, terminated, truncated, _ = venv.step(venv.action_space.sample())
    assert not truncated.any() and np.all(rewards == 0.0)
    again, _ = venv.reset(seed=7)
    first, _ = sc.gym_vector_env(n_robots=2, n_arenas=3, seed=7, max_steps=4).reset()
    assert np.array_equal(again, first)


def test_bench_tiles_prints_figures():
    result = subprocess.run([sys.executable, "-m", "swarm_clean.interfaces.cli", "bench", "--backend", "tiles",
                             "--arenas", "16", "--robots", "2", "--steps", "5"], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    row = next(line for line in result.stdout.splitlines() if line.split()[:3] == ["2", "10x10", "16"])
    assert float(row.split()[3].replace(",", "")) > 0
