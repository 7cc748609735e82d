"""Train a learner config on tiles for several seeds, then judge every seed's team in the physics.

    python experiments/learners/run.py experiments/learners/compass_shared_2robots_tuned.yaml --seeds 5 --jobs 2
    python experiments/learners/run.py CONFIG --seeds 2 --episodes 64 --zero-shot-episodes 1   # a smoke run
    python experiments/learners/run.py CONFIG --report

Seeds are the config's ``seed`` + 0, 1, ... (training only: ``TrainConfig.episode_seed`` hashes
them). Each run goes to ``experiments/results/learners/<name>/seed_<S>/`` (the run folder: config,
metrics, plots, summary, its final checkpoint) and is then evaluated in MuJoCo (the judge) on the
10 unseen seeds 5000..5009 of the committed evaluations, on its own floor and team:
``evaluation.json`` (per-episode values and seeds, the checkpoint's hash). With
``--zero-shot-episodes K`` > 0 it also drives, unchanged, on the three zero-shot floors of
``experiments/generalisation.py`` (20 x 20 with 6 robots, 30 x 30 with 10 robots, the 15 x 15 walls
map with 3; seeds 10000.., full episode lengths): ``zero_shot.json``. Grassfire and boustrophedon
are evaluated once on the same seeds and settings (``baselines.json``). ``report.md`` gives the
mean ± std over seeds beside the planners, the ratio to grassfire's steps to 90 % (the goal: at
most 1.25, and every floor clean) and ``swarm_clean.spread``'s verdict on the difference.
"""

from __future__ import annotations

import argparse
import concurrent.futures
import dataclasses
import json
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))  # experiments/: generalisation's zero-shot tests
RESULTS = HERE.parent / "results" / "learners"
EVAL_SEED, EVAL_EPISODES, ZERO_SHOT_SEED = 5000, 10, 10_000
PLANNERS = ("grassfire", "boustrophedon")
METRICS = ("tiles_cleaned", "steps_to_90", "steps_to_100", "reached_100", "collisions")


def _config(path: Path, seed: int, episodes: int | None):
    from swarm_clean.learn.config import TrainConfig

    config = TrainConfig.from_yaml(path)
    return dataclasses.replace(config, seed=seed, **({"episodes": episodes} if episodes else {}))


def _zero_shot_settings(test: str, config):
    """generalisation.py's test floor and team, with the learner's features (compass, ego_map, ...) on."""
    from generalisation import test_settings

    from swarm_clean.task.features.registry import FEATURES

    settings = test_settings(test, 1.0)
    trained = config.env_settings()
    return dataclasses.replace(settings, patch_radius=trained.patch_radius, perception=trained.perception,
                               reward=trained.reward, **{name: getattr(trained, name) for name in FEATURES})


def _team(run: Path, robots: int, trained_robots: int) -> str:
    return ",".join(f"{i}=ppo:{run}@{i % trained_robots}" for i in range(robots))


def _summary(evaluation) -> dict:
    summary = evaluation.summary()
    for record, episode in zip(summary["episodes"], evaluation.episodes):
        record["cleaned_share"] = float(episode.cleaned_fraction[-1])  # of the initial dirt
    return {"team": summary["team"], "episodes": summary["episodes"], "backend": summary["backend"],
            "version": summary["version"],
            **({"checkpoint": summary["checkpoint"]} if "checkpoint" in summary else {})}


def train_and_judge(path: str, folder: str, seed: int, episodes: int | None, zero_shot: int) -> dict:
    from swarm_clean.analysis.evaluate import evaluate
    from swarm_clean.learn.train import train
    from swarm_clean.runs.folder import RunDir

    folder = Path(folder)
    config = _config(Path(path), seed, episodes)
    summary = folder / "summary.json"
    if not summary.is_file() or json.loads(summary.read_text()).get("interrupted", False):  # go on with a stopped run
        train(config, str(folder), resume=RunDir(folder).holds_run(), progress=False)
    started = time.perf_counter()
    if not (folder / "evaluation.json").is_file():
        result = _summary(evaluate(f"ppo:{folder}", episodes=EVAL_EPISODES, seed=EVAL_SEED))
        (folder / "evaluation.json").write_text(json.dumps(result, indent=2) + "\n")
    if zero_shot and not (folder / "zero_shot.json").is_file():
        from generalisation import TESTS

        tests = {}
        for test in TESTS:
            settings = _zero_shot_settings(test, config)
            tests[test] = _summary(evaluate(_team(folder, settings.n_robots, config.robots), episodes=zero_shot,
                                            seed=ZERO_SHOT_SEED, settings=settings))
        (folder / "zero_shot.json").write_text(json.dumps(tests, indent=2) + "\n")
    return {"folder": str(folder), "judge_s": time.perf_counter() - started}


def baselines(config_path: Path, out: Path, zero_shot: int) -> dict:
    """The planners on the evaluation seeds (and the zero-shot floors), once per results folder."""
    from swarm_clean.analysis.evaluate import evaluate

    target = out / "baselines.json"
    stored = json.loads(target.read_text()) if target.is_file() else {}
    config = _config(config_path, 0, None)
    settings = dataclasses.replace(config.env_settings(), backend="physics", observation=None)  # each its own
    for planner in PLANNERS:
        if planner not in stored:
            stored[planner] = _summary(evaluate(planner, episodes=EVAL_EPISODES, seed=EVAL_SEED, settings=settings))
    if zero_shot:
        from generalisation import TESTS

        for test in TESTS:
            for planner in PLANNERS:
                key = f"{test}/{planner}"
                if key not in stored or len(stored[key]["episodes"]) < zero_shot:
                    stored[key] = _summary(evaluate(planner, episodes=zero_shot, seed=ZERO_SHOT_SEED,
                                                    settings=_zero_shot_settings(test, config)))
    out.mkdir(parents=True, exist_ok=True)
    target.write_text(json.dumps(stored, indent=2) + "\n")
    return stored


def _per_seed(entries: list[dict], metric: str) -> list[float]:
    return [float(np.mean([e["team"][metric] for e in entry["episodes"]])) for entry in entries]


def report(out: Path) -> str:
    from swarm_clean.analysis import spread

    runs = sorted(out.glob("seed_*/evaluation.json"), key=lambda p: int(p.parent.name.split("_")[1]))
    if not runs:
        return f"no evaluated run in {out}\n"
    planners = json.loads((out / "baselines.json").read_text())
    evaluations = [json.loads(p.read_text()) for p in runs]
    lines = [f"{len(runs)} seed(s) ({', '.join(p.parent.name for p in runs)}), each team judged in the physics on "
             f"seeds {EVAL_SEED}..{EVAL_SEED + EVAL_EPISODES - 1}; mean ± std over seeds of each seed's mean "
             "(planners: over the episodes).", "",
             "| team | " + " | ".join(METRICS) + " | steps to 90 % / grassfire's |", "|---" * (len(METRICS) + 2) + "|"]
    grass90 = float(np.mean([e["team"]["steps_to_90"] for e in planners["grassfire"]["episodes"]]))
    learner = {m: spread.summary(_per_seed(evaluations, m)) for m in METRICS}
    lines.append("| learner | " + " | ".join(f"{learner[m]['mean']:.2f} ± {learner[m]['std']:.2f}" for m in METRICS)
                 + f" | {learner['steps_to_90']['mean'] / grass90:.2f} |")
    for planner in PLANNERS:
        values = {m: [e["team"][m] for e in planners[planner]["episodes"]] for m in METRICS}
        lines.append(f"| {planner} | " + " | ".join(f"{np.mean(v):.2f} ± {np.std(v):.2f}" for v in values.values())
                     + f" | {np.mean(values['steps_to_90']) / grass90:.2f} |")
    ratio = learner["steps_to_90"]["mean"] / grass90
    all_clean = all(e["team"]["reached_100"] for entry in evaluations for e in entry["episodes"])
    lines += ["", f"Goal (steps to 90 % at most 1.25 x grassfire's, every floor clean): ratio {ratio:.2f}, "
              f"{'every' if all_clean else 'not every'} floor clean -> "
              f"{'reached' if ratio <= 1.25 and all_clean else 'not reached'}."]
    if learner["steps_to_90"]["n"] > 1:
        grass = spread.from_population(grass90, float(np.std([e["team"]["steps_to_90"] for e in
                                                              planners["grassfire"]["episodes"]])), EVAL_EPISODES)
        found = spread.difference(learner["steps_to_90"], grass)
        lines.append(f"Learner minus grassfire, steps to 90 %: {found['delta']:+.1f}; beyond the seed spread: "
                     f"{'yes' if found['beyond_spread'] else 'no'} (Welch p = {spread.format_p(found['welch_p'])}).")
    zero = [json.loads(p.read_text()) for p in sorted(out.glob("seed_*/zero_shot.json"))]
    if zero:
        lines += ["", "Zero-shot in the physics (the team unchanged; seeds 10000..; mean ± std over seeds; planners "
                  "over the episodes): steps to 90 % / share of the dirt cleaned / floors clean.", "",
                  "| floor | learner | grassfire | boustrophedon |", "|---|---|---|---|"]
        for test in zero[0]:
            entries = [z[test] for z in zero]
            s90, share = spread.summary(_per_seed(entries, "steps_to_90")), _share(entries)
            cells = [f"{s90['mean']:.0f} ± {s90['std']:.0f} / {np.mean(share):.0%} / {_clean(entries)}"]
            for planner in PLANNERS:
                entry = planners.get(f"{test}/{planner}")
                cells.append("n/a" if entry is None else
                             f"{np.mean([e['team']['steps_to_90'] for e in entry['episodes']]):.0f} / "
                             f"{np.mean(_share([entry])):.0%} / {_clean([entry])}")
            lines.append(f"| {test} ({len(zero)} seeds x {len(zero[0][test]['episodes'])} episodes) | "
                         + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def _clean(entries: list[dict]) -> str:
    """How many of the entries' episodes ended with the floor clean, as 'k of n'."""
    episodes = [e for entry in entries for e in entry["episodes"]]
    return f"{sum(int(e['team']['reached_100']) for e in episodes)} of {len(episodes)}"


def _share(entries: list[dict]) -> list[float]:
    """Per entry, the mean share of the initial dirt the team cleaned."""
    return [float(np.mean([e["cleaned_share"] for e in entry["episodes"]])) for entry in entries]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("config", type=Path)
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--episodes", type=int, help="training episodes (default: the config's)")
    parser.add_argument("--zero-shot-episodes", type=int, default=3, help="episodes per zero-shot floor (0: none)")
    parser.add_argument("--out", type=Path, help="default experiments/results/learners/<config name>")
    parser.add_argument("--report", action="store_true", help="only write the report of what is done")
    args = parser.parse_args(argv)
    if not args.config.is_file():
        parser.error(f"no config file {args.config}")
    if args.seeds < 1 or args.jobs < 1 or args.zero_shot_episodes < 0:
        parser.error("--seeds and --jobs must be at least 1, --zero-shot-episodes at least 0")
    import yaml

    values = yaml.safe_load(args.config.read_text())
    out = args.out or RESULTS / values["name"]
    if not args.report:
        base = int(values.get("seed", 0))
        start = time.perf_counter()
        with concurrent.futures.ProcessPoolExecutor(args.jobs) as pool:
            futures = [pool.submit(train_and_judge, str(args.config), str(out / f"seed_{base + k}"), base + k,
                                   args.episodes, args.zero_shot_episodes) for k in range(args.seeds)]
            futures.append(pool.submit(baselines, args.config, out, args.zero_shot_episodes))
            for future in concurrent.futures.as_completed(futures):
                done = future.result()
                print(f"done {done.get('folder', 'baselines')} at {(time.perf_counter() - start) / 60:.1f} min",
                      file=sys.stderr, flush=True)
    text = report(out)
    (out / "report.md").write_text(text)
    print(text, end="")
    return 0


if __name__ == "__main__":
    sys.exit(main())
