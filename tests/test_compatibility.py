"""What was written before the package was layered still loads: every YAML config, every committed run's config, and the
committed checkpoints (their zips pickle the old flat module names, swarm_clean.ippo and swarm_clean.encoders)."""

import sys
from pathlib import Path

import numpy as np
import pytest

from swarm_clean.analysis.evaluate import load_fitted_team, resolve_settings, run_episode
from swarm_clean.learn.config import TrainConfig

EXPERIMENTS = Path(__file__).resolve().parents[1] / "experiments"
CONFIGS = sorted(EXPERIMENTS.glob("*.yaml"))
RUN_CONFIGS = sorted((EXPERIMENTS / "results").rglob("config.yaml"))


@pytest.mark.parametrize("path", CONFIGS, ids=[p.name for p in CONFIGS])
def test_every_experiment_config_loads(path):
    config = TrainConfig.from_yaml(path)
    assert config.env_settings().n_robots == config.robots


def test_every_committed_run_config_loads():
    assert len(RUN_CONFIGS) > 100
    for path in RUN_CONFIGS:
        TrainConfig.from_yaml(path)


@pytest.mark.parametrize("run", [
    "full/run1_1robot_1000x300/seed_1",  # the MLP actor-critic, swarm_clean.ippo.MixturePolicy
    "vacuum/imitation_only/seed_11",  # swarm_clean.encoders.MultiEncoderExtractor
])
def test_a_checkpoint_written_before_the_move_drives_its_robots(run):
    spec = f"ppo:{EXPERIMENTS / 'results' / run}"
    settings, team = load_fitted_team(spec, resolve_settings(spec, max_steps=5), deterministic=True)
    env = settings.make_env(seed=3)
    result = run_episode(env, team, seed=3, max_steps=5)
    assert result.steps == 5 and np.isfinite(result.stats["reward_per_robot"]).all()
    assert not any(name in sys.modules for name in ("swarm_clean.ippo", "swarm_clean.encoders"))
