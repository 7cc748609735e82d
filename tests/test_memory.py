"""Sizes are checked against the machine's free memory, before anything is allocated, each refusal in one line."""

import numpy as np
import pytest

import swarm_clean as sc
from swarm_clean.analysis import registry, render
from swarm_clean.core import memory
from swarm_clean.interfaces.cli import main
from swarm_clean.learn.config import ImitationConfig, PPOConfig, TrainConfig
from swarm_clean.learn.train import train
from swarm_clean.maps.arena import ArenaSpec, estimated_bytes
from swarm_clean.policies.baselines import RandomPolicy

MiB = 2 ** 20


@pytest.fixture
def free(monkeypatch):
    """Sets the free memory the checks see (bytes); by default 16 MiB."""
    def set_free(n_bytes):
        monkeypatch.setattr(memory, "available_bytes", lambda: n_bytes)
    set_free(16 * MiB)
    return set_free


def _one_line(error) -> str:
    text = str(error.value)
    assert "\n" not in text
    return text


def test_the_free_memory_is_read_from_proc_meminfo():
    free = memory.available_bytes()
    assert free is None or free > MiB


def test_a_floor_larger_than_the_free_memory_is_refused_naming_both(free):
    with pytest.raises(ValueError) as error:
        ArenaSpec(rows=400, cols=500, dirt="none", obstacles="none")
    assert _one_line(error) == ("arena 500 x 400 needs about 38 MiB; this machine has 16 MiB free: "
                                "choose a smaller floor")
    assert ArenaSpec(rows=200, cols=200).layout().shape == (200, 200)  # 7.6 MiB fits
    free(2 * 2 ** 30)
    assert ArenaSpec(rows=1000, cols=1000, dirt="none", obstacles="none").rows == 1000  # once a fixed cap of 200


def test_obstacles_count_as_the_geoms_they_become(free):
    assert estimated_bytes(ArenaSpec(rows=50, cols=50, obstacles=500)) - estimated_bytes(
        ArenaSpec(rows=50, cols=50, obstacles="none")) == 500 * 18_000
    with pytest.raises(ValueError, match=r"^arena 100 x 100 needs about 19 MiB;"):
        ArenaSpec(rows=100, cols=100, obstacles=1000)


def test_the_arena_command_refuses_a_tile_geom_per_tile_in_one_line(free, tmp_path, capsys):
    out = tmp_path / "big.xml"
    assert main(["arena", "--arena", "40x40", "--out", str(out)]) == 2  # 1600 tile geoms, 27 MiB
    err = capsys.readouterr().err
    assert err == ("swarm-clean arena: error: the MJCF of arena 40 x 40 with a geom per tile needs about 28 MiB; "
                   "this machine has 16 MiB free: choose a smaller floor\n")
    assert not out.exists()
    assert main(["arena", "--arena", "20x20", "--out", str(out)]) == 0 and out.exists()


def test_a_cli_floor_too_large_is_one_line_without_traceback(free, tmp_path, capsys):
    assert main(["evaluate", "--arena", "1000x1000", "--policy", "random", "--episodes", "1"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("swarm-clean evaluate: error: arena 1000 x 1000 needs about 191 MiB; this machine has "
                          "16 MiB free") and err.count("\n") == 1


def test_a_team_spec_naming_more_ids_than_memory_holds_is_refused_before_expanding(free):
    free(MiB)
    with pytest.raises(ValueError) as error:
        registry.team_assignment("0-2=grassfire,3-99999=random")
    assert _one_line(error) == ("policy '0-2=grassfire,3-99999=random': a team of 100000 robot ids needs about "
                                "15 MiB; this machine has 1 MiB free: name fewer robots")
    with pytest.raises(ValueError, match="a team of 10000000 robot ids"):
        sc.load_policy("0-9999999=random", 3)
    assert len(registry.team_assignment("0-4999=random")) == 5000  # 781 KiB fits


def test_a_batch_of_arenas_larger_than_the_free_memory_is_refused(free):
    with pytest.raises(ValueError) as error:
        sc.make_batch_env(sc.ArenaSpec(), 2, n_arenas=20_000)
    assert _one_line(error).startswith("make_batch_env: 20000 arenas of 10 x 10 tiles with 2 robots needs about ")
    assert error.value.args[0].endswith("; this machine has 16 MiB free: use fewer arenas")
    assert sc.make_batch_env(sc.ArenaSpec(), 2, n_arenas=16).n_arenas == 16


def test_an_imitation_memory_larger_than_the_free_memory_is_refused_before_the_run_starts(free, tmp_path):
    config = TrainConfig(name="imitate", robots=2, arena=ArenaSpec(rows=3, cols=3, dirt="all", obstacles="none"),
                         steps=10, episodes=1, epsilon=None, ppo=PPOConfig(batch_size=32),
                         imitation=ImitationConfig(memory=200_000))
    with pytest.raises(ValueError) as error:
        train(config, tmp_path / "run", progress=False)
    # 2 networks x 200000 pairs x (37 float32 values + an int64 action) x 2 (old and new arrays in add)
    assert _one_line(error) == ("imitation.memory=200000 pairs of 37 values for 2 network(s) needs about 119 MiB; "
                                "this machine has 16 MiB free: lower imitation.memory")
    assert not (tmp_path / "run").exists()


def test_a_gif_whose_frames_pass_the_free_memory_stops_in_one_line_and_leaves_no_file(free, tmp_path):
    env = sc.make_env(sc.ArenaSpec(rows=4, cols=4), 1, seed=0)
    free(3 * 64 * 48 * 3 + 10)  # three 64 x 48 frames
    path = tmp_path / "clip.gif"
    with pytest.raises(ValueError) as error:
        render.record(env, [RandomPolicy()], path, size=(64, 48), max_steps=20, seed=0, progress=False)
    assert _one_line(error) == ("a GIF of 4 frames of 64 x 48 (frames x width x height x 3, held until the file is "
                                "written) needs about 36 KiB; this machine had 27 KiB free: write an .mp4 (streamed "
                                "to disk), or raise --speed or lower --max-steps or --episodes")
    assert list(tmp_path.iterdir()) == []


def test_an_mp4_streams_its_frames_and_is_not_bounded_by_them(free, tmp_path):
    env = sc.make_env(sc.ArenaSpec(rows=4, cols=4), 1, seed=0)
    free(3 * 64 * 48 * 3 + 10)
    recording = render.record(env, [RandomPolicy()], tmp_path / "clip.mp4", size=(64, 48), max_steps=20, seed=0,
                              progress=False)
    assert recording.frames > 3 and recording.path.stat().st_size > 0


def test_held_frames_count_every_frame_before_handing_it_on():
    class Sink:
        def __init__(self):
            self.frames = []

        def append_data(self, image):
            self.frames.append(image)

    sink = Sink()
    held = memory.HeldFrames(sink, "write less")
    held.free = 2 * 12
    frame = np.zeros((2, 2, 3), dtype=np.uint8)
    held.append_data(frame)
    held.append_data(frame)
    with pytest.raises(ValueError, match="a GIF of 3 frames of 2 x 2 .* needs about 36 B; this machine had 24 B free"):
        held.append_data(frame)
    assert len(sink.frames) == 2
