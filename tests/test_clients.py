"""The env and its adapters under the RL libraries people plug them into, each the real library.

dm_env's conformance suite, Gymnasium's checker, rendering and registry, PettingZoo's API, render,
seed, state and max_cycles tests, SuperSuit's shared-policy recipe with Stable-Baselines3, Shimmy
and torchrl's dm_control converters, Tianshou's PettingZoo wrapper and collector, and every snippet of the
docs page "Other libraries" (docs/interfaces.md) and of the README. The libraries come with the ``clients``
extra (``pip install -e ".[clients]"``).
"""

import contextlib
import importlib
import os
import re
import types
import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from absl.testing import absltest
from dm_env import test_utils
from gymnasium.utils.env_checker import check_env
from pettingzoo.test import api_test, max_cycles_test, parallel_api_test, parallel_seed_test, render_test
from pettingzoo.test.state_test import state_test

import swarm_clean as sc
from swarm_clean.interfaces.adapters import GYM_IDS, RENDER_FPS
from swarm_clean.task.environment import ClosedEnvironmentError

pytestmark = pytest.mark.clients

SMALL = sc.ArenaSpec(rows=5, cols=5)
REPO = Path(__file__).resolve().parent.parent
INTERFACES_PAGE, README = REPO / "docs" / "interfaces.md", REPO / "README.md"


def client(module: str):
    """``module`` imported; the test skips without it, unless SWARM_CLEAN_REQUIRE_CLIENTS is set (CI sets it,
    so a client library that failed to install fails the run instead of skipping its tests)."""
    if os.environ.get("SWARM_CLEAN_REQUIRE_CLIENTS"):
        return importlib.import_module(module)
    return pytest.importorskip(module)


def _gym_warnings(caught, wheels: bool = False) -> list[str]:
    """The checker's complaints among caught warnings (Gymnasium's logger marks them 'WARN:').

    With ``wheels``, less the advice to normalise a Box action space: the wheel Box is in rad/s.
    """
    return [str(w.message) for w in caught if "WARN:" in str(w.message)
            and not (wheels and "symmetric and normalized" in str(w.message))]


@contextlib.contextmanager
def _record():
    """Records every warning raised inside the block."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        yield caught


# --- dm_env ----------------------------------------------------------------------------------
def _conformance_case(n_robots, action_mode, observation, single_agent=False):
    class Case(test_utils.EnvironmentTestMixin, absltest.TestCase):
        def make_object_under_test(self):
            return sc.make_env(SMALL, n_robots, action_mode=action_mode, observation=observation, max_steps=3,
                               seed=0, single_agent=single_agent)

        def make_action_sequence(self):
            # max_steps=3: the sequence crosses two episode ends, so LAST -> FIRST is checked too.
            for _ in range(8):
                yield self.make_action()

    Case.__name__ = Case.__qualname__ = (f"TestDmEnvConformance_{n_robots}robots_{action_mode}_{observation}"
                                         f"{'_single_agent' if single_agent else ''}")
    return Case


for _n in (1, 2):
    for _mode in ("discrete", "wheels"):
        for _obs in ("local", "paper"):
            _case = _conformance_case(_n, _mode, _obs)
            globals()[_case.__name__] = _case
for _mode in ("discrete", "wheels"):
    _case = _conformance_case(1, _mode, "local", single_agent=True)
    globals()[_case.__name__] = _case
del _case


# --- Gymnasium -------------------------------------------------------------------------------
def test_check_env_passes_with_the_render_check():
    env = sc.gym_env(arena=SMALL, max_steps=10, seed=0, render_mode="rgb_array")
    with _record() as caught:
        check_env(env, skip_render_check=False)
    # Built without gym.make there is no spec to re-make other render modes from (the next test has one).
    assert [w for w in _gym_warnings(caught) if "not having a spec" not in w] == []
    env.close()


@pytest.mark.parametrize("code", [
    "import gymnasium as gym, swarm_clean; gym.make('swarm_clean/Clean-v0', max_steps=2).reset(seed=0)",
    "import gymnasium as gym; gym.make('swarm_clean:swarm_clean/CleanWheels-v0', max_steps=2).reset(seed=0)",
])
def test_a_fresh_interpreter_makes_the_ids_as_gymnasium_documents(code):
    import subprocess
    import sys

    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr


def test_gym_make_builds_every_registered_id_with_arena_and_reward_kwargs():
    expected_mode = {"swarm_clean/Clean-v0": ("discrete", "local"), "swarm_clean/CleanWheels-v0": ("wheels", "local"),
                     "swarm_clean/CleanPaper-v0": ("discrete", "paper")}
    assert set(GYM_IDS) == set(expected_mode)
    for env_id, (action_mode, observation) in expected_mode.items():
        env = gym.make(env_id, arena={"rows": 4, "cols": 6, "obstacles": "none"}, reward={"cleaned": 2.5},
                       max_steps=5, render_mode="rgb_array")
        assert env.spec.id == env_id
        task = env.unwrapped.env.task
        assert (task.action_mode, task.observation_mode) == (action_mode, observation)
        assert task.layout.shape == (6, 4) and not task.layout.obstacles
        assert task.reward_config.cleaned == 2.5
        assert env.metadata["render_fps"] == RENDER_FPS
        with _record() as caught:
            check_env(env.unwrapped, skip_render_check=False)  # re-makes the env from env.spec per render mode
        assert _gym_warnings(caught, wheels=action_mode == "wheels") == []
        env.close()
    with pytest.raises(ValueError, match="unknown reward key"):
        gym.make("swarm_clean/Clean-v0", reward={"cleand": 1.0})


def test_rendered_frames_follow_the_episode_and_the_renderer_is_made_lazily():
    env = gym.make("swarm_clean/Clean-v0", arena={"rows": 5, "cols": 5}, max_steps=10, render_mode="rgb_array",
                   render_size=(160, 120), seed=0)
    env.reset(seed=1)
    for _ in range(3):
        env.step(0)
    assert env.unwrapped._renderer is None  # stepping without render() never touches GL
    first = env.render()
    assert first.shape == (120, 160, 3) and first.dtype == np.uint8 and first.std() > 0
    env.step(1)
    env.step(0)
    assert not np.array_equal(env.render(), first)
    env.close()
    assert env.unwrapped._renderer is None


def test_record_video_writes_one_frame_per_step_at_render_fps(tmp_path):
    imageio = client("imageio.v2")
    client("moviepy")
    from gymnasium.wrappers import RecordVideo

    env = RecordVideo(gym.make("swarm_clean/Clean-v0", arena={"rows": 5, "cols": 5}, max_steps=6,
                               render_mode="rgb_array"), str(tmp_path / "videos"), episode_trigger=lambda k: True)
    env.reset(seed=0)
    steps, done = 0, False
    while not done:
        _, _, terminated, truncated, _ = env.step(env.action_space.sample())
        steps, done = steps + 1, terminated or truncated
    env.close()
    video = tmp_path / "videos" / "rl-video-episode-0.mp4"
    reader = imageio.get_reader(video)
    assert reader.count_frames() == steps + 1  # the reset frame and one per step
    assert reader.get_meta_data()["fps"] == RENDER_FPS


# --- PettingZoo ------------------------------------------------------------------------------
def test_pettingzoo_render_test_passes():
    # render_test builds a "human" env first only to read metadata; there is no window here.
    def make(render_mode=None):
        return sc.env(arena=SMALL, n_robots=2, max_steps=20, render_size=(160, 120),
                      render_mode=None if render_mode == "human" else render_mode)

    render_test(make)


def test_parallel_seed_test_passes_with_the_rt_aloha_radio():
    radio = sc.CommConfig(mode="rt_aloha", range=3.0, p=0.5, error=0.1)
    parallel_seed_test(lambda: sc.parallel_env(arena=SMALL, n_robots=3, max_steps=40, comm=radio), num_cycles=40)
    # The radio really draws: two envs with one seed agree on its counters, another seed does not.
    counters = []
    for seed in (7, 7, 8):
        env = sc.parallel_env(arena=SMALL, n_robots=3, max_steps=40, comm=radio)
        env.reset(seed=seed)
        while env.agents:
            env.step({a: 0 for a in env.agents})
        counters.append(env.env.task.stats()["comm"])
    assert counters[0] == counters[1] and counters[0]["attempts"] > 0
    assert counters[0] != counters[2]


def test_aec_env_passes_api_test_and_parallel_api_test_still_passes():
    api_test(sc.env(arena=SMALL, n_robots=3, max_steps=20, seed=0), num_cycles=30)
    parallel_api_test(sc.parallel_env(arena=SMALL, n_robots=3, max_steps=20, seed=0), num_cycles=30)


def test_max_cycles_test_passes():
    small = dict(arena=SMALL, n_robots=2)
    module = types.SimpleNamespace(parallel_env=lambda **kw: sc.parallel_env(**small, **kw),
                                   env=lambda **kw: sc.env(**small, **kw))
    max_cycles_test(module)


def test_pettingzoo_state_test_passes_and_the_aec_state_is_the_parallel_state():
    state_test(sc.env(arena=SMALL, n_robots=2, max_steps=20), sc.parallel_env(arena=SMALL, n_robots=2, max_steps=20),
               num_cycles=10)
    aec = sc.env(arena=SMALL, n_robots=2, max_steps=20)
    aec.reset(seed=3)
    assert aec.state_space.contains(aec.state())
    np.testing.assert_array_equal(aec.state(), aec.unwrapped.state())


# --- SuperSuit -> SB3, and subprocess vector envs --------------------------------------------
def test_supersuit_copies_are_seeded_apart_and_step_independently():
    ss = client("supersuit")
    env = sc.parallel_env(arena=SMALL, n_robots=2, max_steps=10)
    vec_env = ss.concat_vec_envs_v1(ss.pettingzoo_env_to_vec_env_v1(env), 2, base_class="stable_baselines3")
    observations, _ = vec_env.venv.reset(seed=0)
    assert observations.shape == (4, env.observation_space("robot_0").shape[0])
    assert not np.array_equal(observations[:2], observations[2:])  # copy 1 was seeded 1, copy 0 seeded 0
    again, _ = vec_env.venv.reset(seed=0)
    np.testing.assert_array_equal(observations, again)
    for _ in range(12):  # past one episode end: the vector env resets the copies itself
        vec_env.step_async(np.zeros(4, dtype=np.int64))
        observations, rewards, dones, infos = vec_env.step_wait()
    assert observations.shape[0] == rewards.shape[0] == 4
    vec_env.close()


def test_subproc_vec_env_runs_the_gym_env_in_worker_processes():
    from stable_baselines3.common.vec_env import SubprocVecEnv

    vec_env = SubprocVecEnv([lambda: sc.gym_env(arena=SMALL, max_steps=5)] * 2)
    vec_env.seed(3)
    first = vec_env.reset()
    for _ in range(7):
        observations, rewards, dones, infos = vec_env.step(np.array([0, 1]))
    vec_env.seed(3)
    np.testing.assert_array_equal(vec_env.reset(), first)
    assert observations.shape == first.shape == (2, sc.gym_env(arena=SMALL).observation_space.shape[0])
    vec_env.close()


# --- Shimmy and torchrl ----------------------------------------------------------------------
@pytest.mark.parametrize("action_mode", ["discrete", "wheels"])
def test_shimmy_converts_the_single_agent_env_and_seeds_it(action_mode):
    shimmy = client("shimmy")
    env = shimmy.DmControlCompatibilityV0(sc.make_env(SMALL, 1, action_mode=action_mode, single_agent=True,
                                                      max_steps=15))
    with _record() as caught:
        check_env(env, skip_render_check=True)
    assert _gym_warnings(caught, wheels=action_mode == "wheels") == []

    def rollout(seed):
        observation, _ = env.reset(seed=seed)
        env.action_space.seed(seed)
        readings = [observation["proximity"]]
        for _ in range(8):
            observation, reward, terminated, truncated, _ = env.step(env.action_space.sample())
            readings.append(np.append(observation["proximity"], [reward, *observation["position"]]))
        return readings

    first, again, other = rollout(5), rollout(5), rollout(6)
    assert all(np.array_equal(a, b) for a, b in zip(first, again))
    assert not all(np.array_equal(a, b) for a, b in zip(first, other))
    env.close()
    with pytest.raises(ClosedEnvironmentError):
        env.reset()


@pytest.mark.parametrize("action_mode", ["discrete", "wheels"])
def test_shimmy_multi_agent_wrapper_takes_the_per_robot_env_and_seeds_it(action_mode):
    shimmy = client("shimmy")

    def make():
        radio = sc.CommConfig(mode="rt_aloha", range=3.0, p=0.5)
        return shimmy.DmControlMultiAgentCompatibilityV0(sc.make_env(SMALL, 3, action_mode=action_mode, comm=radio,
                                                                     max_steps=25, per_robot_specs=True))

    env = make()
    assert env.possible_agents == ["player_0", "player_1", "player_2"]
    assert env.action_space("player_1") == (gym.spaces.Discrete(3) if action_mode == "discrete" else
                                            gym.spaces.Box(-6.28, 6.28, (2,), np.float64))
    parallel_api_test(env, num_cycles=30)
    parallel_seed_test(make, num_cycles=30)

    def rollout(seed):
        env = make()
        observations, _ = env.reset(seed=seed)
        for agent in env.agents:
            env.action_space(agent).seed(seed)
        steps = [observations]
        while env.agents:
            steps.append(env.step({agent: env.action_space(agent).sample() for agent in env.agents})[:2])
        return repr(steps)

    assert rollout(5) == rollout(5) != rollout(6)


@pytest.mark.parametrize("action_mode", ["discrete", "wheels"])
def test_torchrl_converts_the_single_agent_env_and_seeds_it(action_mode):
    torch = client("torch")
    client("torchrl")
    from torchrl.envs import DMControlWrapper
    from torchrl.envs.utils import check_env_specs

    env = DMControlWrapper(sc.make_env(SMALL, 1, action_mode=action_mode, single_agent=True, max_steps=15))
    check_env_specs(env)

    def rollout(seed):
        env.set_seed(seed)
        torch.manual_seed(seed)
        return env.rollout(8)

    first, again, other = rollout(5), rollout(5), rollout(6)
    assert first.batch_size == torch.Size([8])
    assert (first == again).all()
    assert not torch.equal(first["next", "proximity"], other["next", "proximity"])


# --- Tianshou --------------------------------------------------------------------------------
def _tianshou_returns(seed: int) -> list:
    """Each robot's return in 2 episodes that Tianshou's Collector plays on 2 seeded copies, random actions."""
    from tianshou.algorithm.algorithm_base import RandomActionPolicy
    from tianshou.algorithm.multiagent.marl import MultiAgentPolicy
    from tianshou.data import Collector, CollectStats
    from tianshou.env import DummyVectorEnv, PettingZooEnv

    def make():
        return PettingZooEnv(sc.env(arena=SMALL, n_robots=2, max_cycles=15, comm=sc.CommConfig(mode="rt_aloha")))

    envs = DummyVectorEnv([make, make])
    policy = MultiAgentPolicy({agent: RandomActionPolicy(make().action_space) for agent in ("robot_0", "robot_1")})
    np.random.seed(0)  # the random actions' generator
    envs.seed(seed)
    stats = Collector[CollectStats](policy, envs).collect(n_episode=2, reset_before_collect=True)
    assert list(stats.lens) == [30, 30]  # 15 cycles of 2 robots
    return stats.returns.tolist()


def test_tianshou_collects_seeded_episodes_through_its_pettingzoo_wrapper():
    client("tianshou")
    first = _tianshou_returns(seed=0)
    assert _tianshou_returns(seed=0) == first  # same seeds: the same episodes, radio included
    assert _tianshou_returns(seed=7) != first  # other start poses


# --- the docs page and the README ---------------------------------------------------------------
def _python_snippets(page: Path) -> list[str]:
    return re.findall(r"```python\n(.*?)```", page.read_text(), flags=re.S)


def _snippets() -> list[tuple[str, str]]:
    """(where, code) of every Python snippet on the "Other libraries" page, then of the README."""
    return [(f"{page.name} snippet {k}", code) for page in (INTERFACES_PAGE, README)
            for k, code in enumerate(_python_snippets(page))]


def test_the_interfaces_page_has_the_promised_snippets():
    snippets = _python_snippets(INTERFACES_PAGE)
    for needle in ("RecordVideo", "sc.parallel_env", "concat_vec_envs_v1", "DmControlCompatibilityV0",
                   "DmControlMultiAgentCompatibilityV0", "DMControlWrapper", "MultiAgentOffPolicyAlgorithm"):
        assert any(needle in s for s in snippets), needle


@pytest.mark.parametrize("where, snippet", _snippets(), ids=[where for where, _ in _snippets()])
def test_snippet_runs_as_written(where, snippet, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # the video snippet writes into ./videos
    for module in sorted(set(re.findall(r"^\s*(?:from|import)\s+(\w+)", snippet, flags=re.M))):
        client(module)  # the libraries the snippet imports (the clients extra)
    namespace = {}
    exec(compile(snippet, where, "exec"), namespace)
    if "RecordVideo" in snippet:
        assert (tmp_path / "videos" / "rl-video-episode-0.mp4").stat().st_size > 0
    if "concat_vec_envs_v1" in snippet:
        assert namespace["model"].num_timesteps >= 256 and namespace["vec_env"].num_envs == 4
    if "sc.parallel_env" in snippet and "state" in namespace:
        assert namespace["state"].shape == (25 + 2 * 4,) and not namespace["env"].agents
    if "DMControlWrapper" in snippet:
        assert namespace["rollout"].batch_size[0] == 10
    if "MultiAgentOffPolicyAlgorithm" in snippet:  # 120 steps of 2 copies: one 60-step episode each
        assert namespace["result"].train_step == 120 and namespace["result"].train_episode == 2
