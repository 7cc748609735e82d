"""Marks in a batch of tile arenas: B arenas equal B single tile envs with marks, seed for seed, bit for bit."""

import numpy as np
import pytest

import swarm_clean as sc
from swarm_clean.task.batch import BatchEnv
from swarm_clean.task.looped import LoopedBatchEnv
from tests.batch_checks import FLOORS, begin_against_singles, play, same_step_against_next_step

@pytest.mark.parametrize("n_robots", [2, 6])
@pytest.mark.parametrize("marks, options", [
    (sc.MarkConfig(kind="visited", decay=0.1), {}),
    (sc.MarkConfig(kind="target", decay=0.05), {"perception": "tile", "patch_radius": 1}),
    (sc.MarkConfig(kind="dirt_seen", decay=0.3, strength=2.0), {"compass": True, "blocked": True}),
    (sc.MarkConfig(kind="target", decay=0.0), {"observation": "portable", "ego_map": True}),
])
def test_batched_marks_equal_separate_tile_envs_step_by_step_through_autoreset(n_robots, marks, options):
    assert sc.make_batch_env(FLOORS[n_robots], n_robots, n_arenas=2, marks=marks, **options).marks is not None
    play(FLOORS[n_robots], n_robots, dict(options, marks=marks), lambda stats: stats["marks"]["deposits"])

@pytest.mark.parametrize("kind", ["visited", "target", "dirt_seen"])
def test_same_step_autoreset_keeps_the_marks_last_observation_and_stats(kind):
    marks = sc.MarkConfig(kind=kind, decay=0.2)
    kwargs = {"arena": FLOORS[2], "n_robots": 2, "n_arenas": 2, "seed": 3, "max_steps": 6, "marks": marks}
    nxt, same, restarted = same_step_against_next_step(kwargs, np.array([[0, 1], [2, 0]]), 6)
    assert same.final_stats[0]["marks"]["deposits"] > 0  # the helper checked them against the next-step batch
    assert same.stats(0)["marks"] == {"deposits": 0, "reads": 0, "tiles_marked": 0, "tiles_ever_marked": 0}
    assert not restarted["marks"].any()  # a new episode starts on a bare floor


def test_begin_plays_each_arenas_own_seed_with_marks():
    begin_against_singles(FLOORS[2], 2, {"marks": sc.MarkConfig(kind="dirt_seen", decay=0.1)}, [5, 9],
                          np.array([[0, 0], [1, 0]]), 8)

def test_marks_with_a_feature_the_batch_lacks_still_step_single_envs():
    batch = sc.make_batch_env(n_robots=2, n_arenas=2, seed=0, marks={"kind": "visited"},
                              features=["swarm_clean.task.feature:Feature"])
    assert isinstance(batch, LoopedBatchEnv)
    assert batch.reset()["marks"].shape == (2, 2, 5, 5)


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
