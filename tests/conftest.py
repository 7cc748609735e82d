"""Shared fixtures: small arenas keep the physics tests quick."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest

import swarm_clean as sc
from swarm_clean.learn import rollout

EXPERIMENTS = Path(__file__).resolve().parents[1] / "experiments"


def _load_experiment(name: str):
    spec = importlib.util.spec_from_file_location(name, EXPERIMENTS / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="session")
def experiment_script():
    """``experiment_script(name)``: experiments/<name>.py loaded as a module (the scripts are not a package)."""
    return _load_experiment


@pytest.fixture
def open_arena():
    """A 5 x 5 floor without obstacles, one dirty tile in a corner (a clean floor would end the episode at once)."""
    return sc.ArenaSpec(rows=5, cols=5, dirt=[(4, 4)], obstacles="none")


def heading_deg(env, i=0):
    """Robot i's yaw in degrees, in [-180, 180)."""
    return float(np.degrees(env.physics.robot_pose(i)[2]))


def alive(pid: int) -> bool:
    """Whether process ``pid`` exists and is not a zombie."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except FileNotFoundError:
        return False


class Recorded:
    """The ArenaWorkers that training made, and whether the next ones use processes."""

    def __init__(self):
        self.made, self.processes = [], True


@pytest.fixture
def recorded(monkeypatch):
    """Records every ArenaWorkers that ``train`` makes; ``processes`` set False plays the segments here."""
    record = Recorded()

    class RecordingWorkers(rollout.ArenaWorkers):
        def __init__(self, *args, **kwargs):
            super().__init__(*args, **{"processes": record.processes, **kwargs})
            record.made.append(self)

    monkeypatch.setattr("swarm_clean.learn.train.ArenaWorkers", RecordingWorkers)
    return record
