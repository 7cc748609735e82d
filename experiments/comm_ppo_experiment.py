"""Independent PPO learners without communication, with the rt-ALOHA radio and with marks on the floor.

The PPO half of the indirect-communication comparison (issue 12). Each condition is an existing
training config; every run trains at a reduced scale, then its team is evaluated on unseen seeds:

- ``none``: experiments/run6_2robots_1000x600.yaml (2 robots, 10 x 10 reference floor);
- ``rt-ALOHA p=0.3``: experiments/comm_ppo_2robots_rt_aloha.yaml (private-map exchange, range 2);
- ``marks visited``: experiments/marks_ppo_2robots_visited.yaml (decay 0.01, the 5 x 5 marks patch);
- ``marks visited, critic 2x256``: experiments/marks_ppo_2robots_visited_critic256.yaml.

``--six`` adds the 6-robot 20 x 20 twins (run7, comm_ppo_6robots_rt_aloha,
marks_ppo_6robots_visited and marks_ppo_6robots_visited_critic256). Scale: ``--episode-scale`` of each config's episodes (epsilon decays as in
``TrainConfig.scaled``: the scaled run explores as the full run does over the same share of its
episodes) at ``--steps`` env steps per episode. Seeds: each config's seed, +1, ...

Writes ``--out`` (default experiments/results/indirect_ppo): per run ``<condition>/seed_<S>/``
with config.yaml, metrics.csv, summary.json (with ``cpu_s``, the run's process CPU time) and
evaluation.json (the team, grassfire and random on the same ``--eval-episodes`` unseen seeds
5000, 5001, ..., with the run's radio / marks; the baselines are computed once per condition,
``<condition>/baselines.json``); checkpoints, plots and tensorboard files are
removed once the team is evaluated. Then ``results.json``, ``results.md`` (the table, and every
condition against ``none``: whether the difference is beyond the seed-to-seed spread, and Welch's p,
by ``swarm_clean.analysis.spread``) and
``learning_curves.png`` (team tiles cleaned per episode, mean ± std over seeds). A run whose
evaluation.json exists is not run again, so the script resumes.

    python experiments/comm_ppo_experiment.py [--seeds 3] [--episode-scale 0.1] [--steps 500] [--six]
    python experiments/comm_ppo_experiment.py --report-only
    python experiments/comm_ppo_experiment.py --full   # the same tables from run_all.py --comm's runs

``--full`` trains nothing: it reads the runs of ``run_all.py --comm`` (experiments/results/comm_full,
budgets where the curves flatten, each evaluated by ``run_all.py --report DIR --evaluate`` on 10
unseen seeds at the run's episode length) and run 7's three seeds in the full suite (the 6-robot
``none``), and writes the tables and comparisons (comparison.md, comparison.json) and the figure
(learning_curves.png) into experiments/results/comm_full. Its second stage, the 2-robot runs of
``run_all.py --comm-long`` continued to 600 episodes (experiments/results/comm_full_600, evaluated
the same way), gets its own tables and figure there, with run 6's three seeds as ``none``. A run
evaluated before it went on is left out until it is evaluated again.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import shutil
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import run_all  # noqa: E402  (--full reads its folders and its evaluation's settings)

from swarm_clean.analysis import spread  # noqa: E402

RESULTS = HERE / "results" / "indirect_ppo"
EVAL_SEED = 5000  # never a training episode's seed (those are hashed from the run seed)
CONDITIONS_2 = {
    "none": "run6_2robots_1000x600.yaml",
    "rt-ALOHA p=0.3": "comm_ppo_2robots_rt_aloha.yaml",
    "marks visited": "marks_ppo_2robots_visited.yaml",
    "marks visited, critic 2x256": "marks_ppo_2robots_visited_critic256.yaml",
}
CONDITIONS_6 = {
    "none": "run7_6robots_20x20.yaml",
    "rt-ALOHA p=0.3": "comm_ppo_6robots_rt_aloha.yaml",
    "marks visited": "marks_ppo_6robots_visited.yaml",
    "marks visited, critic 2x256": "marks_ppo_6robots_visited_critic256.yaml",
}
BASELINES = ("grassfire", "random")
FULL_RESULTS = run_all.COMM_OUT
FULL_SUITE = run_all.FULL_OUT
FULL_EVAL_EPISODES = run_all.EVAL_EPISODES
FULL_LONG_RESULTS = run_all.COMM_LONG_OUT
# Each stage: its folder (run_all --comm, --comm-long) and the full suite's runs that are its none condition.
FULL_STAGES = ((FULL_RESULTS, ("run7_6robots_20x20",)), (FULL_LONG_RESULTS, ("run6_2robots_1000x600",)))
FULL_CONDITIONS = {  # run_all --comm's configs (and runs 6 and 7) by name: (robots, condition)
    "comm_full_2robots_none": (2, "none"),
    "run6_2robots_1000x600": (2, "none"),
    "comm_full_2robots_rt_aloha": (2, "rt-ALOHA p=0.3"),
    "comm_full_2robots_marks_visited": (2, "marks visited"),
    "comm_full_2robots_marks_visited_critic256": (2, "marks visited, critic 2x256"),
    "run7_6robots_20x20": (6, "none"),
    "comm_ppo_6robots_rt_aloha": (6, "rt-ALOHA p=0.3"),
    "marks_ppo_6robots_visited": (6, "marks visited"),
    "marks_ppo_6robots_visited_critic256": (6, "marks visited, critic 2x256"),
}


def slug(text: str) -> str:
    """A folder name for a condition label."""
    return "".join(c if c.isalnum() else "_" for c in text).strip("_").replace("__", "_")


def condition_config(robots: int, label: str, episode_scale: float, steps: int):
    """The TrainConfig of one condition at the reduced scale."""
    from swarm_clean.learn.config import TrainConfig

    table = CONDITIONS_2 if robots == 2 else CONDITIONS_6
    config = TrainConfig.from_yaml(HERE / table[label])
    scaled = config.scaled(episode_scale)
    return dataclasses.replace(scaled, steps=steps, description=f"{config.description}; reduced: "
                               f"{scaled.episodes} episodes x {steps} steps")


def run_one(config, folder: Path, eval_episodes: int) -> dict:
    """Trains ``config`` into ``folder``, evaluates the team and the baselines; returns the evaluation."""
    from swarm_clean.analysis.evaluate import evaluate
    from swarm_clean.learn.train import train

    start = time.process_time()
    summary = train(config, folder, overwrite=True, progress=False)
    summary["cpu_s"] = round(time.process_time() - start, 1)
    (folder / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    start = time.process_time()
    settings = config.env_settings()
    result = {"ppo": team_metrics(evaluate(f"ppo:{folder}", episodes=eval_episodes, seed=EVAL_SEED,
                                           settings=settings))}
    result.update(baselines(folder.parent, dataclasses.replace(settings, action_mode=None, observation=None),
                            eval_episodes))
    result["eval_cpu_s"] = round(time.process_time() - start, 1)
    result["eval_seeds"] = list(range(EVAL_SEED, EVAL_SEED + eval_episodes))
    for name in ("checkpoints", "tensorboard", "plots"):
        shutil.rmtree(folder / name, ignore_errors=True)
    (folder / ".lock").unlink(missing_ok=True)
    (folder / "evaluation.json").write_text(json.dumps(result, indent=2) + "\n")
    return result


def team_metrics(evaluation) -> dict:
    """Per metric, the team's value in each evaluation episode."""
    per_episode = [e.team_metrics() for e in evaluation.episodes]
    return {name: [float(m[name]) for m in per_episode] for name in ("tiles_cleaned", "steps_to_90", "steps_to_100")}


def baselines(group: Path, settings, eval_episodes: int) -> dict:
    """Grassfire's and random's team metrics on the evaluation seeds of a condition; the same for
    every training seed of it, so computed once and kept in the condition's baselines.json."""
    from swarm_clean.analysis.evaluate import evaluate

    cached = group / "baselines.json"
    if cached.is_file():
        stored = json.loads(cached.read_text())
        if len(stored["grassfire"]["tiles_cleaned"]) == eval_episodes:
            return stored
    result = {spec: team_metrics(evaluate(spec, episodes=eval_episodes, seed=EVAL_SEED, settings=settings))
              for spec in BASELINES}
    cached.write_text(json.dumps(result, indent=2) + "\n")
    return result


BASELINE_METRICS = ("tiles_cleaned", "steps_to_90")


def collect(out: Path) -> list[dict]:
    """One entry per evaluated run below ``out``: its condition, seed, curve, summary, evaluation and
    the baselines' ``spread.summary`` over their evaluation episodes."""
    import yaml

    from swarm_clean.learn.config import TrainConfig
    from swarm_clean.runs.folder import RunDir

    entries = []
    for evaluation_path in sorted(out.glob("*robots/*/seed_*/evaluation.json")):
        folder = evaluation_path.parent
        run = RunDir(folder)
        rows = run.read_metrics()
        episodes = sorted({r["episode"] for r in rows})
        curve = [sum(r["tiles_cleaned"] for r in rows if r["episode"] == e) for e in episodes]
        meta = yaml.safe_load((folder.parent / "condition.yaml").read_text())
        evaluation = json.loads(evaluation_path.read_text())
        entries.append({"robots": meta["robots"], "condition": meta["condition"], "seed": TrainConfig.from_run(run).seed,
                        "curve": curve, "summary": json.loads((folder / "summary.json").read_text()),
                        "evaluation": evaluation,
                        "baselines": {who: {m: spread.summary(evaluation[who][m]) for m in BASELINE_METRICS}
                                      for who in BASELINES}})
    return entries


def collect_full(out: Path = FULL_RESULTS, suite: Path | None = None,
                 suite_runs: tuple[str, ...] = FULL_STAGES[0][1]) -> list[dict]:
    """``collect``'s entries from run_all's folders: the runs below ``out`` and those of ``suite_runs``
    in ``suite`` (default FULL_SUITE), those evaluated on their final checkpoint only.

    run_all keeps each policy's mean and std over its evaluation episodes, so a trained team's
    values are its mean (one per training seed) and a baseline's ``spread.summary`` is rebuilt from its
    mean, std (ddof 0 there, 1 here) and episode count.
    The CPU time is the training loop's (``time_s.total``).
    """
    from swarm_clean.learn.config import TrainConfig
    from swarm_clean.runs.folder import RunDir

    suite = FULL_SUITE if suite is None else suite
    entries = []
    found = sorted(out.glob("*/seed_*/evaluation.json"))
    for name in suite_runs:
        found += sorted((suite / name).glob("seed_*/evaluation.json"))
    for evaluation_path in found:
        run = RunDir(evaluation_path.parent)
        stored = run_all._cached_evaluation(run.path)
        if stored is None:  # evaluated before the run went on
            continue
        config = TrainConfig.from_run(run)
        if config.name not in FULL_CONDITIONS:
            continue
        robots, condition = FULL_CONDITIONS[config.name]
        rows = run.read_metrics()
        episodes = sorted({r["episode"] for r in rows})
        evaluation = {"ppo": {m: [stored["ppo"][m]["mean"]] for m in BASELINE_METRICS}, "eval_cpu_s": 0.0}
        n = FULL_EVAL_EPISODES
        baselines = {who: {m: spread.from_population(stored[who][m]["mean"], stored[who][m]["std"], n)
                           for m in BASELINE_METRICS} for who in BASELINES}
        summary = json.loads((run.path / "summary.json").read_text())
        summary["cpu_s"] = summary["time_s"]["total"]
        entries.append({"robots": robots, "condition": condition, "seed": config.seed,
                        "curve": [sum(r["tiles_cleaned"] for r in rows if r["episode"] == e) for e in episodes],
                        "summary": summary, "evaluation": evaluation, "baselines": baselines})
    return entries


def aggregate(entries: list[dict]) -> list[dict]:
    """Per (robots, condition): mean ± std over training seeds of each seed's mean over its evaluation
    episodes; for the baselines (which do not train), mean ± std over the evaluation episodes."""
    rows = []
    for key in dict.fromkeys((e["robots"], e["condition"]) for e in entries):
        runs = [e for e in entries if (e["robots"], e["condition"]) == key]
        row = {"robots": key[0], "condition": key[1], "seeds": [e["seed"] for e in runs],
               "cpu_s": round(sum(e["summary"]["cpu_s"] + e["evaluation"]["eval_cpu_s"] for e in runs), 1),
               "episodes": runs[0]["summary"]["episodes"],
               "steps": runs[0]["summary"]["env_steps"] // max(1, runs[0]["summary"]["episodes"])}
        tail = [float(np.mean(e["curve"][-max(1, len(e["curve"]) // 10):])) for e in runs]
        row["train_tiles_last10"] = spread.summary(tail)
        for metric in BASELINE_METRICS:
            row[f"ppo_{metric}"] = spread.summary([float(np.mean(e["evaluation"]["ppo"][metric])) for e in runs])
            for who in BASELINES:  # the same episodes for every training seed: their spread is over episodes
                row[f"{who}_{metric}"] = runs[0]["baselines"][who][metric]
        rows.append(row)
    order = list(CONDITIONS_2) + list(CONDITIONS_6)
    return sorted(rows, key=lambda r: (r["robots"], order.index(r["condition"])))


def comparisons(rows: list[dict]) -> list[dict]:
    """Every condition against ``none`` at the same team size, per metric, and the 2 x 256 critic
    against the 2 x 128 one: ``spread.difference``'s figures (beyond the seed-to-seed spread or not)."""
    pairs = []
    metrics = ("ppo_tiles_cleaned", "ppo_steps_to_90", "train_tiles_last10")
    for row in rows:
        base = next((r for r in rows if r["robots"] == row["robots"] and r["condition"] == "none"), None)
        if base is None or row is base:
            continue
        pairs += [{"robots": row["robots"], "condition": row["condition"], "metric": metric,
                   **spread.difference(row[metric], base[metric])} for metric in metrics]
    for row in rows:  # did the team learn more than a random walk? (random: spread over its episodes)
        if "random_tiles_cleaned" in row:
            pairs.append({"robots": row["robots"], "condition": f"{row['condition']}: PPO vs random",
                          "metric": "ppo_tiles_cleaned",
                          **spread.difference(row["ppo_tiles_cleaned"], row["random_tiles_cleaned"])})
    critic = {r["robots"]: r for r in rows if r["condition"] == "marks visited, critic 2x256"}
    for robots, row in critic.items():
        base = next((r for r in rows if r["robots"] == robots and r["condition"] == "marks visited"), None)
        if base is not None:
            pairs += [{"robots": robots, "condition": "critic 2x256 vs 2x128 (marks visited)", "metric": metric,
                       **spread.difference(row[metric], base[metric])} for metric in metrics]
    return pairs


METRIC_NAMES = {"ppo_tiles_cleaned": "PPO tiles cleaned (eval)", "ppo_steps_to_90": "PPO steps to 90 % (eval)",
                "train_tiles_last10": "team tiles, last 10 % of training"}


def markdown(rows: list[dict], pairs: list[dict], eval_episodes: int,
             cpu: str = "process time of training and evaluation") -> str:
    """The results table and the comparisons, in markdown."""
    def cell(entry: dict, digits: int = 1) -> str:
        return f"{entry['mean']:.{digits}f} ± {entry['std']:.{digits}f}"

    lines = [f"Mean ± std over training seeds; each seed's value is its team's mean over {eval_episodes} unseen "
             f"evaluation seeds ({EVAL_SEED}..{EVAL_SEED + eval_episodes - 1}), sampled actions. Steps to 90 %: an "
             "episode that never gets there counts as its length. Grassfire and random run on the same seeds "
             "with the same radio / marks (mean ± std over those episodes: they do not train). Steps: mean "
             "episode length in training (an episode ends early when the floor is clean). "
             f"CPU: {cpu}, all seeds.", "",
             "| robots | condition | seeds | episodes × steps | team tiles, last 10 % of training | PPO tiles "
             "(eval) | PPO steps to 90 % | grassfire tiles | grassfire steps to 90 % | random tiles | CPU min |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['robots']} | {r['condition']} | {len(r['seeds'])} | {r['episodes']} × {r['steps']} | "
                     f"{cell(r['train_tiles_last10'])} | {cell(r['ppo_tiles_cleaned'])} | "
                     f"{cell(r['ppo_steps_to_90'], 0)} | {cell(r['grassfire_tiles_cleaned'])} | "
                     f"{cell(r['grassfire_steps_to_90'], 0)} | {cell(r['random_tiles_cleaned'])} | "
                     f"{r['cpu_s'] / 60:.1f} |")
    lines += ["", "| robots | condition vs none (or as named) | metric | Δ | 2 × s.e. | beyond the spread | Welch p |",
              "|---|---|---|---|---|---|---|"]
    for p in pairs:
        lines.append(f"| {p['robots']} | {p['condition']} | {METRIC_NAMES[p['metric']]} | {p['delta']:+.1f} | "
                     f"{p['two_se']:.1f} | {spread.VERDICT[p['beyond_spread']]} | {spread.format_p(p['welch_p'])} |")
    return "\n".join(lines) + "\n"


def plot_curves(entries: list[dict], path: Path, window: int = 5) -> None:
    """Team tiles cleaned per training episode (moving mean over ``window``), mean ± std over seeds."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    sizes = sorted({e["robots"] for e in entries})
    figure, axes = plt.subplots(1, len(sizes), figsize=(6.5 * len(sizes), 4.2), squeeze=False)
    for ax, robots in zip(axes[0], sizes):
        for condition in dict.fromkeys(e["condition"] for e in entries if e["robots"] == robots):
            curves = [e["curve"] for e in entries if (e["robots"], e["condition"]) == (robots, condition)]
            length = min(len(c) for c in curves)
            width = min(window, length)
            smooth = np.array([np.convolve(c[:length], np.ones(width) / width, mode="valid") for c in curves])
            x = np.arange(width, length + 1)
            mean, std = smooth.mean(axis=0), smooth.std(axis=0, ddof=1) if len(curves) > 1 else 0 * smooth[0]
            ax.plot(x, mean, label=f"{condition} ({len(curves)} seeds)")
            ax.fill_between(x, mean - std, mean + std, alpha=0.2)
        random = [e["baselines"]["random"]["tiles_cleaned"]["mean"] for e in entries if e["robots"] == robots]
        ax.axhline(float(np.mean(random)), color="grey", linestyle="--", label="random walk (evaluation seeds)")
        ax.set_xlabel("training episode")
        ax.set_ylabel(f"team tiles cleaned (moving mean of {window})")
        ax.set_title(f"independent PPO, {robots} robots")
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3)
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)


def report(out: Path, eval_episodes: int, full: bool = False, suite_runs: tuple[str, ...] = FULL_STAGES[0][1]) -> str:
    """Rebuilds results.json, results.md and learning_curves.png from the run folders (``full``: run_all's,
    see ``collect_full``, with ``suite_runs`` from the full suite); returns the markdown."""
    entries = collect_full(out, suite_runs=suite_runs) if full else collect(out)
    if not entries:
        raise SystemExit(f"no evaluated run below {out}: train and evaluate first (see this script's docstring)")
    out.mkdir(parents=True, exist_ok=True)
    rows = aggregate(entries)
    pairs = comparisons(rows)
    text = markdown(rows, pairs, eval_episodes,
                    *(["process time of the training loop (evaluation not counted)"] if full else []))
    # run_all.py writes its own results.md / results.json into the sweep's folder
    stem = "comparison" if full else "results"
    (out / f"{stem}.md").write_text(text)
    (out / f"{stem}.json").write_text(json.dumps({"rows": rows, "comparisons": pairs}, indent=2) + "\n")
    plot_curves(entries, out / "learning_curves.png")
    return text


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=3, help="training seeds per condition")
    parser.add_argument("--episode-scale", type=float, default=0.1, help="share of each config's episodes")
    parser.add_argument("--steps", type=int, default=500, help="env steps per episode, training and evaluation")
    parser.add_argument("--eval-episodes", type=int, default=5, help="unseen evaluation seeds per trained team")
    parser.add_argument("--six", action="store_true", help="also the 6-robot 20 x 20 conditions")
    parser.add_argument("--only", default=None, help="run only conditions whose label contains this text")
    parser.add_argument("--out", type=Path, default=RESULTS)
    parser.add_argument("--report-only", action="store_true", help="only rebuild the tables and the figure")
    parser.add_argument("--full", action="store_true",
                        help="tables and figure from run_all.py --comm's runs (and run 7's), nothing trained")
    args = parser.parse_args()
    if args.full:
        if args.only or args.report_only:
            parser.error("--full trains nothing and reads every condition; leave out --only and --report-only")
        stages = FULL_STAGES if args.out == RESULTS else ((args.out, FULL_STAGES[0][1]),)
        built = [(out, suite_runs) for out, suite_runs in stages if any(out.glob("*/seed_*/evaluation.json"))]
        if not built:
            parser.error(f"no evaluated run below {stages[0][0]}: run experiments/run_all.py --comm, then "
                         f"run_all.py --report {stages[0][0]} --evaluate")
        for out, suite_runs in built:  # one table per stage (250 episodes; 600 for 2 robots)
            print(f"## {out.relative_to(HERE.parent) if out.is_relative_to(HERE.parent) else out}\n")
            print(report(out, FULL_EVAL_EPISODES, full=True, suite_runs=suite_runs))
        return
    for name in ("seeds", "steps", "eval_episodes"):
        if getattr(args, name) < 1:
            parser.error(f"--{name.replace('_', '-')} must be at least 1, got {getattr(args, name)}")
    if not 0 < args.episode_scale <= 1:
        parser.error(f"--episode-scale must be in (0, 1], got {args.episode_scale}")
    if not args.report_only:
        import yaml

        for robots, table in ((2, CONDITIONS_2), (6, CONDITIONS_6)):
            if robots == 6 and not args.six:
                continue
            for label in table:
                if args.only and args.only not in label:
                    continue
                base = condition_config(robots, label, args.episode_scale, args.steps)
                group = args.out / f"{robots}robots" / slug(label)
                group.mkdir(parents=True, exist_ok=True)
                (group / "condition.yaml").write_text(yaml.safe_dump({"robots": robots, "condition": label}))
                for k in range(args.seeds):
                    config = dataclasses.replace(base, seed=base.seed + k)
                    folder = group / f"seed_{config.seed}"
                    if (folder / "evaluation.json").is_file():
                        continue
                    result = run_one(config, folder, args.eval_episodes)
                    summary = json.loads((folder / "summary.json").read_text())
                    print(f"{robots} robots, {label}, seed {config.seed}: train {summary['cpu_s']:.0f} s CPU, "
                          f"eval tiles {np.mean(result['ppo']['tiles_cleaned']):.1f}, "
                          f"grassfire {np.mean(result['grassfire']['tiles_cleaned']):.1f}", flush=True)
    print(report(args.out, args.eval_episodes))


if __name__ == "__main__":
    main()
