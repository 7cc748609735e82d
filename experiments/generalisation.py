"""Zero-shot generalisation of learned cleaners: trained on 10 x 10 with 2 robots, tested on bigger floors and teams.

    python experiments/generalisation.py --scale 0.02 --seeds 1 --jobs 2       # a quick look (minutes)
    python experiments/generalisation.py --policies relational mlp --seeds 3   # a subset at full size
    python experiments/generalisation.py --jobs 8 --seeds 3                    # the whole study

Trained: every ``ppo.policy`` (mlp, cnn, relational) with and without imitation of grassfire
(the first 10 % of episodes, then 10 % of the rest), with independent and shared networks,
on reference run 6's floor and schedule (10 x 10, 2 robots, 1000 steps x 600 episodes, episodic
updates), ``--seeds`` seeds each. Each run goes to OUT/<condition>/seed_<S>/, a normal run folder.

Evaluated zero-shot (robot i of a team drives with the run's robot i mod 2), with grassfire and
boustrophedon as the yardstick, ``--episodes`` seeded episodes per test, on:
  in_distribution  the reference 10 x 10 with 2 robots, 1000 steps
  large_20x20      the reference's large floor (run 7), 6 robots, 2000 steps
  large_30x30      30 x 30 with 10 robots and 60 random obstacles, 3000 steps
  walls_15x15      15 x 15 with 25 random obstacles (standing in for interior walls), 3 robots, 1500 steps
Per test and condition: tiles cleaned (share of the dirt), steps to 90 %, collisions, mean ± std
over the seeds (each seed's value is the mean of its episodes). ``--scale`` shrinks training
episodes and steps and the tests' steps alike. Written to OUT: results.json, results.md (the
table) and training_curves.png (team tiles cleaned per training episode, mean over seeds).
"""

from __future__ import annotations

import argparse
import concurrent.futures
import dataclasses
import json
import multiprocessing
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
POLICIES = ("mlp", "cnn", "relational")
TESTS = {  # name: (rows, cols, robots, obstacles, steps)
    "in_distribution": (10, 10, 2, "reference", 1000),
    "large_20x20": (20, 20, 6, "reference", 2000),
    "large_30x30": (30, 30, 10, 60, 3000),
    "walls_15x15": (15, 15, 3, 25, 1500),
}
BASELINES = ("grassfire", "boustrophedon")


@dataclasses.dataclass(frozen=True)
class Condition:
    """One trained learner: its network type, whether it imitates first, and how the robots share."""

    policy: str
    imitation: bool
    sharing: str

    @property
    def name(self) -> str:
        return f"{self.policy}-{'imitation' if self.imitation else 'rl'}-{self.sharing}"


def conditions(policies: list[str]) -> list[Condition]:
    """Every (policy, imitation, sharing) combination for ``policies``."""
    return [Condition(p, i, s) for p in policies for i in (False, True) for s in ("independent", "shared")]


def train_config(condition: Condition, scale: float, seed: int):
    """Reference run 6 (scaled) with the condition's network, imitation and sharing."""
    from swarm_clean.config import ImitationConfig, PPOConfig, TrainConfig

    base = TrainConfig.from_yaml(HERE / "run6_2robots_1000x600.yaml")
    if scale != 1.0:
        base = base.scaled(scale)
    imitation = None
    if condition.imitation:
        imitation = ImitationConfig(expert="grassfire", episodes=max(1, round(0.1 * base.episodes)), mix=0.1)
    return dataclasses.replace(base, name=f"generalisation_{condition.name}", seed=seed, sharing=condition.sharing,
                               imitation=imitation, ppo=PPOConfig(policy=condition.policy))


def test_settings(test: str, scale: float):
    """The EnvSettings of one zero-shot test (its steps scaled, at least 20)."""
    from swarm_clean.arena import ArenaSpec
    from swarm_clean.config import EnvSettings

    rows, cols, robots, obstacles, steps = TESTS[test]
    arena = ArenaSpec(rows=rows, cols=cols, dirt="reference", obstacles=obstacles, seed=7)
    return EnvSettings(arena=arena, n_robots=robots, max_steps=max(20, round(steps * scale)))


def team_spec(run_dir: str, robots: int, trained_robots: int) -> str:
    """Robot i drives with the run's robot i mod ``trained_robots``."""
    return ",".join(f"{i}=ppo:{run_dir}@{i % trained_robots}" for i in range(robots))


def evaluate_test(spec: str, test: str, scale: float, episodes: int) -> dict:
    """Means over ``episodes`` seeded episodes of one test: share of the dirt cleaned, steps to 90 %, collisions."""
    import numpy as np

    from swarm_clean.evaluate import evaluate

    settings = test_settings(test, scale)
    evaluation = evaluate(spec, episodes=episodes, seed=10_000, settings=settings)
    metrics = [e.team_metrics() for e in evaluation.episodes]
    return {"cleaned_share": float(np.mean([e.cleaned_fraction[-1] for e in evaluation.episodes])),
            "steps_to_90": float(np.mean([m["steps_to_90"] for m in metrics])),
            "collisions": float(np.mean([m["collisions"] for m in metrics])),
            "max_steps": settings.max_steps}


def run_condition(condition: Condition, out: str, scale: float, seed: int, episodes: int) -> dict:
    """Trains one (condition, seed) into ``out`` (continuing a folder that has checkpoints), then tests it zero-shot."""
    import torch

    from swarm_clean import ippo
    from swarm_clean.runs import RunDir

    config = train_config(condition, scale, seed)
    run = RunDir(out)
    latest = run.latest_checkpoint()
    if latest is None or RunDir.checkpoint_episodes(latest) < config.episodes:
        ippo.train(config, out, resume=latest is not None, progress=False)
    rows = run.read_metrics()
    curve = [sum(r["tiles_cleaned"] for r in rows if r["episode"] == e) for e in range(1, config.episodes + 1)]
    torch.manual_seed(seed)  # the tests' sampled actions
    tests = {test: evaluate_test(team_spec(out, TESTS[test][2], config.robots), test, scale, episodes)
             for test in TESTS}
    return {"condition": condition.name, "seed": seed, "curve": curve, "tests": tests}


def run_baseline(name: str, scale: float, episodes: int) -> dict:
    """A planner's results on every test."""
    return {"condition": name, "seed": None, "curve": None,
            "tests": {test: evaluate_test(name, test, scale, episodes) for test in TESTS}}


def summary_rows(results: list[dict]) -> list[dict]:
    """Per condition and test: mean and std over seeds of each metric."""
    import numpy as np

    rows = []
    for name in dict.fromkeys(r["condition"] for r in results):
        runs = [r for r in results if r["condition"] == name]
        for test in TESTS:
            row = {"condition": name, "test": test, "seeds": len(runs)}
            for metric in ("cleaned_share", "steps_to_90", "collisions"):
                values = np.array([r["tests"][test][metric] for r in runs])
                row[metric] = {"mean": float(values.mean()), "std": float(values.std())}
            rows.append(row)
    return rows


def markdown(rows: list[dict]) -> str:
    """The results table: one line per condition, a column group per test."""
    header = "| condition | seeds | " + " | ".join(f"{t}: cleaned / steps to 90 % / collisions" for t in TESTS) + " |"
    lines = [header, "|---|---|" + "---|" * len(TESTS)]
    for name in dict.fromkeys(r["condition"] for r in rows):
        cells = []
        for test in TESTS:
            row = next(r for r in rows if r["condition"] == name and r["test"] == test)
            cells.append(" / ".join(f"{row[m]['mean']:.{d}f} ± {row[m]['std']:.{d}f}" for m, d in
                                    (("cleaned_share", 2), ("steps_to_90", 0), ("collisions", 0))))
        seeds = next(r["seeds"] for r in rows if r["condition"] == name)
        lines.append(f"| {name} | {seeds} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def plot_curves(results: list[dict], path: Path) -> None:
    """Team tiles cleaned per training episode, mean over seeds, one line per condition."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    figure, axis = plt.subplots(figsize=(9, 5))
    for name in dict.fromkeys(r["condition"] for r in results if r["curve"] is not None):
        curves = np.array([r["curve"] for r in results if r["condition"] == name])
        mean = curves.mean(axis=0)
        window = max(1, len(mean) // 20)
        axis.plot(np.arange(1, len(mean) + 1), np.convolve(mean, np.ones(window) / window, mode="same"), label=name)
    axis.set_xlabel("training episode")
    axis.set_ylabel("team tiles cleaned (mean over seeds, smoothed)")
    axis.grid(alpha=0.3)
    axis.legend(fontsize="x-small", ncol=2)
    figure.tight_layout()
    figure.savefig(path, dpi=120)
    plt.close(figure)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--policies", nargs="+", default=list(POLICIES), choices=POLICIES)
    parser.add_argument("--seeds", type=int, default=3, help="training seeds per condition (default 3)")
    parser.add_argument("--episodes", type=int, default=5, help="evaluation episodes per test (default 5)")
    parser.add_argument("--scale", type=float, default=1.0, help="shrink training episodes/steps and test steps by F")
    parser.add_argument("--jobs", type=int, default=1, help="training runs at once (processes)")
    parser.add_argument("--out", default=str(HERE / "results" / "generalisation"))
    args = parser.parse_args(argv)
    if args.seeds < 1 or args.episodes < 1 or args.jobs < 1 or not args.scale > 0:
        parser.error("--seeds, --episodes and --jobs must be >= 1 and --scale > 0")
    out = Path(args.out) if args.scale == 1.0 else Path(f"{args.out}-scale{args.scale:g}")
    out.mkdir(parents=True, exist_ok=True)
    jobs = [(c, str(out / c.name / f"seed_{seed}"), args.scale, seed, args.episodes)
            for c in conditions(args.policies) for seed in range(args.seeds)]
    print(f"{len(jobs)} training run(s) and {len(BASELINES)} baselines into {out}, {args.jobs} process(es)",
          file=sys.stderr)
    start = time.process_time()
    results, failed = [run_baseline(name, args.scale, args.episodes) for name in BASELINES], 0
    context = multiprocessing.get_context("spawn")
    with concurrent.futures.ProcessPoolExecutor(max_workers=args.jobs, mp_context=context) as pool:
        futures = {pool.submit(run_condition, *job): job for job in jobs}
        for future in concurrent.futures.as_completed(futures):
            try:
                results.append(future.result())
            except Exception as error:  # report and go on: one bad run should not lose the others
                failed += 1
                print(f"FAILED {futures[future][1]}: {type(error).__name__}: {error}", file=sys.stderr)
                continue
            print(f"done {futures[future][1]}", file=sys.stderr)
    order = list(BASELINES) + [c.name for c in conditions(args.policies)]
    results.sort(key=lambda r: (order.index(r["condition"]), r["seed"] or 0))
    rows = summary_rows(results)
    (out / "results.json").write_text(json.dumps({"settings": vars(args), "rows": rows, "runs": results},
                                                 indent=2) + "\n")
    table = markdown(rows)
    (out / "results.md").write_text(table + "\n")
    plot_curves(results, out / "training_curves.png")
    print(table)
    print(f"{len(jobs) - failed} run(s) done, {failed} failed; this process's CPU time "
          f"{time.process_time() - start:.0f} s (the training processes' is not counted)", file=sys.stderr)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
