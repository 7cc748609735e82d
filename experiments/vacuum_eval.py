"""Robot vacuums on held-out rooms: trained PPO runs against the +return planners, same rooms, same settings.

Every policy runs one episode on each of ``--rooms`` generated rooms per level
(``rooms.generate(level, ROOM_SEED + k)``, one base per robot; the curriculum trains on seeds
0..7 and checks unlocks on 1000.., so 5000.. are rooms no run has seen), with the env settings of
``--config`` (battery, LiDAR, patch, rewards), ``--max-steps`` steps at most, env seed k.
Per episode: success (every robot returned with >= 80 % of the dirt clean, the curriculum's
rule), returned (every robot), robots returned (their share: for teams), depleted (any robot),
clean (share of the dirt), battery left
(mean over robots), collisions (team), coverage (share of the floor visited), steps and the
episode's CPU seconds. ``--ppo DIR`` may repeat (seeds of one config): their rows pool as
"ppo" (greedy: each step the policy's most likely action, as the curriculum's checks) and, with
``--sampled``, "ppo-sampled" (actions drawn from the policy), so their std is over seeds and rooms.

    python experiments/vacuum_eval.py --config experiments/vacuum_curriculum_small.yaml \\
        --ppo RUN_A --ppo RUN_B --levels 0 1 2 --rooms 10 --out experiments/results/vacuum/eval
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import json
import sys
import time
from pathlib import Path

import numpy as np
import torch

from swarm_clean.analysis.evaluate import load_fitted_team, run_episode
from swarm_clean.learn.config import TrainConfig
from swarm_clean.learn.curriculum import succeeded
from swarm_clean.maps import rooms

ROOM_SEED = 5000
PLANNERS = ("grassfire+return", "boustrophedon+return")
COLUMNS = ("policy", "run", "level", "room_seed", "robots", "success", "returned", "robots_returned", "depleted",
           "clean", "battery_left", "collisions", "coverage", "steps", "cpu_s")
FIGURES = ("success", "returned", "robots_returned", "depleted", "clean", "battery_left", "collisions", "coverage",
           "steps")


def episode_row(spec: str, settings, level: int, room_seed: int, env_seed: int, min_clean: float,
                deterministic: bool = False) -> dict:
    """One episode of ``spec`` on room (level, room_seed) under ``settings``; its figures."""
    settings = settings.replace(arena=rooms.generate(level, room_seed, bases=settings.n_robots,
                                                     tile_size=settings.arena.tile_size))
    start = time.process_time()
    settings, team = load_fitted_team(spec, settings, deterministic=deterministic)
    result = run_episode(settings.make_env(seed=env_seed), team, seed=env_seed)
    stats = result.stats
    battery = stats["battery"]
    return {"level": level, "room_seed": room_seed, "robots": settings.n_robots,
            "success": int(succeeded(stats, min_clean)), "returned": int(all(battery["returned"])),
            "robots_returned": round(float(np.mean(battery["returned"])), 4),
            "depleted": int(any(battery["depleted"])), "clean": round(float(result.cleaned_fraction[-1]), 4),
            "battery_left": round(float(np.mean(battery["level"])), 4),
            "collisions": int(sum(stats["collisions_per_robot"])), "coverage": round(float(result.coverage[-1]), 4),
            "steps": result.steps, "cpu_s": round(time.process_time() - start, 2)}


def read_row(row: dict) -> dict:
    """An episodes.csv row with its numbers parsed; a figure left empty (a file from before it existed) is left out."""
    return {k: v if k in ("policy", "run") else float(v) if "." in v else int(v) for k, v in row.items()
            if v != "" or k in ("policy", "run")}


def summarise(rows: list[dict]) -> dict:
    """{policy: {level: {figure: [mean, std], "episodes": n}}} over the rows."""
    out: dict = {}
    for policy in dict.fromkeys(r["policy"] for r in rows):
        out[policy] = {}
        for level in sorted({r["level"] for r in rows if r["policy"] == policy}):
            chosen = [r for r in rows if r["policy"] == policy and r["level"] == level]
            entry = {f: [round(float(np.mean([r[f] for r in chosen])), 4),
                         round(float(np.std([r[f] for r in chosen])), 4)]
                     for f in FIGURES if all(f in r for r in chosen)}
            entry["episodes"] = len(chosen)
            entry["cpu_s"] = round(float(sum(r["cpu_s"] for r in chosen)), 1)
            out[policy][str(level)] = entry
    return out


def table(summary: dict) -> str:
    """A markdown table of the summary (mean ± std)."""
    lines = ["| policy | level | success | returned | robots returned | depleted | clean | battery left | collisions "
             "| coverage | steps | episodes |", "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for policy, levels in summary.items():
        for level, e in levels.items():
            cells = ["–" if f not in e else f"{e[f][0]:.0%} ± {e[f][1]:.0%}"
                     if f in ("success", "returned", "robots_returned", "depleted", "clean", "coverage")
                     else f"{e[f][0]:.2f} ± {e[f][1]:.2f}" if f == "battery_left" else f"{e[f][0]:.1f} ± {e[f][1]:.1f}"
                     for f in FIGURES]
            lines.append(f"| {policy} | {level} | " + " | ".join(cells) + f" | {e['episodes']} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", required=True, help="training config whose env settings every policy runs on")
    parser.add_argument("--ppo", action="append", default=[], metavar="DIR", help="a trained run folder (repeatable)")
    parser.add_argument("--planners", nargs="*", default=list(PLANNERS), help="planner baselines to run")
    parser.add_argument("--levels", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--rooms", type=int, default=10, help="held-out rooms per level")
    parser.add_argument("--room-seed", type=int, default=ROOM_SEED, help="first held-out room seed")
    parser.add_argument("--robots", type=int, default=None, help="team size (default: the config's)")
    parser.add_argument("--max-steps", type=int, default=None, help="steps per episode (default: the config's)")
    parser.add_argument("--no-lidar", action="store_true", help="planners without the LiDAR")
    parser.add_argument("--sampled", action="store_true", help="also run the PPO runs sampling their actions")
    parser.add_argument("--include", action="append", default=[], metavar="CSV",
                        help="an earlier episodes.csv whose rows join this one's (repeatable)")
    parser.add_argument("--out", required=True, help="folder for episodes.csv and summary.json")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)  # as training does: one process, one core; extra threads only spin on a shared machine
    config = TrainConfig.from_yaml(args.config)
    settings = config.env_settings()
    settings = settings.replace(n_robots=args.robots or settings.n_robots,
                                max_steps=args.max_steps or settings.max_steps)
    min_clean = config.curriculum.min_clean if config.curriculum is not None else 0.8
    planner_settings = dataclasses.replace(settings, lidar=None) if args.no_lidar else settings  # replace() keeps None out
    runs = [(spec, "", planner_settings, False) for spec in args.planners]
    runs += [("ppo", directory, settings, True) for directory in args.ppo]
    runs += [("ppo-sampled", directory, settings, False) for directory in args.ppo if args.sampled]
    rows = [read_row(row) for path in args.include for row in csv.DictReader(open(path, newline=""))]
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    file = (out / "episodes.csv").open("w", newline="")
    writer = csv.DictWriter(file, fieldnames=COLUMNS)
    writer.writeheader()
    writer.writerows(rows)
    for policy, directory, policy_settings, greedy in runs:
        spec = f"ppo:{directory}" if directory else policy
        for level in args.levels:
            for k in range(args.rooms):
                row = episode_row(spec, policy_settings, level, args.room_seed + k, k, min_clean, greedy)
                rows.append({"policy": policy, "run": Path(directory).name if directory else "", **row})
                writer.writerow(rows[-1])
                file.flush()
                print(f"{policy} {Path(directory).name} level {level} room {args.room_seed + k}: "
                      f"success {row['success']} clean {row['clean']:.2f} steps {row['steps']}", flush=True)
    file.close()
    summary = summarise(rows)
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    print(table(summary))
    return 0


if __name__ == "__main__":
    sys.exit(main())
