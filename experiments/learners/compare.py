"""Learner configs side by side, in the physics, on their own floor and zero-shot, with the seed spread's verdicts.

    python experiments/learners/compare.py experiments/results/learners/ego_compass_blocked_shared_2robots_tuned \\
        experiments/results/learners/portable_shared_2robots_tuned \\
        experiments/results/learners/mappo_portable_shared_2robots_tuned --out experiments/results/learners/comparison.md

Reads what ``run.py`` wrote in each results folder (``seed_*/evaluation.json``, ``seed_*/zero_shot.json``,
``baselines.json``). For the evaluation floor and each zero-shot floor, one row per folder: steps to 90 %
of the dirt (mean ± std over seeds of each seed's mean), steps to 100 %, floors clean, and
``swarm_clean.analysis.spread``'s verdict (Welch, p < 0.05) against the first folder (over seeds) and
against grassfire and boustrophedon (over their episodes on the same seeds). The first folder is the
reference the others are compared with.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from run import PLANNERS, _clean, _per_seed  # noqa: E402  (the runner's readers)


def _verdict(a: dict, b: dict) -> str:
    from swarm_clean.analysis import spread

    found = spread.difference(a, b)
    if found["welch_p"] is None:
        return f"{found['delta']:+.0f}"
    mark = "**" if found["beyond_spread"] else ""
    p = spread.format_p(found["welch_p"])
    return f"{mark}{found['delta']:+.0f} (p {p if p.startswith('<') else '= ' + p}){mark}"


def _floors(folder: Path) -> dict[str, list[dict]]:
    """{floor: one entry per seed} for the evaluation floor ("trained") and each zero-shot floor."""
    seeds = sorted(folder.glob("seed_*"), key=lambda p: int(p.name.split("_")[1]))
    floors: dict[str, list[dict]] = {}
    for seed in seeds:
        if (seed / "evaluation.json").is_file():
            floors.setdefault("trained", []).append(json.loads((seed / "evaluation.json").read_text()))
        if (seed / "zero_shot.json").is_file():
            for test, entry in json.loads((seed / "zero_shot.json").read_text()).items():
                floors.setdefault(test, []).append(entry)
    return floors


def compare(folders: list[Path]) -> str:
    from swarm_clean.analysis import spread

    results = {folder: _floors(folder) for folder in folders}
    planners = json.loads((folders[0] / "baselines.json").read_text())
    lines = [f"Learner configs in the physics; the first, `{folders[0].name}`, is the reference of the Δ columns. "
             "Mean ± std over seeds of each seed's mean; planners over their episodes. Δ: steps to 90 % minus the "
             "other's, Welch's p (`swarm_clean.analysis.spread`), in bold where beyond the seed spread (p < 0.05).", ""]
    for floor in results[folders[0]]:
        key = {planner: planner if floor == "trained" else f"{floor}/{planner}" for planner in PLANNERS}
        plan = {p: [e["team"]["steps_to_90"] for e in planners[k]["episodes"]] for p, k in key.items()
                if k in planners}
        plan_summary = {p: spread.summary(v) for p, v in plan.items()}
        episodes = len(results[folders[0]][floor][0]["episodes"])
        lines += [f"### {'the evaluation floor (seeds 5000..)' if floor == 'trained' else floor} "
                  f"({episodes} episodes per seed)", "",
                  "| config | seeds | steps to 90 % | steps to 100 % | floors clean | Δ vs first | Δ vs grassfire "
                  f"({np.mean(plan['grassfire']):.0f}) | Δ vs boustrophedon ({np.mean(plan['boustrophedon']):.0f}) |",
                  "|---|---|---|---|---|---|---|---|"]
        first = spread.summary(_per_seed(results[folders[0]][floor], "steps_to_90"))
        for folder in folders:
            entries = results[folder].get(floor)
            if not entries:
                lines.append(f"| {folder.name} | 0 | not run | | | | | |")
                continue
            s90 = spread.summary(_per_seed(entries, "steps_to_90"))
            s100 = spread.summary(_per_seed(entries, "steps_to_100"))
            versus_first = "—" if folder == folders[0] else _verdict(s90, first)
            lines.append(f"| {folder.name} | {len(entries)} | {s90['mean']:.1f} ± {s90['std']:.1f} | "
                         f"{s100['mean']:.1f} ± {s100['std']:.1f} | {_clean(entries)} | {versus_first} | "
                         + " | ".join(_verdict(s90, plan_summary[p]) for p in PLANNERS) + " |")
        lines.append("")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folders", type=Path, nargs="+", help="run.py results folders; the first is the reference")
    parser.add_argument("--out", type=Path, help="also write the tables here")
    args = parser.parse_args(argv)
    for folder in args.folders:
        if not (folder / "baselines.json").is_file() and folder == args.folders[0]:
            parser.error(f"{folder} has no baselines.json: run experiments/learners/run.py on its config first")
        if not folder.is_dir():
            parser.error(f"no results folder {folder}")
    text = compare(args.folders)
    if args.out:
        args.out.write_text(text)
    print(text, end="")
    return 0


if __name__ == "__main__":
    sys.exit(main())
