"""The radio and marks with the reference learners, trained on tiles at run 6's budget, 5 seeds each, judged in the physics.

    python experiments/comm_tiles.py --seeds 5 --jobs 2       # trains and evaluates what is missing, then the report
    python experiments/comm_tiles.py rt_aloha visited         # some conditions only
    python experiments/comm_tiles.py --report                 # only the report of what is done

Seeds 000's and 003's question (issue 28, part 4): do the radio or marks on the floor help independent
learners? Conditions: run 6 without either (2 robots, 10 x 10, 600 episodes x 1000 steps, episodic
updates, one PPO with ε per robot: the tile suite's own run 6, ``results/full_tiles/run6_2robots_1000x600``,
seeds 6-10); run 6 with the radio (``experiments/comm_ppo_2robots_rt_aloha.yaml``: rt-ALOHA p = 0.3,
range 2 tiles, private maps exchanged); run 6 with each kind of mark
(``experiments/marks_ppo_2robots_{visited,target,dirt_seen}.yaml``: decay 0.01, strength 1, the learner
sees the 5 x 5 marks patch). Both features run vectorised in the batch. Every condition trains as
``run_tiles.py`` trains the suite (``n_envs`` 16, minibatches 16 x 64) on the same seeds, so the runs
pair up with run 6's, and is evaluated as the suite is: in the physics (the judge) and on tiles, on the
10 unseen seeds 5000..5009; in the physics the baselines are run 6's own (they ignore the marks).

The report (``results/comm_tiles/report.md``): per condition, mean ± std over seeds of each seed's
mean tiles cleaned and steps to 90 % in the physics, ``swarm_clean.spread``'s verdict against no
marks and against random. Per-episode values and seeds are in each run's ``evaluation.json``.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
OUT = HERE / "results" / "comm_tiles"
NONE = HERE / "results" / "full_tiles" / "run6_2robots_1000x600"
REFERENCE = "run6_2robots_1000x600"
CONDITIONS = {"rt_aloha": ("comm_ppo_2robots_rt_aloha", "radio rt-ALOHA p = 0.3, range 2"),
              "visited": ("marks_ppo_2robots_visited", "marks `visited`"),
              "target": ("marks_ppo_2robots_target", "marks `target`"),
              "dirt_seen": ("marks_ppo_2robots_dirt_seen", "marks `dirt_seen`")}
FIRST_SEED = 6


def jobs(conditions: list[str], seeds: int) -> list[tuple[str, str, int]]:
    return [(str(HERE / f"{CONDITIONS[c][0]}.yaml"), str(OUT / CONDITIONS[c][0] / f"seed_{seed}"), seed)
            for c in conditions for seed in range(FIRST_SEED, FIRST_SEED + seeds)]


def _per_seed(folder: Path, metric: str) -> list[float]:
    return [json.loads(f.read_text())["ppo"][metric]["mean"] for f in sorted(folder.glob("seed_*/evaluation.json"))]


def report() -> str:
    """Markdown: every condition done so far beside no marks and random, in the physics."""
    from swarm_clean.analysis import spread

    def verdict(a: dict, b: dict) -> str:
        if a["n"] < 2 or b["n"] < 2:
            return "n/a"
        found = spread.difference(a, b)
        p = spread.format_p(found["welch_p"])
        p = f"p {p}" if p.startswith("<") else f"p = {p}"
        return f"**{found['delta']:+.1f} ({p})**" if found["beyond_spread"] else f"{found['delta']:+.1f} ({p})"

    baseline = json.loads(next(NONE.glob("seed_*/evaluation.json")).read_text())
    random = {metric: spread.from_population(baseline["random"][metric]["mean"], baseline["random"][metric]["std"], 10)
              for metric in ("tiles_cleaned", "steps_to_90")}
    none = {metric: spread.summary(_per_seed(NONE, metric)) for metric in ("tiles_cleaned", "steps_to_90")}
    lines = ["Run 6 (2 robots, 10 × 10, 32 dirty tiles, 600 × 1000 steps, independent PPO with ε) with the radio or "
             "marks, trained on tiles, "
             "judged in the physics on seeds 5000..5009 (10 episodes per seed). Mean ± std over training seeds of each "
             "seed's mean; random and grassfire over their episodes. Δ: the condition minus the other, Welch's p "
             "(`swarm_clean.analysis.spread`), in bold where beyond the seed spread (p < 0.05).",
             "",
             "| condition | seeds | tiles cleaned | steps to 90 % | Δ tiles vs none | Δ steps vs none | "
             "Δ tiles vs random | Δ steps vs random |",
             "|---|---|---|---|---|---|---|---|"]
    rows = [("none (the tile suite's run 6)", NONE)] + [(label, OUT / name) for name, label in CONDITIONS.values()]
    for label, folder in rows:
        if not _per_seed(folder, "tiles_cleaned"):
            continue
        found = {metric: spread.summary(_per_seed(folder, metric)) for metric in ("tiles_cleaned", "steps_to_90")}
        same = folder == NONE
        lines.append(f"| {label} | {found['tiles_cleaned']['n']} | "
                     f"{found['tiles_cleaned']['mean']:.1f} ± {found['tiles_cleaned']['std']:.1f} | "
                     f"{found['steps_to_90']['mean']:.0f} ± {found['steps_to_90']['std']:.0f} | "
                     f"{'—' if same else verdict(found['tiles_cleaned'], none['tiles_cleaned'])} | "
                     f"{'—' if same else verdict(found['steps_to_90'], none['steps_to_90'])} | "
                     f"{verdict(found['tiles_cleaned'], random['tiles_cleaned'])} | "
                     f"{verdict(found['steps_to_90'], random['steps_to_90'])} |")
    for policy in ("random", "grassfire", "boustrophedon"):
        lines.append(f"| {policy} | | {baseline[policy]['tiles_cleaned']['mean']:.1f} ± "
                     f"{baseline[policy]['tiles_cleaned']['std']:.1f} | {baseline[policy]['steps_to_90']['mean']:.0f} ± "
                     f"{baseline[policy]['steps_to_90']['std']:.0f} | | | | |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("conditions", nargs="*", help=f"of {list(CONDITIONS)} (default: all)")
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--jobs", type=int, default=2, help="runs at once (processes)")
    parser.add_argument("--arenas", type=int, default=16, help="arenas per round (n_envs), as run_tiles.py")
    parser.add_argument("--report", action="store_true", help="only write the report of what is done")
    args = parser.parse_args(argv)
    if args.seeds < 1 or args.jobs < 1 or args.arenas < 1:
        parser.error("--seeds, --jobs and --arenas must be at least 1")
    unknown = sorted(set(args.conditions) - set(CONDITIONS))
    if unknown:
        parser.error(f"no condition {unknown}; choose from {list(CONDITIONS)}")
    if not args.report:
        from run_tiles import train_all

        train_all(jobs(args.conditions or list(CONDITIONS), args.seeds), args.arenas, args.jobs, REFERENCE)
    table = report()
    OUT.mkdir(parents=True, exist_ok=True)
    (OUT / "report.md").write_text(table + "\n")
    print(table)
    return 0


if __name__ == "__main__":
    sys.exit(main())
