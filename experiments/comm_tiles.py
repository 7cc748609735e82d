"""The radio and marks with the reference learners, trained on tiles at the reference budgets, 5 seeds each, judged in the physics.

    python experiments/comm_tiles.py --seeds 5 --jobs 2       # trains and evaluates what is missing, then the report
    python experiments/comm_tiles.py rt_aloha visited         # some conditions only
    python experiments/comm_tiles.py --robots 6 10            # some team sizes only (no critic ablation)
    python experiments/comm_tiles.py --critics 256 512        # the critic ablation only
    python experiments/comm_tiles.py --report                 # only the report of what is done

Seeds 000's and 003's questions (issue 28, part 4): do the radio or marks on the floor help independent
learners, and do the gains grow with the team? Three teams (``TEAMS``), each with its no-communication
condition and the same run with the radio (rt-ALOHA p = 0.3, range 2 tiles, private maps exchanged) or
with marks (decay 0.01, strength 1, the learner sees the 5 x 5 marks patch):

- 2 robots: reference run 6 (10 x 10, 600 episodes x 1000 steps, episodic updates, one PPO with ε per
  robot); none is the tile suite's own run 6 (``results/full_tiles/run6_2robots_1000x600``, seeds
  6-10); the radio and every kind of mark (``visited``, ``target``, ``dirt_seen``).
- 6 robots: reference run 7 (20 x 20, 131 dirty tiles, 150 episodes x 1000 steps); none is the tile
  suite's run 7 (seeds 7-11); the radio and ``visited`` marks
  (``experiments/comm_ppo_6robots_rt_aloha.yaml``, ``marks_ppo_6robots_visited.yaml``).
- 10 robots: run 7 with 10 robots (``experiments/team10_20x20.yaml``, trained here, seeds 7-11); the
  radio and ``visited`` marks (``comm_ppo_10robots_rt_aloha.yaml``, ``marks_ppo_10robots_visited.yaml``).

And seed 003's critic-size ablation (``CRITICS``, ``--critics``): run 6 without marks and with ``visited``
marks, the actor 2 x 128 and the critic 2 x 256 or 2 x 512 (``critic{256,512}_ppo_2robots.yaml``,
``marks_ppo_2robots_visited_critic{256,512}.yaml``), on run 6's seeds; 2 x 128 is the 2-robot team's.

Both features run vectorised in the batch. Every condition trains as ``run_tiles.py`` trains the suite
(``n_envs`` 16, minibatches 16 x 64) on its team's seeds, so the runs pair up with the no-communication
ones, and is evaluated as the suite is: in the physics (the judge) and on tiles, on the 10 unseen seeds
5000..5009. In the physics the baselines (which ignore the marks and the radio) are the physics suite's
own for runs 6 and 7; for 10 robots the first runs evaluate them and the others reuse theirs.

The report (``results/comm_tiles/report.md``): per team and condition, mean ± std over seeds of each
seed's mean tiles cleaned and steps to 90 % in the physics, ``swarm_clean.spread``'s verdict against no
communication and against random, and each feature's gain by team size. Per-episode values and seeds
are in each run's ``evaluation.json``.
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import dataclass
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
OUT = HERE / "results" / "comm_tiles"
FULL_TILES = HERE / "results" / "full_tiles"
LABELS = {"rt_aloha": "radio rt-ALOHA p = 0.3, range 2", "visited": "marks `visited`", "target": "marks `target`",
          "dirt_seen": "marks `dirt_seen`"}


@dataclass(frozen=True)
class Team:
    """One team size: its no-communication run, where that lives, its seeds and its conditions' configs."""

    robots: int
    describe: str
    none: str  # the config of the no-communication condition
    none_folder: Path  # the runs of that condition (seed_*/)
    first_seed: int
    baselines_from: str  # run_tiles.evaluate_run's: a reference config's name or an absolute folder
    conditions: dict[str, str]  # condition -> config name (experiments/<name>.yaml)

    @property
    def trains_none(self) -> bool:
        return self.none_folder.parent == OUT


TEAMS = {
    2: Team(2, "run 6: 2 robots, 10 × 10, 32 dirty tiles, 600 × 1000 steps", "run6_2robots_1000x600",
            FULL_TILES / "run6_2robots_1000x600", 6, "run6_2robots_1000x600",
            {"rt_aloha": "comm_ppo_2robots_rt_aloha", "visited": "marks_ppo_2robots_visited",
             "target": "marks_ppo_2robots_target", "dirt_seen": "marks_ppo_2robots_dirt_seen"}),
    6: Team(6, "run 7: 6 robots, 20 × 20, 131 dirty tiles, 150 × 1000 steps", "run7_6robots_20x20",
            FULL_TILES / "run7_6robots_20x20", 7, "run7_6robots_20x20",
            {"rt_aloha": "comm_ppo_6robots_rt_aloha", "visited": "marks_ppo_6robots_visited"}),
    10: Team(10, "run 7 with 10 robots: 20 × 20, 131 dirty tiles, 150 × 1000 steps", "team10_20x20",
             OUT / "team10_20x20", 7, str(OUT / "team10_20x20"),
             {"rt_aloha": "comm_ppo_10robots_rt_aloha", "visited": "marks_ppo_10robots_visited"}),
}
# seed 003's critic-size ablation with 2 robots: (no marks, visited marks) per critic; 2 x 128 is TEAMS[2]'s own
CRITICS = {256: ("critic256_ppo_2robots", "marks_ppo_2robots_visited_critic256"),
           512: ("critic512_ppo_2robots", "marks_ppo_2robots_visited_critic512")}
CONDITIONS = sorted({c for team in TEAMS.values() for c in team.conditions}, key=list(LABELS).index)


def jobs(conditions: list[str], seeds: int, robots: list[int] | None = None) -> list[tuple[str, str, int, str]]:
    """(config path, run folder, seed, baselines_from) per run, seed by seed so that a partial run pairs up."""
    planned = []
    for team in (TEAMS[n] for n in (robots or list(TEAMS))):
        names = [team.conditions[c] for c in conditions if c in team.conditions]
        if team.trains_none and names:
            names = [team.none, *names]
        for seed in range(team.first_seed, team.first_seed + seeds):
            planned += [(str(HERE / f"{name}.yaml"), str(OUT / name / f"seed_{seed}"), seed, team.baselines_from)
                        for name in names]
    return planned


def critic_jobs(critics: list[int], seeds: int) -> list[tuple[str, str, int, str]]:
    """The critic ablation's runs (both conditions per critic size), seed by seed, on run 6's seeds."""
    team = TEAMS[2]
    return [(str(HERE / f"{name}.yaml"), str(OUT / name / f"seed_{seed}"), seed, team.baselines_from)
            for seed in range(team.first_seed, team.first_seed + seeds) for critic in critics
            for name in CRITICS[critic]]


def per_seed(folder: Path, metric: str) -> list[float]:
    return [json.loads(f.read_text())["ppo"][metric]["mean"] for f in sorted(folder.glob("seed_*/evaluation.json"))]


def p_text(found: dict) -> str:
    """Welch's p of ``spread.difference``'s result as the tables print it: "p = 0.123" or "p < 0.001"."""
    from swarm_clean.analysis import spread

    p = spread.format_p(found["welch_p"])
    return f"p {p}" if p.startswith("<") else f"p = {p}"


def verdict(a: dict, b: dict) -> str:
    """a − b of two ``spread.summary`` dicts with Welch's p, in bold where beyond the spread; "n/a" for one seed."""
    from swarm_clean.analysis import spread

    if a["n"] < 2 or b["n"] < 2:
        return "n/a"
    found = spread.difference(a, b)
    text = f"{found['delta']:+.1f} ({p_text(found)})"
    return f"**{text}**" if found["beyond_spread"] else text


def _metrics(folder: Path) -> dict | None:
    from swarm_clean.analysis import spread

    if not per_seed(folder, "tiles_cleaned"):
        return None
    return {metric: spread.summary(per_seed(folder, metric)) for metric in ("tiles_cleaned", "steps_to_90")}


def team_report(team: Team) -> list[str]:
    """Markdown lines: the team's conditions done so far beside no communication and random, in the physics."""
    from swarm_clean.analysis import spread

    stored = next(team.none_folder.glob("seed_*/evaluation.json"), None)
    none = _metrics(team.none_folder)
    if stored is None or none is None:
        return []
    baseline = json.loads(stored.read_text())
    random = {metric: spread.from_population(baseline["random"][metric]["mean"], baseline["random"][metric]["std"], 10)
              for metric in ("tiles_cleaned", "steps_to_90")}
    lines = [f"### {team.robots} robots ({team.describe})", "",
             "| condition | seeds | tiles cleaned | steps to 90 % | Δ tiles vs none | Δ steps vs none | "
             "Δ tiles vs random | Δ steps vs random |",
             "|---|---|---|---|---|---|---|---|"]
    rows = [("none", team.none_folder)] + [(LABELS[c], OUT / name) for c, name in team.conditions.items()]
    for label, folder in rows:
        found = _metrics(folder)
        if found is None:
            continue
        same = folder == team.none_folder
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
    return lines + [""]


def gains() -> list[str]:
    """Markdown lines: each feature's Δ steps to 90 % against none, by team size (seed 003: do gains grow?)."""
    lines = ["### The gains by team size", "",
             "Δ steps to 90 % against the team's no-communication runs (negative: faster), Welch's p; "
             "the 2-robot team cleans a 10 × 10 floor, the others the 20 × 20 one.", "",
             "| condition | " + " | ".join(f"{n} robots" for n in TEAMS) + " |",
             "|---|" + "---|" * len(TEAMS)]
    for condition in CONDITIONS:
        cells = []
        for team in TEAMS.values():
            none = _metrics(team.none_folder)
            found = _metrics(OUT / team.conditions[condition]) if condition in team.conditions else None
            cells.append(verdict(found["steps_to_90"], none["steps_to_90"]) if found and none else "not run")
        lines.append(f"| {LABELS[condition]} | " + " | ".join(cells) + " |")
    return lines


def critic_report() -> list[str]:
    """Markdown lines: visited marks against none with the critic at 2 x 128, 2 x 256 and 2 x 512 (2 robots)."""
    team = TEAMS[2]
    folders = {128: (team.none_folder, OUT / team.conditions["visited"]),
               **{size: (OUT / none, OUT / marks) for size, (none, marks) in CRITICS.items()}}
    lines = ["### The critic's size (2 robots, run 6, actor 2 × 128)", "",
             "| critic | seeds (none / marks) | none: tiles, steps to 90 % | marks `visited`: tiles, steps to 90 % | "
             "Δ tiles (marks − none) | Δ steps (marks − none) | Δ steps, none vs 2 × 128 |",
             "|---|---|---|---|---|---|---|"]
    smallest = _metrics(team.none_folder)
    for size, (none_folder, marks_folder) in folders.items():
        none, marks = _metrics(none_folder), _metrics(marks_folder)
        if none is None and marks is None:
            continue

        def cell(found):
            return "not run" if found is None else (f"{found['tiles_cleaned']['mean']:.1f} ± "
                                                    f"{found['tiles_cleaned']['std']:.1f}, "
                                                    f"{found['steps_to_90']['mean']:.0f} ± {found['steps_to_90']['std']:.0f}")
        both = none is not None and marks is not None
        lines.append(f"| 2 × {size} | {none['tiles_cleaned']['n'] if none else 0} / "
                     f"{marks['tiles_cleaned']['n'] if marks else 0} | {cell(none)} | {cell(marks)} | "
                     f"{verdict(marks['tiles_cleaned'], none['tiles_cleaned']) if both else 'n/a'} | "
                     f"{verdict(marks['steps_to_90'], none['steps_to_90']) if both else 'n/a'} | "
                     + ("—" if size == 128 else verdict(none['steps_to_90'], smallest['steps_to_90'])
                        if none and smallest else "n/a") + " |")
    ablated = any(_metrics(OUT / name) for names in CRITICS.values() for name in names)
    return lines + [""] if ablated else []  # the 2 x 128 row alone is the 2-robot table's


def report() -> str:
    """Markdown: every team's conditions done so far, then the gains by team size."""
    lines = ["The reference learners (independent PPO with ε, one per robot) with the radio or marks, trained on tiles "
             "at the reference budgets, judged in the physics on seeds 5000..5009 (10 episodes per seed). Mean ± std "
             "over training seeds of each seed's mean; random, grassfire and boustrophedon over their episodes. "
             "Δ: the condition minus the other, Welch's p (`swarm_clean.analysis.spread`), in bold where beyond the "
             "seed spread (p < 0.05).", ""]
    for team in TEAMS.values():
        lines += team_report(team)
    lines += critic_report()
    return "\n".join(lines + gains())


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("conditions", nargs="*", help=f"of {CONDITIONS} (default: all)")
    parser.add_argument("--robots", type=int, nargs="+", help=f"team sizes, of {list(TEAMS)} (default: all)")
    parser.add_argument("--critics", type=int, nargs="+",
                        help=f"the critic ablation's sizes, of {list(CRITICS)} (default: all, unless --robots is given)")
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--jobs", type=int, default=2, help="runs at once (processes)")
    parser.add_argument("--arenas", type=int, default=16, help="arenas per round (n_envs), as run_tiles.py")
    parser.add_argument("--report", action="store_true", help="only write the report of what is done")
    args = parser.parse_args(argv)
    if args.seeds < 1 or args.jobs < 1 or args.arenas < 1:
        parser.error("--seeds, --jobs and --arenas must be at least 1")
    unknown = sorted(set(args.conditions) - set(CONDITIONS))
    if unknown:
        parser.error(f"no condition {unknown}; choose from {CONDITIONS}")
    teams = sorted(set(args.robots or []) - set(TEAMS))
    if teams:
        parser.error(f"no team of {teams} robots; choose from {list(TEAMS)}")
    critics = sorted(set(args.critics or []) - set(CRITICS))
    if critics:
        parser.error(f"no critic of size {critics}; choose from {list(CRITICS)}")
    if not args.report:
        from run_tiles import train_all

        planned = [] if args.critics and not args.robots else jobs(args.conditions or CONDITIONS, args.seeds, args.robots)
        if args.critics or not args.robots:
            planned += critic_jobs(args.critics or list(CRITICS), args.seeds)
        train_all(planned, args.arenas, args.jobs)
    table = report()
    OUT.mkdir(parents=True, exist_ok=True)
    (OUT / "report.md").write_text(table + "\n")
    print(table)
    return 0


if __name__ == "__main__":
    sys.exit(main())
