"""Zero-shot generalisation of learned cleaners: trained on 10 x 10 with 2 robots, tested on bigger floors and teams.

    python experiments/generalisation.py --train-episodes 6 --train-steps 10 --test-scale 0.01 --seeds 1
    python experiments/generalisation.py --imitation yes --sharing independent --seeds 3 \
        --train-episodes 30 --train-steps 300 --test-scale 0.3 --episodes 2     # the core question, reduced
    python experiments/generalisation.py --jobs 8 --seeds 3 --out DIR           # the whole study, full size

Trained: each ``ppo.policy`` of ``--policies`` (mlp, cnn, relational), with (``--imitation yes``:
grassfire drives the first 10 % of episodes, then 10 % of the rest) and/or without imitation,
``--sharing`` independent and/or shared, on reference run 6's floor (10 x 10, 2 robots, episodic
updates; full size 1000 steps x 600 episodes, ``--train-steps`` / ``--train-episodes`` shrink it,
epsilon's decay rescaled so it explores over the same share of the run), ``--seeds`` seeds each.
Each run goes to OUT/<condition>/seed_<S>/ (config.yaml, metrics.csv, summary.json, zero_shot.json).

Evaluated zero-shot (robot i of a team drives with the run's robot i mod 2), with grassfire and
boustrophedon as the yardstick and uniformly random actions as the floor
(OUT/baselines/<name>/zero_shot.json), ``--episodes`` seeded episodes per test, on (steps times
``--test-scale``, at least 20):
  in_distribution  the reference 10 x 10 with 2 robots, 1000 steps
  large_20x20      the reference's large floor (run 7), 6 robots, 2000 steps
  large_30x30      30 x 30 with 10 robots and 60 random obstacles, 3000 steps
  walls_15x15      15 x 15, four rooms joined by doorways (experiments/maps/walls_15x15.txt), 3 robots, 1500 steps
Per test and condition: tiles cleaned (share of the dirt), steps to 90 %, collisions, mean ± std
over the seeds (each seed's value is the mean of its episodes).

Resumable: a run folder with zero_shot.json is finished and skipped (its results are read back),
one with only checkpoints continues training; a finished run's checkpoints, tensorboard files and
plots are deleted (only the small files stay). Runs go seed by seed (seed 0 of every condition
first). Every finished run under OUT enters results.json, results.md (the table, and which
differences are beyond the spread, by swarm_clean.analysis.spread) and training_curves.png (team tiles cleaned per training episode,
mean over seeds, a panel per network; the expert agreement of the imitation episodes), so a later
call with more ``--seeds`` or other conditions adds to the table; a folder made on another plan
(episodes, steps, test scale, evaluation episodes) is refused: use another --out.
"""

from __future__ import annotations

import argparse
import concurrent.futures
import dataclasses
import json
import multiprocessing
import shutil
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
POLICIES = ("mlp", "cnn", "relational")
SHARING = ("independent", "shared")
WALLS_MAP = HERE / "maps" / "walls_15x15.txt"
TESTS = {  # name: (rows, cols, robots, obstacles or a map file, steps)
    "in_distribution": (10, 10, 2, "reference", 1000),
    "large_20x20": (20, 20, 6, "reference", 2000),
    "large_30x30": (30, 30, 10, 60, 3000),
    "walls_15x15": (15, 15, 3, WALLS_MAP, 1500),
}
BASELINES = ("grassfire", "boustrophedon", "random")  # planners, and a uniform random walk as the floor
METRICS = (("cleaned_share", 2), ("steps_to_90", 0), ("collisions", 0))  # (name, decimals shown)
FINISHED = "zero_shot.json"
FULL = {"train_episodes": 600, "train_steps": 1000, "test_scale": 1.0}


@dataclasses.dataclass(frozen=True)
class Condition:
    """One trained learner: its network type, whether it imitates first, and how the robots share."""

    policy: str
    imitation: bool
    sharing: str

    @property
    def name(self) -> str:
        return f"{self.policy}-{'imitation' if self.imitation else 'rl'}-{self.sharing}"


def conditions(policies, imitation=(False, True), sharing=SHARING) -> list[Condition]:
    """Every (policy, imitation, sharing) combination asked for, in the table's order."""
    return [Condition(p, i, s) for p in policies for i in imitation for s in sharing]


def train_config(condition: Condition, plan: dict, seed: int):
    """Reference run 6 at the plan's episodes and steps, with the condition's network, imitation and sharing."""
    from swarm_clean.learn.config import ImitationConfig, PPOConfig, TrainConfig

    base = TrainConfig.from_yaml(HERE / "run6_2robots_1000x600.yaml")
    episodes = plan["train_episodes"]
    if episodes != base.episodes:
        base = base.scaled(episodes / base.episodes)  # rescales epsilon's decay to the shorter run
    base = dataclasses.replace(base, episodes=episodes, steps=plan["train_steps"], checkpoint_every=episodes)
    imitation = None
    if condition.imitation:
        imitation = ImitationConfig(expert="grassfire", episodes=max(1, round(0.1 * episodes)), mix=0.1)
    return dataclasses.replace(base, name=f"generalisation_{condition.name}", seed=seed, sharing=condition.sharing,
                               imitation=imitation, ppo=PPOConfig(policy=condition.policy))


def test_settings(test: str, test_scale: float):
    """The EnvSettings of one zero-shot test (its steps scaled, at least 20)."""
    from swarm_clean.maps.arena import ArenaSpec
    from swarm_clean.task.settings import EnvSettings

    rows, cols, robots, obstacles, steps = TESTS[test]
    if isinstance(obstacles, Path):
        arena = ArenaSpec.from_map(obstacles.read_text(), tile_size=0.2)
    else:
        arena = ArenaSpec(rows=rows, cols=cols, dirt="reference", obstacles=obstacles, seed=7)
    return EnvSettings(arena=arena, n_robots=robots, max_steps=max(20, round(steps * test_scale)))


def team_spec(run_dir: str, robots: int, trained_robots: int) -> str:
    """Robot i drives with the run's robot i mod ``trained_robots``."""
    return ",".join(f"{i}=ppo:{run_dir}@{i % trained_robots}" for i in range(robots))


def evaluate_test(spec: str, test: str, test_scale: float, episodes: int) -> dict:
    """Means over ``episodes`` seeded episodes of one test: share of the dirt cleaned, steps to 90 %, collisions."""
    import numpy as np

    from swarm_clean.analysis.evaluate import evaluate

    settings = test_settings(test, test_scale)
    evaluation = evaluate(spec, episodes=episodes, seed=10_000, settings=settings)
    metrics = [e.team_metrics() for e in evaluation.episodes]
    per_episode = {"cleaned_share": [float(e.cleaned_fraction[-1]) for e in evaluation.episodes],
                   "steps_to_90": [m["steps_to_90"] for m in metrics],
                   "collisions": [m["collisions"] for m in metrics]}
    return {**{metric: float(np.mean(values)) for metric, values in per_episode.items()},
            "per_episode": per_episode, "max_steps": settings.max_steps}


def read_finished(folder: Path, plan: dict) -> dict | None:
    """A finished run's results, None when ``folder`` is not finished; ValueError if it ran on another plan."""
    path = folder / FINISHED
    if not path.is_file():
        return None
    result = json.loads(path.read_text())
    if result["plan"] != plan:
        raise ValueError(f"{folder} was run with {result['plan']}, not {plan}; give another --out for another scale")
    return result


def finish(folder: Path, result: dict) -> dict:
    """Writes zero_shot.json, the run's finished mark, and deletes its checkpoints, tensorboard files and plots."""
    for heavy in ("checkpoints", "tensorboard", "plots"):
        shutil.rmtree(folder / heavy, ignore_errors=True)
    (folder / ".lock").unlink(missing_ok=True)  # the training run's lock, released by now
    (folder / FINISHED).write_text(json.dumps(result, indent=2) + "\n")
    return result


def run_condition(condition: Condition, out: str, plan: dict, seed: int) -> dict:
    """Trains one (condition, seed) into ``out`` (continuing a folder that has checkpoints), then tests it zero-shot."""
    import torch

    from swarm_clean.learn.train import train
    from swarm_clean.runs.folder import RunDir

    folder = Path(out)
    done = read_finished(folder, plan)
    if done is not None:
        return done
    config = train_config(condition, plan, seed)
    run = RunDir(out)
    start = time.process_time()
    latest = run.latest_checkpoint()
    if latest is None or RunDir.checkpoint_episodes(latest) < config.episodes:
        train(config, out, resume=latest is not None, progress=False)
    trained = time.process_time()
    rows = run.read_metrics()
    curve = [sum(r["tiles_cleaned"] for r in rows if r["episode"] == e) for e in range(1, config.episodes + 1)]
    torch.manual_seed(seed)  # the tests' sampled actions
    tests = {test: evaluate_test(team_spec(out, TESTS[test][2], config.robots), test, plan["test_scale"],
                                 plan["episodes"]) for test in TESTS}
    return finish(folder, {"condition": condition.name, "seed": seed, "plan": plan, "curve": curve, "tests": tests,
                           "cpu_s": {"train": trained - start, "evaluate": time.process_time() - trained}})


def run_baseline(name: str, out: str, plan: dict) -> dict:
    """A planner's results on every test (read back when ``out`` has them)."""
    folder = Path(out)
    done = read_finished(folder, plan)
    if done is not None:
        return done
    folder.mkdir(parents=True, exist_ok=True)
    start = time.process_time()
    tests = {test: evaluate_test(name, test, plan["test_scale"], plan["episodes"]) for test in TESTS}
    return finish(folder, {"condition": name, "seed": None, "plan": plan, "curve": None, "tests": tests,
                           "cpu_s": {"train": 0.0, "evaluate": time.process_time() - start}})


def collect(out: Path, plan: dict) -> list[dict]:
    """Every finished baseline and run under ``out``: baselines first, then conditions in the table's order.

    A run's result gains ``imitation`` (per training episode: whether the expert drove it) and
    ``agreement`` (its robots' mean expert agreement in that episode, None in the others) from its metrics.csv.
    """
    order = list(BASELINES) + [c.name for c in conditions(POLICIES, (False, True), SHARING)]
    results = []
    for path in sorted(out.glob(f"*/*/{FINISHED}")):
        result = read_finished(path.parent, plan)
        if result is None or result["condition"] not in order:
            continue
        if result["curve"] is not None and (path.parent / "metrics.csv").is_file():
            result.update(imitation_log(path.parent / "metrics.csv", len(result["curve"])))
        results.append(result)
    return sorted(results, key=lambda r: (order.index(r["condition"]), r["seed"] or 0))


def imitation_log(metrics: Path, episodes: int) -> dict:
    """Per training episode: whether it was an imitation episode, and the robots' mean expert agreement in it."""
    import csv

    with open(metrics, newline="") as file:
        rows = list(csv.DictReader(file))
    imitation, agreement = [False] * episodes, [None] * episodes
    for e in range(1, episodes + 1):
        mine = [r for r in rows if int(r["episode"]) == e]
        if mine and all(r["imitation"] == "1" for r in mine):
            imitation[e - 1] = True
            agreement[e - 1] = sum(float(r["expert_agreement"]) for r in mine) / len(mine)
    return {"imitation": imitation, "agreement": agreement}


def summary_rows(results: list[dict]) -> list[dict]:
    """Per condition and test: ``spread.summary`` over seeds of each metric (a planner's: over its episodes)."""
    from swarm_clean.analysis import spread

    rows = []
    for name in dict.fromkeys(r["condition"] for r in results):
        runs = [r for r in results if r["condition"] == name]
        for test in TESTS:
            row = {"condition": name, "test": test, "seeds": len(runs)}
            for metric, _ in METRICS:
                values = [r["tests"][test][metric] for r in runs]
                if runs[0]["seed"] is None:  # a planner: the spread over its episodes' start poses
                    values = runs[0]["tests"][test]["per_episode"][metric]
                row[metric] = spread.summary(values)
            rows.append(row)
    return rows


def separations(rows: list[dict], metric: str = "cleaned_share") -> dict[str, list[tuple[str, str]]]:
    """Per test, the (better, worse) condition pairs whose difference in ``metric`` is beyond the
    spread (``swarm_clean.analysis.spread``).

    A learner trained on fewer than 2 seeds has no spread and enters no pair; a baseline (seeds
    None in the runs, 1 here) is a yardstick on the same start poses and enters them all.
    """
    from swarm_clean.analysis import spread

    pairs = {}
    for test in TESTS:
        in_test = sorted((r for r in rows if r["test"] == test and (r["seeds"] >= 2 or r["condition"] in BASELINES)),
                         key=lambda r: -r[metric]["mean"])
        pairs[test] = [(a["condition"], b["condition"]) for i, a in enumerate(in_test) for b in in_test[i + 1:]
                       if spread.difference(a[metric], b[metric], yardstick=True)["beyond_spread"]]
    return pairs


def markdown(rows: list[dict], plan: dict, cpu: dict) -> str:
    """The results table (one line per condition, a column group per test), the plan and the separations."""
    lines = [f"Scale: {plan_text(plan)}. CPU time: {cpu['train'] / 60:.1f} min training, "
             f"{cpu['evaluate'] / 60:.1f} min evaluation (process time of the runs, all of them).", "",
             "Each cell: tiles cleaned (share of the dirt) / steps to 90 % (max_steps if never) / collisions, "
             "mean ± std over seeds (planners and random, which have no seeds: ± std over their evaluation "
             "episodes; every condition is tested on the same seeded start poses).", ""]
    header = "| condition | seeds | " + " | ".join(
        f"{t} ({TESTS[t][2]} robots, {max(20, round(TESTS[t][4] * plan['test_scale']))} steps)" for t in TESTS) + " |"
    lines += [header, "|---|---|" + "---|" * len(TESTS)]
    for name in dict.fromkeys(r["condition"] for r in rows):
        cells = []
        for test in TESTS:
            row = next(r for r in rows if r["condition"] == name and r["test"] == test)
            cells.append(" / ".join(f"{row[m]['mean']:.{d}f} ± {row[m]['std']:.{d}f}" for m, d in METRICS))
        seeds = next(r["seeds"] for r in rows if r["condition"] == name)
        lines.append(f"| {name} | {seeds} | " + " | ".join(cells) + " |")
    lines += ["", "Differences in tiles cleaned beyond the spread (Welch's test over the seeds, p < 0.05, "
              "swarm_clean.analysis.spread; a baseline is a yardstick; learners with fewer than 2 seeds left out):", ""]
    for test, pairs in separations(rows).items():
        learners = [f"{a} > {b}" for a, b in pairs if a not in BASELINES and b not in BASELINES]
        above_random = [a for a, b in pairs if b == "random" and a not in BASELINES]
        below_random = [b for a, b in pairs if a == "random" and b not in BASELINES]
        below_planners = [b for a, b in pairs if a == "grassfire" and ("boustrophedon", b) in pairs
                          and b not in BASELINES]
        lines.append(f"- {test}: between learners: {'; '.join(learners) or 'none'}. Above random: "
                     f"{', '.join(above_random) or 'none'}; below random: {', '.join(below_random) or 'none'}. "
                     f"Below both planners: {', '.join(below_planners) or 'none'}.")
    return "\n".join(lines)


def plan_text(plan: dict) -> str:
    """The plan in words, with its share of the full study's size."""
    return (f"training {plan['train_episodes']} episodes x {plan['train_steps']} steps "
            f"({plan['train_episodes'] * plan['train_steps'] / (FULL['train_episodes'] * FULL['train_steps']):.3g} "
            f"of the full 600 x 1000), tests at {plan['test_scale']:g} of their full steps, "
            f"{plan['episodes']} evaluation episode(s) per test")


def moving_mean(values, window: int):
    """Mean of the non-NaN values in each window of ``window`` episodes (NaN where a window has none)."""
    import numpy as np

    values = np.asarray(values, dtype=float)
    out = np.full(len(values) - window + 1, np.nan)
    for i in range(len(out)):
        chunk = values[i:i + window]
        if np.isfinite(chunk).any():
            out[i] = np.nanmean(chunk)
    return out


def plot_curves(results: list[dict], path: Path, plan: dict) -> None:
    """One panel per network: team tiles cleaned in the learners' own episodes (the expert's left out), mean
    over seeds, band ± std, a line per (imitation, sharing); last panel: the actors' expert agreement in the
    imitation episodes."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    learners = [r for r in results if r["curve"] is not None]
    names = list(dict.fromkeys(r["condition"] for r in learners))
    policies = [p for p in POLICIES if any(name.startswith(f"{p}-") for name in names)] or list(POLICIES[:1])
    variants = [c.name.split("-", 1)[1] for c in conditions(POLICIES[:1])]  # rl-independent, ..., in table order
    colours = dict(zip(variants, plt.rcParams["axes.prop_cycle"].by_key()["color"]))
    policy_colours = dict(zip(POLICIES, plt.rcParams["axes.prop_cycle"].by_key()["color"][len(variants):]))
    panels = len(policies) + 1
    columns = 2 if panels > 2 else panels
    rows = -(-panels // columns)
    figure, axes = plt.subplots(rows, columns, figsize=(6.5 * columns, 4.5 * rows), squeeze=False)
    axes = list(axes.flat)
    for spare in axes[panels:]:
        spare.set_visible(False)
    tile_axes, agree = dict(zip(policies, axes)), axes[len(policies)]
    for axis in tile_axes.values():
        axis.sharey(tile_axes[policies[0]])
    window = max(1, plan["train_episodes"] // 8)
    for name in names:
        policy, variant = name.split("-", 1)
        runs = [r for r in learners if r["condition"] == name]
        curves = np.array([[np.nan if expert else tiles_ for tiles_, expert in
                            zip(r["curve"], r.get("imitation", [False] * len(r["curve"])))] for r in runs])
        smooth = np.array([moving_mean(c, window) for c in curves])
        shown = np.isfinite(smooth).any(axis=0)  # windows of expert episodes only are left out
        x = (np.arange(smooth.shape[1]) + (window + 1) / 2)[shown]
        mean, std = np.nanmean(smooth[:, shown], axis=0), np.nanstd(smooth[:, shown], axis=0)
        tiles = tile_axes[policy]
        tiles.plot(x, mean, color=colours[variant], label=f"{variant} ({len(runs)} seeds)")
        tiles.fill_between(x, mean - std, mean + std, color=colours[variant], alpha=0.15)
        agreement = np.array([[np.nan if a is None else a for a in r.get("agreement", [])] for r in runs])
        if agreement.size and np.isfinite(agreement).any():
            episodes = np.flatnonzero(np.isfinite(agreement).any(axis=0)) + 1
            agree.plot(episodes, np.nanmean(agreement[:, episodes - 1], axis=0),
                       "x" if variant.endswith("shared") else "o", color=policy_colours[policy], ms=4, label=name)
    for policy, tiles in tile_axes.items():
        tiles.set_xlabel("training episode")
        tiles.set_ylabel("team tiles cleaned (of 32), learner's episodes only")
        tiles.set_title(f"{policy}: moving mean over {window} episodes, band ± std over seeds", fontsize="small")
    agree.set_xlabel("training episode (imitation episodes)")
    agree.set_ylabel("actor's agreement with grassfire (mean over robots and seeds)")
    agree.set_ylim(0, 1)
    agree.set_title("measured on each expert episode before training on it\n(mean over the seeds that had one)",
                    fontsize="small")
    for axis in axes[:panels]:
        axis.grid(alpha=0.3)
        if axis.get_legend_handles_labels()[0]:
            axis.legend(fontsize="x-small")
    figure.suptitle(f"Training on 10 x 10 with 2 robots, {plan['train_steps']} steps per episode")
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)


def run_jobs(jobs: list[tuple], processes: int):
    """Yields (job, its result or the Exception it raised): in this process, one after the other, when
    ``processes`` is 1, else in a pool of that many."""
    if processes == 1:
        for job in jobs:
            try:
                yield job, run_condition(*job)
            except Exception as error:
                yield job, error
        return
    context = multiprocessing.get_context("spawn")
    with concurrent.futures.ProcessPoolExecutor(max_workers=processes, mp_context=context) as pool:
        futures = {pool.submit(run_condition, *job): job for job in jobs}
        for future in concurrent.futures.as_completed(futures):
            try:
                yield futures[future], future.result()
            except Exception as error:
                yield futures[future], error


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--policies", nargs="+", default=list(POLICIES), choices=POLICIES)
    parser.add_argument("--imitation", nargs="+", default=["no", "yes"], choices=["no", "yes"],
                        help="train without and/or with the grassfire warm start (default both)")
    parser.add_argument("--sharing", nargs="+", default=list(SHARING), choices=SHARING)
    parser.add_argument("--seeds", type=int, default=3, help="training seeds per condition, 0..N-1 (default 3)")
    parser.add_argument("--train-episodes", type=int, default=FULL["train_episodes"])
    parser.add_argument("--train-steps", type=int, default=FULL["train_steps"])
    parser.add_argument("--test-scale", type=float, default=FULL["test_scale"],
                        help="the tests' steps times F (default 1)")
    parser.add_argument("--episodes", type=int, default=5, help="evaluation episodes per test (default 5)")
    parser.add_argument("--jobs", type=int, default=1, help="training runs at once (processes)")
    parser.add_argument("--out", default=str(HERE / "results" / "generalisation"))
    parser.add_argument("--report-only", action="store_true",
                        help="train and test nothing: rewrite the results from the finished runs under --out")
    args = parser.parse_args(argv)
    if min(args.seeds, args.episodes, args.jobs, args.train_episodes, args.train_steps) < 1 or not args.test_scale > 0:
        parser.error("--seeds, --episodes, --jobs, --train-episodes and --train-steps must be >= 1, --test-scale > 0")
    plan = {"train_episodes": args.train_episodes, "train_steps": args.train_steps, "test_scale": args.test_scale,
            "episodes": args.episodes}
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    try:
        collect(out, plan)  # refuses a folder made on another plan before anything runs
    except ValueError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    wanted = conditions(args.policies, [a == "yes" for a in args.imitation], args.sharing)
    jobs = [] if args.report_only else [(c, str(out / c.name / f"seed_{seed}"), plan, seed)
                                        for seed in range(args.seeds) for c in wanted]
    print(f"{len(jobs)} training run(s) and {len(BASELINES)} baselines into {out} ({plan_text(plan)}), "
          f"{args.jobs} process(es)", file=sys.stderr)
    for name in BASELINES if not args.report_only else ():
        run_baseline(name, str(out / "baselines" / name), plan)
    failed = 0
    for job, outcome in run_jobs(jobs, args.jobs):
        if isinstance(outcome, Exception):  # report and go on: one bad run should not lose the others
            failed += 1
            print(f"FAILED {job[1]}: {type(outcome).__name__}: {outcome}", file=sys.stderr)
        else:
            print(f"done {job[1]} (CPU s: train {outcome['cpu_s']['train']:.0f}, "
                  f"evaluate {outcome['cpu_s']['evaluate']:.0f})", file=sys.stderr)
    results = collect(out, plan)
    rows = summary_rows(results)
    cpu = {key: sum(r["cpu_s"][key] for r in results) for key in ("train", "evaluate")}
    (out / "results.json").write_text(json.dumps({"plan": plan, "plan_text": plan_text(plan), "cpu_s": cpu,
                                                  "rows": rows, "separations": separations(rows),
                                                  "runs": results}, indent=2) + "\n")
    table = markdown(rows, plan, cpu)
    (out / "results.md").write_text(table + "\n")
    plot_curves(results, out / "training_curves.png", plan)
    print(table)
    print(f"{len(jobs) - failed} run(s) done, {failed} failed", file=sys.stderr)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
