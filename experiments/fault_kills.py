"""SIGKILL a training run at many random moments, resume it after each, and compare with a run never stopped.

    python experiments/fault_kills.py                    # 20 kills of a 64-arena, 2-robot tile run
    python experiments/fault_kills.py --kills 5 --arenas 16
    python experiments/fault_kills.py --run curriculum   # 20 kills of a curriculum run with imitation

``--run tiles`` (``backend: tiles``, ``n_envs`` arenas, 2 robots on the reference floor, short
episodes, a checkpoint every round) writes ``results/fault_kills.json``. ``--run curriculum`` is a
small ``vacuum_curriculum_small.yaml``: 1 robot with a battery on the curriculum's rooms of levels
0-2, its first episodes and then 30 % of the rest driven by grassfire+return and cloned into the
actor (the expert memory is part of each checkpoint), PPO in the others, a checkpoint every
episode; its threshold is 0, so the levels unlock on schedule (at episodes 8 and 16) and the kills
land on every level; it writes ``results/fault_kills_curriculum.json``.

The run trains in a child process; after a time drawn from a seeded generator (uniform from when
the uninterrupted run wrote its first checkpoint to a tenth of the rest of it, so most lives make
some progress and most kills land before the run can finish; on a loaded machine some lives die
before their first checkpoint, which the resume must survive too) the child gets SIGKILL (no handler
runs), and ``swarm-clean train --resume`` takes over, ``--kills`` times. At the end the run's
``metrics.csv`` (wall times aside), every robot's final weights and (curriculum) ``curriculum.csv``
are compared with an uninterrupted run of the same config.
"""

from __future__ import annotations

import argparse
import io
import json
import subprocess
import sys
import tempfile
import time
import zipfile
from pathlib import Path

HERE = Path(__file__).resolve().parent


def _config(arenas: int, episodes: int, folder: Path) -> Path:
    path = folder / "config.yaml"
    path.write_text("\n".join([
        "name: fault_kills", "robots: 2", "steps: 40", f"episodes: {episodes}", "update: episode",
        f"n_envs: {arenas}", "backend: tiles", f"checkpoint_every: {arenas}", "seed: 3",
        f"ppo: {{batch_size: {64 * arenas}, n_epochs: 2}}", ""]))
    return path


def _curriculum_config(episodes: int, folder: Path) -> Path:
    path = folder / "config.yaml"
    path.write_text("\n".join([
        "name: fault_kills_curriculum", "robots: 1", "steps: 60", f"episodes: {episodes}", "update: every:64",
        "observation: local", "battery: {}", "patch_radius: 3",
        "curriculum: {levels: [0, 1, 2], maps_per_level: 2, held_out: 1, threshold: 0.0, eval_every: 8,"
        " min_clean: 0.8, deterministic: true}",
        "imitation: {expert: grassfire+return, episodes: 6, mix: 0.3, epochs: 2, memory: 1024}",
        "ppo: {batch_size: 64, n_epochs: 2}", "checkpoint_every: 1", "seed: 11", ""]))
    return path


def _train(config: Path, out: Path, resume: bool) -> subprocess.Popen:
    command = [sys.executable, "-m", "swarm_clean.interfaces.cli", "train", "--config", str(config), "--out",
               str(out), "--quiet", *(["--resume"] if resume else [])]
    return subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)


def comparable_rows(path: Path) -> list[list[str]]:
    """metrics.csv's rows without the wall time (the one column a resumed run may change)."""
    rows = [line.split(",") for line in path.read_text().splitlines()]
    wall = rows[0].index("wall_time")
    return [row[:wall] + row[wall + 1:] for row in rows]


def final_weights(run: Path) -> dict:
    """Every robot's final weights and optimiser state, as plain values (equal values compare equal).

    Compared loaded rather than as bytes: a run resumed from a checkpoint taken before its first PPO
    update (imitation only) writes the same optimiser values in another storage layout.
    """
    import torch

    def plain(value):
        if torch.is_tensor(value):
            return (str(value.dtype), tuple(value.shape), value.cpu().numpy().tobytes())
        if isinstance(value, dict):
            return {k: plain(v) for k, v in value.items()}
        if isinstance(value, (list, tuple)):
            return [plain(v) for v in value]
        return value

    latest = sorted((run / "checkpoints").glob("episode_*"))[-1]
    out = {}
    for robot in sorted(latest.glob("robot_*.zip")):
        with zipfile.ZipFile(robot) as archive:
            out[robot.name] = {n: plain(torch.load(io.BytesIO(archive.read(n)), weights_only=False))
                               for n in archive.namelist() if n.endswith(".pth")}
    return out


def main(argv: list[str] | None = None) -> int:
    import numpy as np

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--run", choices=("tiles", "curriculum"), default="tiles")
    parser.add_argument("--kills", type=int, default=20)
    parser.add_argument("--arenas", type=int, default=64, help="tiles: arenas in the batch")
    parser.add_argument("--rounds", type=int, default=60, help="tiles: rounds of --arenas episodes (default 60)")
    parser.add_argument("--episodes", type=int, default=80, help="curriculum: episodes (default 80)")
    parser.add_argument("--seed", type=int, default=0, help="the kill moments' generator")
    parser.add_argument("--out", help="default results/fault_kills.json, results/fault_kills_curriculum.json")
    args = parser.parse_args(argv)
    out = args.out or str(HERE / "results" / ("fault_kills.json" if args.run == "tiles" else
                                              "fault_kills_curriculum.json"))
    rng = np.random.default_rng(args.seed)
    with tempfile.TemporaryDirectory() as folder:
        folder = Path(folder)
        config = (_config(args.arenas, args.arenas * args.rounds, folder) if args.run == "tiles"
                  else _curriculum_config(args.episodes, folder))
        started = time.perf_counter()
        straight = _train(config, folder / "straight", resume=False)
        first = None  # when its first checkpoint appeared: the start-up (imports, compiled kernels) before it
        while straight.poll() is None:
            if first is None and any((folder / "straight" / "checkpoints").glob("episode_*")):
                first = time.perf_counter() - started
            time.sleep(0.05)
        if straight.returncode != 0:
            raise SystemExit(f"the uninterrupted run failed: {straight.stderr.read()}")
        length = time.perf_counter() - started
        first = length if first is None else first
        run, kills, resumed = folder / "killed", [], False
        while len(kills) < args.kills:
            child = _train(config, run, resume=resumed)
            moment = float(rng.uniform(first, first + (length - first) / 10))  # past the start-up, short lives
            try:
                child.wait(timeout=moment)
                break  # it finished before the kill: the remaining kills have nothing to stop
            except subprocess.TimeoutExpired:
                child.kill()
                child.wait()
                checkpoints = sorted((run / "checkpoints").glob("episode_*")) if (run / "checkpoints").is_dir() else []
                kills.append({"after_s": round(moment, 2), "newest_checkpoint": checkpoints[-1].name if checkpoints
                              else None})
                resumed = (run / "config.yaml").is_file()
        final = _train(config, run, resume=(run / "config.yaml").is_file())
        if final.wait() != 0:
            raise SystemExit(f"the last resume failed: {final.stderr.read()}")
        same_metrics = comparable_rows(run / "metrics.csv") == comparable_rows(folder / "straight" / "metrics.csv")
        same_weights = final_weights(run) == final_weights(folder / "straight")
        same_curriculum = (args.run == "tiles" or (run / "curriculum.csv").read_text()
                           == (folder / "straight" / "curriculum.csv").read_text())
        levels = sorted({row[0] for row in _columns(run / "metrics.csv", "curriculum_level")}) \
            if args.run == "curriculum" else None
        imitation = sum(row[0] == "1" for row in _columns(run / "metrics.csv", "imitation")) \
            if args.run == "curriculum" else None
    size = ({"arenas": args.arenas, "rounds": args.rounds} if args.run == "tiles" else
            {"episodes": args.episodes, "levels_played": levels, "imitation_episodes": imitation})
    result = {"run": args.run, "kills": kills, **size, "uninterrupted_s": round(length, 1),
              "first_checkpoint_s": round(first, 1), "metrics_identical": same_metrics,
              "weights_identical": same_weights, "curriculum_identical": same_curriculum if args.run != "tiles"
              else None, "cpu_s": round(_children_cpu(), 1)}
    Path(out).write_text(json.dumps(result, indent=2) + "\n")
    print(f"{len(kills)} SIGKILLs of the {args.run} run, then resumed each time: metrics identical {same_metrics}, "
          f"final weights identical {same_weights}, curriculum record identical {same_curriculum}; wrote {out}")
    return 0 if same_metrics and same_weights and same_curriculum else 1


def _columns(path: Path, *names: str) -> list[list[str]]:
    rows = [line.split(",") for line in path.read_text().splitlines()]
    at = [rows[0].index(name) for name in names]
    return [[row[i] for i in at] for row in rows[1:]]


def _children_cpu() -> float:
    import resource

    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


if __name__ == "__main__":
    sys.exit(main())
