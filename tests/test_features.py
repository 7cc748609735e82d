"""The feature interface: an optional part adds observations, named rewards and stats, and is seeded;
a user's own feature reaches the learners (gym_env + SB3, swarm-clean train) and metrics.csv."""

import csv
import dataclasses
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from dm_env import specs

import swarm_clean as sc
from swarm_clean import FORWARD, TURN_LEFT
from swarm_clean.runs.folder import METRIC_COLUMNS
from swarm_clean.task.feature import stream_key
from swarm_clean.task.observations import flat_entries, flat_observation_space, flatten_observation


class Beacon(sc.Feature):
    """A test feature: a noisy reading per robot, a reward for standing on tile (3, 2), a step counter."""

    name = "beacon"
    components = ("on_beacon",)

    def __init__(self):
        self.random = np.random.RandomState()

    def episode_start(self, task, physics):
        self.steps = 0

    def after_motion(self, task, physics):
        self.steps += 1

    def observation_spec(self, task):
        return {"beacon": specs.Array((1,), np.float64, name="beacon")}

    def observe(self, task, physics, robot):
        return {"beacon": self.random.normal(size=1)}

    def reward(self, task, events):
        return {"on_beacon": [1.0 if tile == (3, 2) else 0.0 for tile in task.tile_list]}

    def stats(self):
        return {"steps": self.steps}

    def reseed(self, seed):
        self.random = np.random.RandomState(np.random.SeedSequence(seed).generate_state(1))


def _env(seed=0):
    return sc.make_env(sc.ArenaSpec(rows=5, cols=5, dirt=[(0, 4)], obstacles="none"), 1, start_poses=[(2, 2, 0)],
                       features=[Beacon()], seed=seed)


def test_a_feature_adds_its_observation_reward_component_and_stats():
    env = _env()
    first = env.reset()
    assert "beacon" in first.observation[0] and "beacon" in env.observation_spec()[0]
    timestep = env.step([FORWARD])
    assert env.task.rewards.last_components["on_beacon"].tolist() == [1.0]
    assert timestep.reward[0] == pytest.approx(-0.1 + 0.2 + 1.0)
    env.step([TURN_LEFT])
    stats = env.task.stats()
    assert stats["reward_components"]["on_beacon"] == [2.0]
    assert stats["beacon"] == {"steps": 2}
    assert stats["reward_per_robot"][0] == pytest.approx(sum(v[0] for v in stats["reward_components"].values()))


def test_reseed_restarts_every_stream_the_same_way():
    env = _env(seed=5)
    a = [env.reset().observation[0]["beacon"][0]] + [env.step([TURN_LEFT]).observation[0]["proximity"][0]]
    env.task.reseed(5)
    b = [env.reset().observation[0]["beacon"][0]] + [env.step([TURN_LEFT]).observation[0]["proximity"][0]]
    assert a == b
    assert _env(seed=6).reset().observation[0]["beacon"][0] != a[0]


def test_episode_stats_is_a_frozen_record_matching_stats():
    env = _env()
    env.reset()
    env.step([FORWARD])
    record = env.task.episode_stats()
    assert record.as_dict() == env.task.stats()
    assert record.cleaned_fraction == 0.0 and record.dirty_remaining == 1
    with pytest.raises(AttributeError):
        record.steps = 3


def test_features_must_be_feature_instances():
    with pytest.raises(ValueError, match="Feature instances"):
        sc.make_env(features=[object()])


# --- a user's own feature, outside the package ---------------------------------------------------
@dataclasses.dataclass(frozen=True)
class DirtLeftConfig:
    """How DirtLeft reports: its observation is the dirty share of the floor times ``scale``."""

    scale: float = 1.0


class DirtLeft(sc.Feature):
    """A test feature: every robot observes the share of the floor still dirty; it counts its looks."""

    name = "dirt_left"
    config = DirtLeftConfig
    entries = (sc.ObservationEntry("dirt_left", scale=0.5),)

    def __init__(self, config: DirtLeftConfig = DirtLeftConfig()):
        self.config = config

    def episode_start(self, task, physics):
        self.looks = [0] * task.n_robots

    def observation_spec(self, task):
        return {"dirt_left": specs.BoundedArray((1,), np.float64, 0.0, self.config.scale, name="dirt_left")}

    def observe(self, task, physics, robot):
        self.looks[robot] += 1
        maps = task.maps
        return {"dirt_left": np.array([self.config.scale * maps.dirty_remaining / max(maps.dirty_initial, 1)])}

    def stats(self):
        return {"looks": list(self.looks), "scale": self.config.scale, "all_looked": all(self.looks)}


SMALL = dict(arena=sc.ArenaSpec(rows=4, cols=4, obstacles="none"), seed=0)


def test_a_user_feature_entry_is_flattened_after_the_robot_own_with_its_scale():
    env = sc.make_env(n_robots=1, features=[DirtLeft(DirtLeftConfig(scale=2.0))], **SMALL)
    plain = sc.make_env(n_robots=1, **SMALL)
    observation = env.reset().observation[0]
    flat = flatten_observation(observation)
    assert flat.shape[0] == flatten_observation(plain.reset().observation[0]).shape[0] + 1
    assert flat[-1] == pytest.approx(0.5 * observation["dirt_left"][0]) and observation["dirt_left"][0] > 0
    key, shape, offset = flat_entries(env.observation_spec()[0])[-1]
    assert (key, shape, offset) == ("dirt_left", (1,), flat.shape[0] - 1)
    assert flat_observation_space(env).high[-1] == pytest.approx(1.0)  # 2.0 * 0.5


def test_a_user_feature_reaches_gym_env_and_an_sb3_learner():
    from stable_baselines3 import PPO

    env = sc.gym_env(features=[DirtLeft()], **SMALL, max_steps=20)
    assert env.observation_space.shape[0] == sc.gym_env(**SMALL).observation_space.shape[0] + 1
    observation, _ = env.reset(seed=1)
    assert env.observation_space.contains(observation)
    PPO("MlpPolicy", env, n_steps=64, batch_size=32, n_epochs=1, seed=0).learn(64)
    assert env.env.task.stats()["dirt_left"]["looks"][0] > 0


def test_features_may_be_named_by_class_with_their_config():
    spec = sc.FeatureSpec(f"{Path(__file__)}:DirtLeft", {"scale": 3.0})
    env = sc.EnvSettings(arena=SMALL["arena"], features=[spec.to_dict()]).make_env(seed=0)
    assert env.reset().observation[0]["dirt_left"][0] > 1.0  # 3 x the dirty share
    assert sc.EnvSettings.from_dict(sc.EnvSettings(features=[spec]).to_dict()).features == (spec,)
    with pytest.raises(ValueError, match="unknown dirt_left key"):
        sc.FeatureSpec(f"{Path(__file__)}:DirtLeft", {"scal": 3.0})
    with pytest.raises(ValueError, match="no Feature subclass called 'Nowhere'"):
        sc.FeatureSpec(f"{Path(__file__)}:Nowhere")
    with pytest.raises(ValueError, match="module:Class"):
        sc.make_env(features=["DirtLeft"])


def test_an_observation_entry_nobody_declared_is_an_error_naming_it():
    class Loud(sc.Feature):
        name = "loud"

        def observe(self, task, physics, robot):
            return {"loudness": np.ones(1)}

    env = sc.make_env(n_robots=1, features=[Loud()], **SMALL)
    with pytest.raises(ValueError, match="'loudness' is declared by no"):
        flatten_observation(env.reset().observation[0])
    with pytest.raises(ValueError, match="declared"):
        type("Clash", (sc.Feature,), {"entries": (sc.ObservationEntry("lidar", scale=1.0),)})


def test_swarm_clean_train_runs_a_user_feature_into_metrics_csv(tmp_path):
    config = tmp_path / "dirt.yaml"
    config.write_text("name: dirt\nrobots: 2\narena: {rows: 4, cols: 4, obstacles: none}\nsteps: 8\nepisodes: 2\n"
                      f"features:\n  - class: {Path(__file__)}:DirtLeft\n    config: {{scale: 2.0}}\n")
    out = tmp_path / "run"
    subprocess.run([str(Path(sys.executable).parent / "swarm-clean"), "train", "--config", str(config), "--out",
                    str(out), "--quiet"], check=True, capture_output=True, cwd=tmp_path)
    with open(out / "metrics.csv", newline="") as handle:
        reader = csv.DictReader(handle)
        rows = list(reader)
    assert tuple(reader.fieldnames) == METRIC_COLUMNS + ("dirt_left.looks", "dirt_left.scale", "dirt_left.all_looked")
    assert [(r["episode"], r["robot"]) for r in rows] == [("1", "0"), ("1", "1"), ("2", "0"), ("2", "1")]
    assert all(int(r["dirt_left.looks"]) == 9 and float(r["dirt_left.scale"]) == 2.0 for r in rows)  # reset + 8 steps
    assert sc.TrainConfig.from_run(out).features == (sc.FeatureSpec(f"{Path(__file__)}:DirtLeft", {"scale": 2.0}),)


def test_the_built_ins_flatten_in_the_order_trained_policies_saw():
    arena = sc.ArenaSpec.from_map("#######\n#B....#\n#.....#\n#######")
    env = sc.make_env(arena, 1, compass=True, battery=sc.BatteryConfig(), lidar=sc.LidarConfig(beams=4),
                      comm=sc.CommConfig(), marks=sc.MarkConfig(kind="target"), seed=0)
    assert [key for key, _, _ in flat_entries(env.observation_spec()[0])] == [
        "position", "heading", "proximity", "local_map", "nearest_target", "battery", "base", "docked", "lidar", "marks"]
    assert [f.name for f in env.task.features] == ["compass", "battery", "lidar", "comm", "marks"]


def test_streams_keep_the_built_ins_numbers_and_other_names_a_stable_hash():
    assert [stream_key(name) for name in ("comm", "battery", "lidar", "marks")] == [1, 2, 3, 4]
    assert stream_key("dirt_left") == 13214189798163162051  # SHA-256's first 8 bytes, the same on every machine


def test_ego_map_is_the_private_map_patch_turned_to_the_heading():
    import swarm_clean as sc
    from swarm_clean.task.tilemaps import TileState

    env = sc.make_env(sc.ArenaSpec(rows=6, cols=6, dirt="all", obstacles="none"), 1, seed=0, ego_map=True,
                      backend="tiles", start_poses=[(0, 2, 90)])  # facing +y, the outer wall to its right (-x)
    observation = env.reset().observation[0]
    ego, world = observation["ego_map"], observation["local_map"]
    r = 2
    assert ego[r + 1, r] == world[r, r + 1]  # ahead: +y
    assert ego[r, r + 1] == world[r - 1, r] == TileState.OBSTACLE  # left of a robot facing +y is -x: off-grid
    assert ego[r, r - 1] == world[r + 1, r] == TileState.DIRTY  # to its right, +x: perceived, dirty
    for _ in range(2):  # turn to face -y: ahead is then -y, and the wall lies to its right
        observation = env.step([sc.TURN_LEFT]).observation[0]
    ego, world = observation["ego_map"], observation["local_map"]
    # Facing -y: the cell f ahead and l to the left is world offset (l, -f).
    expected = np.array([[world[r + left, r - ahead] for left in range(-r, r + 1)] for ahead in range(-r, r + 1)])
    assert np.array_equal(ego, expected)
    assert ego[r, r - 1] == TileState.OBSTACLE  # the wall (-x) now to its right


@pytest.mark.parametrize("backend", ["tiles", "physics"])
def test_blocked_reads_one_after_a_step_that_ended_in_a_contact(backend):
    env = sc.make_env(sc.ArenaSpec(rows=4, cols=4, dirt="all", obstacles="none"), 1, seed=0, blocked=True,
                      backend=backend, start_poses=[(0, 0, 180)])  # facing the outer wall (-x)
    assert env.reset().observation[0]["blocked"].tolist() == [0.0]
    assert env.step([FORWARD]).observation[0]["blocked"].tolist() == [1.0]  # into the wall: stays on (0, 0)
    assert env.step([TURN_LEFT]).observation[0]["blocked"].tolist() == [0.0]
    assert env.step([FORWARD]).observation[0]["blocked"].tolist() == [1.0]  # facing -y: the wall again
    env.step([TURN_LEFT])
    timestep = env.step([FORWARD])  # facing +x: a free tile
    assert timestep.observation[0]["blocked"].tolist() == [0.0] and timestep.observation[0]["tile"].tolist() == [1, 0]
