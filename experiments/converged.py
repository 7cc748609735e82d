"""The reference suite on tiles until its evaluation curves flatten, 5 seeds, judged in the physics (issue 28, part 2).

    python experiments/converged.py --seeds 5 --jobs 2            # runs 1-4, 6, 7, 9 (5 and 8: --long)
    python experiments/converged.py run1 run6 --max-factor 8      # some runs, at most 8 x the paper's episodes
    python experiments/converged.py --report                      # only the report of what is done

Each reference run starts where the tile suite's run at the paper's budget ended
(``results/full_tiles/RUN/seed_S``, copied into ``results/converged/RUN/seed_S``) and is resumed in
stages that double its episodes: 2 x, 4 x, ... up to ``--max-factor`` times the paper's count. A
resume changes nothing but the total (``train(resume=True)`` refuses any other change), and nothing
in training depends on the total (ε decays per episode, the learning rate is constant), so a stage
is the run it would have been with that total from its start -- but for its rounds: a round of 16
arenas plays 16 episodes at once, and a resumed stage starts its rounds afresh, so where the earlier
total is not a multiple of 16 the rounds (and so the updates) fall where a run straight to the total
would not put them.

The curve and the rule. A stage of T episodes stops once at the end of the round nearest 0.8 T and keeps
that checkpoint (``curve_checkpoints/``; the run folder keeps only its newest two). Every seed's team is
then evaluated on tiles on the 10 unseen seeds 5000..5009 (the tiles agree with the physics within
0.2 tile per run in the tile suite) at that checkpoint and at T. The run has **flattened** when, over the seeds, neither
the tiles cleaned nor the steps to 90 % at T are better than at 0.8 T beyond the seed-to-seed spread
(``swarm_clean.spread``: Welch's p < 0.05, in the improving direction); it then stops, as it does at
``--max-factor``. Every stage's figures go to ``curve.json`` in the run's folder. The final team is
then evaluated as the suite's are (``run_tiles.evaluate_run``: physics and tiles, against random,
grassfire and boustrophedon, the physics suite's baselines).

The report (``results/converged/report.md``): per run, the paper budget beside the converged one in
the physics, with the spread's verdict, and the paper's findings checked at both budgets.
"""

from __future__ import annotations

import argparse
import concurrent.futures
import json
import shutil
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
OUT = HERE / "results" / "converged"
PAPER = HERE / "results" / "full_tiles"
LONG = ("run5", "run8")  # episodes until the floor is clean, up to 50 000 steps: hours, not minutes
EVAL_SEED, EVAL_EPISODES = 5000, 10
METRICS = {"tiles_cleaned": +1, "steps_to_90": -1}  # the better direction of each
# The paper's findings (REFERENCE.md), each a comparison of two runs in the physics: (name, a, b, metric,
# the sign of a - b the paper claims).
# the sign of a - b the paper claims). Run 2 is run 1 with 600 episodes: the paper's reason to run it.
FINDINGS = [
    ("episodic updates beat per-step ones (run 4 below run 2, both 600 episodes)", "run4", "run2", "tiles_cleaned", -1),
    ("2000-step episodes are over-penalised (run 3 below run 1)", "run3", "run1", "tiles_cleaned", -1),
    ("more episodes help (run 2's 600 against run 1's 300)", "run2", "run1", "tiles_cleaned", +1),
]


def configs(names: list[str], long: bool) -> list[Path]:
    found = sorted(HERE.glob("run*.yaml"))
    if names:
        found = [p for p in found if any(p.stem == n or p.stem.startswith(n + "_") for n in names)]
        if not found:
            raise SystemExit(f"no reference config named {names}; choose from {[p.stem for p in HERE.glob('run*.yaml')]}")
    elif not long:
        found = [p for p in found if not p.stem.startswith(LONG)]
    return found


def seeds(path: Path, count: int) -> list[int]:
    import yaml

    base = int((yaml.safe_load(path.read_text()) or {}).get("seed", 0))
    return [base + k for k in range(count)]


def _start(path: Path, seed: int) -> Path:
    """The seed's folder, copied from the tile suite's run at the paper's budget the first time."""
    folder = OUT / path.stem / f"seed_{seed}"
    if not folder.is_dir():
        source = PAPER / path.stem / f"seed_{seed}"
        if not (source / "checkpoints").is_dir():
            raise SystemExit(f"{source} holds no run: train the tile suite first (experiments/run_tiles.py {path.stem})")
        shutil.copytree(source, folder, ignore=shutil.ignore_patterns("evaluation.json"))
    return folder


def _episodes_done(folder: Path) -> int:
    summary = folder / "summary.json"
    return json.loads(summary.read_text())["episodes"] if summary.is_file() else 0


def middle(start: int, total: int, arenas: int) -> int:
    """The episode nearest 0.8 ``total`` at which a round of ``arenas`` ends, counted from ``start``."""
    return min(total - 1, start + arenas * max(1, round((0.8 * total - start) / arenas)))


def train_stage(path: str, seed: int, episodes: int, arenas: int) -> tuple[str, str, str]:
    """Resumes one seed's run to ``episodes`` in total, stopping near 0.8 of it to keep that checkpoint aside.

    Returns (run folder, the checkpoint near 0.8 ``episodes``, the final one); a stage already trained
    is not trained again.
    """
    import dataclasses

    from run_tiles import tile_config
    from swarm_clean.learn.train import train
    from swarm_clean.runs.folder import RunDir

    folder = _start(Path(path), seed)
    config = dataclasses.replace(tile_config(Path(path), seed, arenas), episodes=episodes)
    kept = folder / "curve_checkpoints"
    done = _episodes_done(folder)
    if done < episodes:
        (folder / "evaluation.json").unlink(missing_ok=True)  # an earlier stage's team
        point = middle(done, episodes, config.n_envs)
        if not (kept / f"episode_{point:06d}").is_dir():
            train(dataclasses.replace(config, episodes=point), folder, resume=True, progress=False)
            kept.mkdir(exist_ok=True)
            shutil.copytree(RunDir(folder).checkpoint_path(point), kept / f"episode_{point:06d}")
        train(config, folder, resume=True, progress=False)
    before = max((p for p in kept.glob("episode_*") if RunDir.checkpoint_episodes(p) < episodes),
                 key=RunDir.checkpoint_episodes)
    return str(folder), str(before), str(RunDir(folder).checkpoint_path(episodes))


def evaluate_checkpoint(folder: str, checkpoint: str) -> dict:
    """The team of ``checkpoint`` on tiles on the 10 unseen seeds: {metric: its mean}."""
    import dataclasses
    import tempfile

    from swarm_clean.analysis.evaluate import compare, results_json, shared_settings

    with tempfile.TemporaryDirectory(dir=Path(folder).parent) as view:  # a run folder holding that checkpoint only
        (Path(view) / "checkpoints").mkdir()
        shutil.copy(Path(folder) / "config.yaml", Path(view) / "config.yaml")
        (Path(view) / "checkpoints" / Path(checkpoint).name).symlink_to(Path(checkpoint).resolve())
        spec = f"ppo:{view}"
        settings = dataclasses.replace(shared_settings([spec]), backend="tiles")
        team = results_json(compare([spec], settings=settings, episodes=EVAL_EPISODES, seed=EVAL_SEED))[spec]["team"]
    return {metric: team[metric]["mean"] for metric in METRICS}


def flattened(before: list[dict], after: list[dict]) -> dict:
    """{metric: the spread's verdict on after - before over seeds}, and "flat": no metric better beyond the spread."""
    from swarm_clean.analysis import spread

    verdicts = {}
    for metric, better in METRICS.items():
        found = spread.difference(spread.summary([a[metric] for a in after]),
                                  spread.summary([b[metric] for b in before]))
        gained = bool(found["beyond_spread"]) and found["delta"] * better > 0
        verdicts[metric] = {"delta": found["delta"], "welch_p": found["welch_p"], "gained": gained}
    return {**verdicts, "flat": not any(v["gained"] for v in verdicts.values())}


def converge(path: Path, seed_list: list[int], arenas: int, jobs: int, max_factor: int) -> dict:
    """Doubles the run's episodes until its curve flattens or ``max_factor``; then the suite's evaluation."""
    from run_tiles import evaluate_run
    from swarm_clean.learn.config import TrainConfig

    paper = TrainConfig.from_yaml(path).episodes
    record_path = OUT / path.stem / "curve.json"
    record = json.loads(record_path.read_text()) if record_path.is_file() else {"paper_episodes": paper, "stages": []}
    factor = 2 * record["stages"][-1]["factor"] if record["stages"] else 2
    done = bool(record["stages"]) and (record["stages"][-1]["flat"] or record["stages"][-1]["factor"] >= max_factor)
    with concurrent.futures.ProcessPoolExecutor(jobs) as pool:
        while not done and factor <= max_factor:
            total, start = paper * factor, time.perf_counter()
            trained = list(pool.map(train_stage, [str(path)] * len(seed_list), seed_list, [total] * len(seed_list),
                                    [arenas] * len(seed_list)))
            folders, points, ends = (list(column) for column in zip(*trained))
            before = list(pool.map(evaluate_checkpoint, folders, points))
            after = list(pool.map(evaluate_checkpoint, folders, ends))
            verdict = flattened(before, after)
            record["stages"].append({"factor": factor, "episodes": total, "seeds": seed_list,
                                     "checkpoints_before": [Path(p).name for p in points],
                                     "before": before, "after": after, **verdict,
                                     "wall_time_s": round(time.perf_counter() - start, 1)})
            record_path.parent.mkdir(parents=True, exist_ok=True)
            record_path.write_text(json.dumps(record, indent=2) + "\n")
            print(f"{path.stem}: {total} episodes ({factor} x), "
                  f"{'flat' if verdict['flat'] else 'still gaining'}, {record['stages'][-1]['wall_time_s'] / 60:.1f} min",
                  file=sys.stderr, flush=True)
            done, factor = verdict["flat"], factor * 2
        list(pool.map(evaluate_run, [OUT / path.stem / f"seed_{s}" for s in seed_list]))
    return record


def _cell(values: list[float]) -> str:
    import numpy as np

    if not values:
        return "—"
    return f"{np.mean(values):.1f} ± {np.std(values, ddof=1) if len(values) > 1 else 0.0:.1f}"


def _verdict(a: list[float], b: list[float]) -> str:
    from comm_tiles import verdict
    from swarm_clean.analysis import spread

    return verdict(spread.summary(a), spread.summary(b)) if a and b else "n/a"


def _finding(a: list[float], b: list[float], sign: int) -> str:
    from comm_tiles import p_text
    from swarm_clean.analysis import spread

    if len(a) < 2 or len(b) < 2:
        return "not run"
    found = spread.difference(spread.summary(a), spread.summary(b))
    holds = bool(found["beyond_spread"]) and found["delta"] * sign > 0
    return f"{'holds' if holds else 'does not hold'} ({found['delta']:+.1f}, {p_text(found)})"


def report() -> str:
    """Markdown: each run done so far at the paper's budget and converged, then the paper's findings at both."""
    from comm_tiles import per_seed

    lines = ["Reference runs on tiles (16 arenas a round) at the paper's episodes and where their curves flatten, judged in "
             "the physics on seeds 5000..5009. Mean ± std over training seeds of each seed's mean; Δ: converged − paper, "
             "Welch's p, bold where beyond the seed spread.", "",
             "| run | episodes: paper → converged (stages, flat?) | seeds | tiles cleaned: paper / converged | Δ tiles | "
             "steps to 90 %: paper / converged | Δ steps | random tiles |",
             "|---|---|---|---|---|---|---|---|"]
    runs = {}
    for folder in sorted(p for p in OUT.iterdir() if p.is_dir()) if OUT.is_dir() else []:
        record = json.loads((folder / "curve.json").read_text()) if (folder / "curve.json").is_file() else None
        if record is None or not record["stages"]:
            continue
        values = {budget: {metric: per_seed(root, metric) for metric in METRICS}
                  for budget, root in (("paper", PAPER / folder.name), ("converged", folder))}
        runs[folder.name.split("_")[0]] = values
        last = record["stages"][-1]
        random = next(iter(sorted(folder.glob("seed_*/evaluation.json"))), None)
        random = json.loads(random.read_text())["random"]["tiles_cleaned"] if random else None
        lines.append(f"| {folder.name} | {record['paper_episodes']} → {last['episodes']} ({len(record['stages'])}, "
                     f"{'flat' if last['flat'] else 'not flat'}) | {len(values['converged']['tiles_cleaned'])} | "
                     f"{_cell(values['paper']['tiles_cleaned'])} / {_cell(values['converged']['tiles_cleaned'])} | "
                     f"{_verdict(values['converged']['tiles_cleaned'], values['paper']['tiles_cleaned'])} | "
                     f"{_cell(values['paper']['steps_to_90'])} / {_cell(values['converged']['steps_to_90'])} | "
                     f"{_verdict(values['converged']['steps_to_90'], values['paper']['steps_to_90'])} | "
                     + (f"{random['mean']:.1f} ± {random['std']:.1f}" if random else "—") + " |")
    lines += ["", "The paper's findings, in the physics (a − b over seeds, Welch's p):", "",
              "| finding | a / b | metric | at the paper's budget | converged |", "|---|---|---|---|---|"]
    paper = {folder.name.split("_")[0]: {metric: per_seed(folder, metric) for metric in METRICS}
             for folder in (PAPER.iterdir() if PAPER.is_dir() else []) if folder.is_dir()}
    for name, a, b, metric, sign in FINDINGS:
        cells = [_finding(paper[a][metric], paper[b][metric], sign) if a in paper and b in paper else "not run",
                 _finding(runs[a]["converged"][metric], runs[b]["converged"][metric], sign)
                 if a in runs and b in runs else "not run"]
        lines.append(f"| {name} | {a} / {b} | {metric} | {cells[0]} | {cells[1]} |")
    return "\n".join(lines)


def plot(path: Path) -> None:
    """``curves.png``: per run, the tile evaluation (mean ± std over seeds) at the paper's budget and each stage's two points."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    records = {folder.name: json.loads((folder / "curve.json").read_text())
               for folder in sorted(OUT.glob("run*")) if (folder / "curve.json").is_file()}
    if not records:
        return
    figure, axes = plt.subplots(2, len(records), figsize=(3.2 * len(records), 5.5), squeeze=False)
    for column, (name, record) in enumerate(records.items()):
        paper = [json.loads(f.read_text())["tiles"]["ppo"] for f in sorted((PAPER / name).glob("seed_*/evaluation.json"))]
        for row, metric in enumerate(METRICS):
            points = [(record["paper_episodes"], [e[metric]["mean"] for e in paper])] if paper else []
            for stage in record["stages"]:
                middle_episode = int(stage["checkpoints_before"][0].split("_")[1])
                points += [(middle_episode, [b[metric] for b in stage["before"]]),
                           (stage["episodes"], [a[metric] for a in stage["after"]])]
            x = [episode for episode, _ in points]
            mean = np.array([np.mean(v) for _, v in points])
            std = np.array([np.std(v, ddof=1) if len(v) > 1 else 0.0 for _, v in points])
            axis = axes[row][column]
            axis.errorbar(x, mean, yerr=std, marker="o", capsize=3)
            axis.set_xlabel("episodes")
            axis.set_ylabel(metric.replace("_", " "))
            if row == 0:
                axis.set_title(name, fontsize=8)
    figure.suptitle("tile evaluation on seeds 5000..5009 (mean ± std over training seeds)", fontsize=9)
    figure.tight_layout()
    figure.savefig(path, dpi=90)
    plt.close(figure)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("names", nargs="*", help="reference configs by name or prefix (default: all but runs 5 and 8)")
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--arenas", type=int, default=16, help="arenas per round (n_envs), as the tile suite")
    parser.add_argument("--jobs", type=int, default=2, help="seeds trained at once (processes)")
    parser.add_argument("--max-factor", type=int, default=8, help="at most this many times the paper's episodes")
    parser.add_argument("--long", action="store_true", help="runs 5 and 8 too (their episodes last until clean)")
    parser.add_argument("--report", action="store_true", help="only write the report of what is done")
    args = parser.parse_args(argv)
    if args.seeds < 1 or args.arenas < 1 or args.jobs < 1:
        parser.error("--seeds, --arenas and --jobs must be at least 1")
    if args.max_factor < 2 or args.max_factor & (args.max_factor - 1):
        parser.error(f"--max-factor must be a power of 2 from 2 (the stages double the episodes), got {args.max_factor}")
    if not args.report:
        for path in configs(args.names, args.long):
            converge(path, seeds(path, args.seeds), args.arenas, args.jobs, args.max_factor)
    table = report()
    OUT.mkdir(parents=True, exist_ok=True)
    (OUT / "report.md").write_text(table + "\n")
    plot(OUT / "curves.png")
    print(table)
    return 0


if __name__ == "__main__":
    sys.exit(main())
