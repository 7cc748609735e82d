"""Fingerprints of seeded rollouts and training runs: proves a refactor changed no behaviour.

Plays short seeded episodes of every feature (radio modes, marks kinds, battery, LiDAR, compass,
perception, observation modes, wheels, rooms, the adapters) and hashes everything a step gives:
observations, rewards, poses, stats; trains tiny runs of every update mode through the CLI and
hashes their ``metrics.csv`` without the wall-time column. Only the public API and the CLI are
used, so the same script runs before and after a move of the package's modules.

    python experiments/rollout_hashes.py --out before.json
    python experiments/rollout_hashes.py --check before.json   # exit 1 and name what differs
"""

from __future__ import annotations

import argparse
import csv
import hashlib
import json
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

import swarm_clean as sc
from swarm_clean import rooms

STEPS = 40
BASE_MAP = """
##########
#B.......#
#..o.....#
#........#
#.....o..#
#B.......#
##########
"""


def _digest(values) -> str:
    hasher = hashlib.sha256()

    def feed(value):
        if isinstance(value, dict):
            for key in sorted(value):
                hasher.update(str(key).encode())
                feed(value[key])
        elif isinstance(value, (list, tuple)):
            for item in value:
                feed(item)
        elif value is None:
            hasher.update(b"None")
        else:
            array = np.asarray(value)
            hasher.update(str(array.dtype).encode() + str(array.shape).encode())
            hasher.update(np.ascontiguousarray(array).tobytes())

    feed(values)
    return hasher.hexdigest()[:16]


def _cases():
    small = sc.ArenaSpec(rows=6, cols=6, seed=3)
    ref = sc.ArenaSpec()
    based = sc.ArenaSpec.from_map(BASE_MAP)
    yield "reference_1", dict(arena=ref, n_robots=1)
    yield "reference_2", dict(arena=ref, n_robots=2)
    yield "paper_obs", dict(arena=ref, n_robots=2, observation="paper")
    yield "perception_tile", dict(arena=ref, n_robots=2, perception="tile", patch_radius=3)
    yield "compass", dict(arena=ref, n_robots=2, compass=True)
    yield "wheels", dict(arena=small, n_robots=2, action_mode="wheels")
    for mode, extra in (("ideal", {}), ("random_error", {"error": 0.3}), ("rt_aloha", {"p": 0.3})):
        yield f"comm_{mode}", dict(arena=ref, n_robots=3, comm=sc.CommConfig(mode=mode, range=3, **extra))
    for kind in ("visited", "target", "dirt_seen"):
        yield f"marks_{kind}", dict(arena=ref, n_robots=2, marks=sc.MarkConfig(kind=kind))
    yield "battery", dict(arena=based, n_robots=2, battery=sc.BatteryConfig())
    yield "lidar", dict(arena=based, n_robots=1, lidar=sc.LidarConfig(), battery=sc.BatteryConfig(), patch_radius=4)
    yield "rooms_2", dict(arena=rooms.generate(2, seed=4), n_robots=1, battery=sc.BatteryConfig(),
                          lidar=sc.LidarConfig())
    yield "six_20x20", dict(arena=sc.ArenaSpec(rows=20, cols=20, seed=1), n_robots=6,
                            comm=sc.CommConfig(mode="rt_aloha", p=0.3, range=4))


def rollout_hash(settings: dict, seed: int) -> str:
    env = sc.make_env(seed=seed, **settings)
    rng = np.random.default_rng(seed)
    spec = env.action_spec()
    n = settings["n_robots"]
    record = []
    timestep = env.reset()
    record.append(timestep.observation)
    for _ in range(STEPS):
        if settings.get("action_mode") == "wheels":
            action = rng.uniform(-6.0, 6.0, size=spec.shape)
        else:
            action = rng.integers(0, 3, size=n)
        timestep = env.step(action)
        poses = [env.physics.robot_pose(i) for i in range(n)]
        record.append([timestep.observation, timestep.reward, timestep.discount, poses])
        if timestep.last():
            break
    record.append(env.task.stats())
    env.close()
    return _digest(record)


def adapter_hashes() -> dict:
    hashes = {}
    gym = sc.gym_env(n_robots=1, seed=2)
    obs, _ = gym.reset(seed=2)
    rows = [obs]
    for step in range(STEPS):
        obs, reward, terminated, truncated, info = gym.step(step % 3)
        rows.append([obs, reward, terminated, truncated])
    hashes["gym_env"] = _digest(rows)
    gym.close()
    par = sc.parallel_env(n_robots=2, seed=5)
    obs, _ = par.reset(seed=5)
    rows = [obs]
    for step in range(STEPS):
        obs, rewards, terms, truncs, infos = par.step({agent: (step + k) % 3 for k, agent in enumerate(par.agents)})
        rows.append([obs, rewards, terms, truncs])
    hashes["parallel_env"] = _digest(rows)
    par.close()
    return hashes


TRAIN_CONFIGS = {
    "episode": "robots: 2\narena: {rows: 5, cols: 5}\nsteps: 30\nepisodes: 3\nupdate: episode\nseed: 4\n",
    "step": "robots: 1\narena: {rows: 5, cols: 5}\nsteps: 20\nepisodes: 2\nupdate: step\nseed: 5\n",
    "every": "robots: 2\narena: {rows: 5, cols: 5}\nsteps: 30\nepisodes: 3\nupdate: every:10\nseed: 6\n"
             "comm: {mode: rt_aloha, p: 0.3}\n",
    "shared_marks": "robots: 2\narena: {rows: 5, cols: 5}\nsteps: 30\nepisodes: 2\nsharing: shared\nseed: 7\n"
                    "marks: {kind: visited}\n",
    "two_arenas": "robots: 2\narena: {rows: 5, cols: 5}\nsteps: 30\nepisodes: 4\nn_envs: 2\nseed: 8\n",
    "vacuum": (Path(__file__).parent / "vacuum_curriculum_small.yaml").read_text()
    .replace("episodes: 250", "episodes: 4").replace("steps: 200", "steps: 40")
    .replace("episodes: 60", "episodes: 2").replace("eval_every: 10", "eval_every: 2"),
}


def train_hashes() -> dict:
    hashes = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name, text in TRAIN_CONFIGS.items():
            config = Path(tmp) / f"{name}.yaml"
            config.write_text(text if text.startswith("name:") or "\nname:" in text else f"name: {name}\n" + text)
            out = Path(tmp) / name
            subprocess.run([str(Path(sys.executable).parent / "swarm-clean"), "train", "--config", str(config), "--out",
                            str(out)], check=True, capture_output=True)
            with open(out / "metrics.csv") as handle:
                rows = [{k: v for k, v in row.items() if k != "wall_time"} for row in csv.DictReader(handle)]
            hashes[f"train_{name}"] = _digest([list(row.items()) for row in rows])
    return hashes


def all_hashes(train: bool = True) -> dict:
    hashes = {name: rollout_hash(settings, seed=11) for name, settings in _cases()}
    hashes.update(adapter_hashes())
    if train:
        hashes.update(train_hashes())
    return hashes


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", help="write the fingerprints to this JSON file")
    parser.add_argument("--check", help="compare with the fingerprints in this JSON file")
    parser.add_argument("--no-train", action="store_true", help="rollouts only (seconds, not minutes)")
    args = parser.parse_args()
    hashes = all_hashes(train=not args.no_train)
    print(json.dumps(hashes, indent=1))
    if args.out:
        Path(args.out).write_text(json.dumps(hashes, indent=1) + "\n")
    if args.check:
        expected = json.loads(Path(args.check).read_text())
        differ = [name for name in hashes if name in expected and expected[name] != hashes[name]]
        missing = [name for name in expected if name not in hashes and not (args.no_train and name.startswith("train_"))]
        if differ or missing:
            print(f"differ: {differ}; not computed: {missing}")
            return 1
        print(f"all {len(hashes)} fingerprints match {args.check}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
