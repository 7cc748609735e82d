"""Where a trained team leaves the dirt: the floor's edge ring against its inner tiles.

Why runs 5 and 8 stop finishing their floors (experiments/reports/runs5_8_until_clean.md): the script
plays each run's trained team (sampled actions, as the evaluations do) on unseen seeds and counts,
for the tiles one tile from a wall (the edge ring) and the rest, how many free tiles some robot
entered and how many dirty tiles are left.

    python experiments/edge_coverage.py experiments/results/full/run5_1robot_until_clean/seed_5 \
        experiments/results/full/run1_1robot_1000x300/seed_1 --steps 5000 --episodes 3

Prints one markdown row per run (means over the episodes) and writes them as JSON with ``--json F``.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from run_all import EVAL_SEED  # noqa: E402  (the suite's unseen evaluation seeds, 5000, 5001, ...)


def edge_ring(shape: tuple[int, int]) -> np.ndarray:
    """True on the tiles of the outermost row and column of a ``shape`` grid."""
    ring = np.zeros(shape, dtype=bool)
    ring[[0, -1], :] = True
    ring[:, [0, -1]] = True
    return ring


def coverage(run_dir: str, episodes: int, steps: int, seed: int = EVAL_SEED) -> dict:
    """The edge ring's and the inner tiles' share entered and dirty tiles left, per episode and as means."""
    from swarm_clean.analysis import evaluate
    from swarm_clean.runs.folder import RunDir

    checkpoint = RunDir(run_dir).latest_checkpoint()
    spec = f"ppo:{run_dir}"
    settings, team = evaluate.load_fitted_team(spec, evaluate.resolve_settings(spec, max_steps=steps))
    per_episode = []
    for k in range(episodes):
        env = settings.make_env(seed=seed + k)
        evaluate.run_episode(env, team, seed=seed + k)
        maps = env.task.maps
        ring = edge_ring(maps.shape)
        entered = maps.visits.sum(axis=0) > 0
        stats = env.task.stats()
        row = {"steps": int(stats["steps"]), "dirt_left": int(stats["dirty_remaining"])}
        for name, where in (("edge", ring & maps.free), ("inner", ~ring & maps.free)):
            row[f"{name}_entered"] = float(entered[where].mean())
            row[f"{name}_dirt_initial"] = int(maps.initial_dirt[where].sum())
            row[f"{name}_dirt_left"] = int(maps.dirt[where].sum())
        per_episode.append(row)
        env.close()
    means = {key: float(np.mean([row[key] for row in per_episode])) for key in per_episode[0]}
    return {"run": run_dir, "checkpoint": checkpoint.name if checkpoint else None, "episodes": episodes, "max_steps": steps, "seeds": [seed + k for k in range(episodes)],
            "mean": means, "per_episode": per_episode}


def markdown(results: list[dict]) -> str:
    lines = ["| run | checkpoint | steps played (mean) | edge ring: tiles entered | edge ring: dirty left / at start | "
             "inner: tiles entered | inner: dirty left / at start |", "|---|---|---|---|---|---|---|"]
    for result in results:
        m = result["mean"]
        lines.append(f"| {result['run']} | {result['checkpoint']} | {m['steps']:.0f} | {m['edge_entered']:.0%} | "
                     f"{m['edge_dirt_left']:.1f} / {m['edge_dirt_initial']:.0f} | {m['inner_entered']:.0%} | "
                     f"{m['inner_dirt_left']:.1f} / {m['inner_dirt_initial']:.0f} |")
    return "\n".join(lines)


def played_runs_main(argv: list[str] | None, description: str, measure, table, default_steps: int) -> int:
    """The command line of a script that plays trained runs on unseen seeds (this one, policy_shape):
    RUN... [--steps N] [--episodes K] [--json F]; ``measure(run, episodes, steps)`` gives one run's
    result, ``table(results)`` their markdown. Bad folders and flags stop with one line."""
    parser = argparse.ArgumentParser(description=description)
    parser.add_argument("runs", nargs="+", help="trained run folders (each with a checkpoint)")
    parser.add_argument("--steps", type=int, default=default_steps,
                        help=f"steps per episode at most (default {default_steps})")
    parser.add_argument("--episodes", type=int, default=3, help="unseen seeds 5000, 5001, ... (default 3)")
    parser.add_argument("--json", type=Path, help="also write the figures here")
    args = parser.parse_args(argv)
    if args.steps < 1 or args.episodes < 1:
        parser.error("--steps and --episodes must be at least 1")
    for run in args.runs:
        if not (Path(run) / "config.yaml").is_file():
            parser.error(f"{run}: not a run folder (no config.yaml); give a folder that swarm-clean train wrote")
    try:
        results = [measure(run, args.episodes, args.steps) for run in args.runs]
    except ValueError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    print(table(results))
    if args.json:
        args.json.write_text(json.dumps(results, indent=2) + "\n")
    return 0


def main(argv: list[str] | None = None) -> int:
    return played_runs_main(argv, __doc__.splitlines()[0], coverage, markdown, default_steps=5000)


if __name__ == "__main__":
    sys.exit(main())
