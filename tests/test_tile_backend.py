"""backend='tiles' runs the same task as the physics: every feature gives the same observations, rewards and stats
on a seeded 1-robot episode with the IR noise off; bad backends are one-line errors; settings, YAML and the CLI
carry the backend; the tile env pickles and carries on."""

import copy
import pickle

import numpy as np
import pytest
import yaml

import swarm_clean as sc
from swarm_clean.core import epuck
from swarm_clean.interfaces.cli import main
from swarm_clean.learn.config import TrainConfig
from swarm_clean.sim import tile_model
from swarm_clean.sim.tile_physics import TilePhysics
from swarm_clean.task.features.battery import BatteryConfig
from swarm_clean.task.features.lidar import LidarConfig
from swarm_clean.task.features.marks import MarkConfig
from swarm_clean.task.features.radio import CommConfig
from swarm_clean.task.settings import EnvSettings

# A walled room with a base, two obstacles and dirt nearly everywhere: 60 random primitives bump into walls and
# obstacles, clean, and (with a battery) leave the base and come back.
ROOM = """
##########
#Bddddddd#
#ddoddddd#
#dddddddd#
#ddddodd.#
#dddddddd#
##########
"""
STEPS = 60
TILE = sc.ArenaSpec.from_map(ROOM).tile_size

# The physics ends a primitive within 4 mm and 1.5 degrees of a tile centre and cardinal heading; the tiles are
# exactly there. What is computed from the pose can differ by that much, everything else must be equal.
POSITION_TOL = 5e-3  # m
HEADING_TOL = 0.03  # on (sin, cos)
# An IR reading is a function of the distance to what it sees, which moves with the pose: compared as distances.
IR_DISTANCE_TOL = POSITION_TOL
# Battery levels integrate the primitives' durations and path lengths. A blocked FORWARD takes 14 or 15 control
# periods in the physics (by the few mm it starts off the centre) and 15 in the tile model, so each one may differ
# by one period (0.1 s: 1/600 of the capacity while charging on the base); paths differ by mm (0.017 per metre).
# 60 steps with the ~10 blocked moves these seeds make stay well inside 1 % of the capacity.
BATTERY_TOL = 0.01


def _vector_tolerance(reference):
    """A vector in the robot's frame (a LiDAR distance, the way to a target or the base): its end moves by the
    pose's offset plus its length times the heading's."""
    return POSITION_TOL + HEADING_TOL * np.abs(np.asarray(reference, dtype=float))


def _beam_tolerance(distance):
    """A LiDAR beam of length d: its end moves by the pose's offset plus d times the heading's, across the
    beam; on a face it meets at incidence phi from the normal, the reading moves by that over cos(phi), and
    every face lies half a tile or more from a tile centre, so 1 / cos(phi) <= d / (tile / 2). Beams that
    graze a face (10 degrees off a wall, say) do differ by centimetres; most beams agree within 1 cm."""
    distance = np.asarray(distance, dtype=float)
    return _vector_tolerance(distance) * np.maximum(1.0, distance / (TILE / 2))


def _ir_distances(raw):
    return np.array([epuck.ir_distance_for_raw(r) for r in np.asarray(raw).ravel()])


NEAR = {
    "position": lambda a: POSITION_TOL,
    "heading": lambda a: HEADING_TOL,
    "lidar": _beam_tolerance,
    "nearest_target": lambda a: _vector_tolerance(np.linalg.norm(a)),
    "base": lambda a: _vector_tolerance(a[2]),  # (forward, left, distance): the distance bounds both
    "battery": lambda a: BATTERY_TOL,
}
NEAR_STATS = {"battery.level": BATTERY_TOL, "battery.energy_used": BATTERY_TOL}

CASES = {
    "cross": {},
    "tile": dict(perception="tile"),
    "paper": dict(observation="paper"),
    "comm_ideal": dict(comm=CommConfig(mode="ideal")),
    "comm_random_error": dict(comm=CommConfig(mode="random_error", error=0.3)),
    "comm_rt_aloha": dict(comm=CommConfig(mode="rt_aloha")),
    "marks": dict(marks=MarkConfig()),
    "marks_tile": dict(marks=MarkConfig(), perception="tile"),
    "battery": dict(battery=BatteryConfig(), reward=sc.RewardConfig.vacuum()),
    "lidar": dict(lidar=LidarConfig(noise=0.0)),
    "compass": dict(compass=True),
    "ego_map": dict(ego_map=True),
    "blocked": dict(blocked=True),
}


def _episode(backend, seed, **kwargs):
    env = sc.make_env(sc.ArenaSpec.from_map(ROOM), 1, seed=seed, backend=backend, ir_noise=False, max_steps=STEPS,
                      **kwargs)
    timestep = env.reset()
    actions = np.random.default_rng(seed)
    observations, rewards = [timestep.observation[0]], []
    while not timestep.last():
        timestep = env.step(actions.integers(0, 3, size=1))
        observations.append(timestep.observation[0])
        rewards.append(timestep.reward)
    return observations, rewards, env.task.stats()


def _flat(stats, prefix=""):
    flat = {}
    for key, value in stats.items():
        if isinstance(value, dict):
            flat.update(_flat(value, f"{prefix}{key}."))
        else:
            flat[prefix + key] = value
    return flat


def _assert_same_observation(physics, tiles, step):
    assert list(physics) == list(tiles)
    for key, expected in physics.items():
        got, where = tiles[key], f"step {step}, {key!r}"
        assert np.shape(got) == np.shape(expected) and np.asarray(got).dtype == np.asarray(expected).dtype, where
        if key == "proximity":
            assert np.abs(_ir_distances(got) - _ir_distances(expected)).max() <= IR_DISTANCE_TOL, where
        elif key in NEAR:
            assert np.all(np.abs(np.asarray(got, float) - expected) <= NEAR[key](expected)), where
        else:
            assert np.array_equal(got, expected), where


@pytest.mark.parametrize("case", CASES)
@pytest.mark.parametrize("seed", [3, 4])
def test_every_feature_gives_the_same_episode_on_both_backends(case, seed):
    physics = _episode("physics", seed, **CASES[case])
    tiles = _episode("tiles", seed, **CASES[case])
    assert len(physics[0]) == len(tiles[0]) == STEPS + 1
    for step, (expected, got) in enumerate(zip(physics[0], tiles[0])):
        _assert_same_observation(expected, got, step)
    if case == "lidar":
        misses = np.concatenate([np.abs(a["lidar"] - b["lidar"]) for a, b in zip(physics[0], tiles[0])])
        assert np.mean(misses <= 0.01) >= 0.95
    assert all(np.array_equal(a, b) for a, b in zip(physics[1], tiles[1]))
    expected, got = _flat(physics[2]), _flat(tiles[2])
    assert set(expected) == set(got)
    for key, value in expected.items():
        if key in NEAR_STATS:
            assert np.allclose(got[key], value, rtol=0, atol=NEAR_STATS[key]), key
        else:
            assert got[key] == value, key


def test_the_episodes_compared_bump_into_things_and_clean():
    _, _, stats = _episode("tiles", 3)
    assert sum(stats["collisions_per_robot"]) >= 3 and sum(stats["cleaned_per_robot"]) >= 5


def test_ir_noise_off_reads_the_noiseless_table_and_noise_is_the_default():
    noisy, quiet = (sc.make_env(sc.ArenaSpec.from_map(ROOM), 1, seed=3, backend=backend, start_poses=[(1, 1, 180)],
                                **kwargs) for backend, kwargs in (("physics", {}), ("physics", {"ir_noise": False})))
    noisy_ir, quiet_ir = (env.reset().observation[0]["proximity"] for env in (noisy, quiet))
    assert np.array_equal(quiet_ir, epuck.ir_raw(quiet.physics.proximity_distances())[0])
    seen = quiet_ir > epuck.IR_RAW[-1]  # facing the wall west of the base
    assert seen.any() and not np.array_equal(noisy_ir[seen], quiet_ir[seen])
    with pytest.raises(ValueError, match="ir_noise must be true or false"):
        sc.make_env(ir_noise="no")


@pytest.mark.parametrize("kwargs, words", [
    (dict(backend="nope"), ["backend='nope'", "physics", "tiles"]),
    (dict(backend="tiles", action_mode="wheels"), ["backend='tiles'", "action_mode='wheels'", "backend='physics'"]),
])
def test_a_bad_backend_is_a_one_line_error(kwargs, words):
    for build in (lambda: sc.make_env(**kwargs), lambda: EnvSettings(**kwargs)):
        with pytest.raises(ValueError) as error:
            build()
        message = str(error.value)
        assert "\n" not in message and all(word in message for word in words), message


def test_the_tile_env_pickles_and_deepcopies_and_carries_on():
    env = sc.make_env(sc.ArenaSpec.from_map(ROOM), 1, seed=5, backend="tiles", marks=MarkConfig(),
                      lidar=LidarConfig())
    env.reset()
    for action in (0, 1, 0, 0, 2, 0):
        env.step([action])
    copies = [copy.deepcopy(env), pickle.loads(pickle.dumps(env))]
    for action in (0, 0, 1, 0, 2, 0, 0):
        expected = env.step([action])
        for other in copies:
            got = other.step([action])
            assert np.array_equal(got.reward, expected.reward)
            assert all(np.array_equal(got.observation[0][k], v) for k, v in expected.observation[0].items())
    assert all(other.task.stats() == env.task.stats() for other in copies)


def test_settings_and_yaml_carry_the_backend_and_old_configs_stay_on_the_physics():
    config = TrainConfig.from_dict({"backend": "tiles", "arena": {"rows": 3, "cols": 3}, "steps": 5})
    again = TrainConfig.from_dict(yaml.safe_load(config.to_yaml()))
    assert again == config and again.to_dict()["backend"] == "tiles"
    assert again.env_settings().backend == "tiles"
    assert isinstance(again.make_env(seed=0).physics, TilePhysics)
    assert EnvSettings.from_dict(EnvSettings(backend="tiles").to_dict()).backend == "tiles"
    old = TrainConfig.from_dict({"arena": {"rows": 3, "cols": 3}})
    assert old.backend == "physics" and not isinstance(old.make_env(seed=0).physics, TilePhysics)
    with pytest.raises(ValueError, match=r"config.backend='mujoco' is not one of \['physics', 'tiles'\]"):
        TrainConfig.from_dict({"backend": "mujoco"})


def test_swarm_clean_train_runs_on_the_tile_backend(tmp_path, capsys):
    out = tmp_path / "run"
    flags = ["--arena", "3x3", "--dirt", "all", "--obstacles", "none", "--steps", "5", "--quiet"]
    assert main(["train", *flags, "--episodes", "2", "--backend", "tiles", "--out", str(out)]) == 0
    assert "done: 2 episodes" in capsys.readouterr().out
    assert yaml.safe_load((out / "config.yaml").read_text())["backend"] == "tiles"
    assert isinstance(TrainConfig.from_run(out).make_env(seed=0).physics, TilePhysics)
    assert main(["evaluate", "--policy", f"ppo:{out}", "--episodes", "1"]) == 0  # in the physics, the judge
    assert "backend physics" in capsys.readouterr().out
    assert main(["evaluate", "--policy", f"ppo:{out}", "--episodes", "1", "--backend", "tiles"]) == 0
    assert "backend tiles" in capsys.readouterr().out


def test_the_cli_refuses_a_bad_backend_in_one_line(tmp_path, capsys):
    assert main(["train", "--dry-run", "--backend", "mujoco"]) == 2
    assert "--backend" in capsys.readouterr().err
    assert main(["evaluate", "--policy", "braitenberg", "--backend", "tiles", "--episodes", "1"]) == 2
    error = capsys.readouterr().err
    assert error.count("\n") == 1 and "backend='tiles'" in error and "action_mode='wheels'" in error
    path = tmp_path / "c.yaml"
    path.write_text("backend: nope\n")
    assert main(["train", "--config", str(path), "--dry-run"]) == 2
    error = capsys.readouterr().err
    assert error.count("\n") == 1 and "config.backend='nope'" in error


def test_measure_tiles_writes_the_measurements_and_counts_what_changed(tmp_path, capsys, monkeypatch):
    shipped = tile_model.load()
    monkeypatch.setattr(tile_model, "measure", lambda: shipped)  # the real one runs MuJoCo for half a minute
    out = tmp_path / "model.json"
    assert main(["measure-tiles", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "move" in printed and "blocked_static" in printed
    assert f"0 of {shipped.ir_table.size} entries differ" in printed and "durations the same" in printed
    written = tile_model.load(out)
    assert np.array_equal(written.periods, shipped.periods) and np.allclose(written.ir_table, shipped.ir_table)
    assert main(["measure-tiles", "--out", str(tmp_path)]) == 2
