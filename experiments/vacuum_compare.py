"""Trained vacuum variants on the same held-out rooms: their figures, and which differences exceed the spread.

Each ``--eval LABEL=DIR`` is a vacuum_eval.py ``--out`` folder; its "ppo" rows (greedy, pooled
over seeds) are renamed LABEL, and the planner rows of the first folder that has them are kept
as the reference. For every level and figure the table gives each variant's mean ± std over its
episodes (seeds × rooms) and its per-seed means; whether the difference is *beyond the spread*
is judged on the per-seed means by the project's one rule (``swarm_clean.analysis.spread``: Welch's test,
p < 0.05, with twice the standard error beside it), and the seeds *separate* when every seed of
one variant is above every seed of the other. For the yes/no figures (success, returned, depleted) it adds
Fisher's exact test on the pooled counts, which treats every episode as independent and so
ignores that the rooms of one seed share one trained network: a rough guide with 2 seeds, no more.

    python experiments/vacuum_compare.py --eval "imitation + PPO=experiments/results/vacuum/eval" \\
        --eval "imitation only=experiments/results/vacuum/imitation_only/eval" \\
        --out experiments/results/vacuum/imitation_only
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from pathlib import Path

import numpy as np
from scipy.stats import fisher_exact

sys.path.insert(0, str(Path(__file__).resolve().parent))

from vacuum_eval import FIGURES, read_row, summarise, table  # noqa: E402
from vacuum_figures import held_out_figure  # noqa: E402

from swarm_clean.analysis import spread  # noqa: E402


def labelled_rows(evals: list[tuple[str, Path]]) -> list[dict]:
    """Every folder's "ppo" rows renamed to its label, and the planner rows of the first folder that has them."""
    rows, planners_seen = [], False
    for label, folder in evals:
        found = [read_row(row) for row in csv.DictReader(open(folder / "episodes.csv", newline=""))]
        rows += [{**row, "policy": label} for row in found if row["policy"] == "ppo"]
        planners = [row for row in found if row["policy"] not in ("ppo", "ppo-sampled")]
        if planners and not planners_seen:
            rows += planners
            planners_seen = True
    return rows


BINARY = ("success", "returned", "depleted")


def seed_means(rows: list[dict], policy: str, level: int, figure: str) -> dict[str, float]:
    """{run: mean of ``figure``} over the rows of ``policy`` on ``level``."""
    runs = sorted({r["run"] for r in rows if r["policy"] == policy and r["level"] == level})
    return {run: float(np.mean([r[figure] for r in rows if r["policy"] == policy and r["level"] == level
                                and r["run"] == run])) for run in runs}


def differences(rows: list[dict], first: str, second: str) -> list[dict]:
    """Per level and figure: both variants' mean, std and seed means, their difference, set against the
    spread of the seed means (``spread.difference``; None with one seed a side)."""
    out = []
    for level in sorted({r["level"] for r in rows if r["policy"] in (first, second)}):
        values = {p: [r for r in rows if r["policy"] == p and r["level"] == level] for p in (first, second)}
        if not all(values.values()):
            continue
        for figure in (f for f in FIGURES if all(f in r for v in values.values() for r in v)):
            stats = {p: (float(np.mean([r[figure] for r in v])), float(np.std([r[figure] for r in v])))
                     for p, v in values.items()}
            seeds = {p: seed_means(rows, p, level, figure) for p in (first, second)}
            (m1, s1), (m2, s2) = stats[first], stats[second]
            low, high = sorted((seeds[first].values(), seeds[second].values()), key=lambda v: np.mean(list(v)))
            counts = [[int(sum(r[figure] for r in v)), int(len(v) - sum(r[figure] for r in v))]
                      for v in values.values()]
            judged = spread.difference(spread.summary(list(seeds[second].values())),
                                       spread.summary(list(seeds[first].values())))
            out.append({"level": int(level), "figure": figure, first: [round(m1, 4), round(s1, 4)],
                        second: [round(m2, 4), round(s2, 4)], f"{first} seeds": seeds[first],
                        f"{second} seeds": seeds[second], "difference": round(m2 - m1, 4),
                        "two_se": round(judged["two_se"], 4), "exceeds_spread": judged["beyond_spread"],
                        "welch_p": None if judged["welch_p"] is None else round(judged["welch_p"], 4),
                        "seeds_separate": bool(max(low) < min(high)),
                        "fisher_p": round(float(fisher_exact(counts)[1]), 4) if figure in BINARY else None})
    return out


def format_value(figure: str, value: float) -> str:
    """A figure's value as the tables print it."""
    if figure in ("success", "returned", "robots_returned", "depleted", "clean", "coverage"):
        return f"{value:.0%}"
    return f"{value:.2f}" if figure == "battery_left" else f"{value:.1f}"


def differences_table(found: list[dict], first: str, second: str) -> str:
    """A markdown table of ``differences``."""
    lines = [f"| level | figure | {first} (per seed) | {second} (per seed) | difference | 2 × s.e. (seeds) "
             "| beyond the spread | Welch p | seeds separate | Fisher p (episodes pooled) |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for d in found:
        cells = []
        for p in (first, second):
            mean, std = d[p]
            per_seed = ", ".join(format_value(d["figure"], v) for v in d[f"{p} seeds"].values())
            cells.append(f"{format_value(d['figure'], mean)} ± {format_value(d['figure'], std)} ({per_seed})")
        sign = "+" if d["difference"] >= 0 else "−"
        fisher = "–" if d["fisher_p"] is None else f"{d['fisher_p']:.3f}"
        lines.append(f"| {d['level']} | {d['figure']} | {cells[0]} | {cells[1]} | "
                     f"{sign}{format_value(d['figure'], abs(d['difference']))} | "
                     f"{format_value(d['figure'], d['two_se'])} | {spread.VERDICT[d['exceeds_spread']]} | "
                     f"{spread.format_p(d['welch_p'])} | {'yes' if d['seeds_separate'] else 'no'} | {fisher} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--eval", action="append", required=True, metavar="LABEL=DIR",
                        help="a vacuum_eval.py --out folder and the name of its PPO variant (repeatable, at least 2)")
    parser.add_argument("--out", type=Path, required=True, help="folder for compare.md, compare.json, held_out.png")
    parser.add_argument("--figure-name", default="held_out.png", help="file name of the held-out figure")
    args = parser.parse_args(argv)
    evals = []
    for item in args.eval:
        label, sep, folder = item.partition("=")
        if not sep or not label or not (Path(folder) / "episodes.csv").is_file():
            parser.error(f"--eval {item!r} must be LABEL=DIR with DIR/episodes.csv")
        evals.append((label, Path(folder)))
    if len(evals) < 2:
        parser.error("--eval must be given at least twice")
    rows = labelled_rows(evals)
    summary = summarise(rows)
    first, second = evals[0][0], evals[1][0]
    found = differences(rows, first, second)
    args.out.mkdir(parents=True, exist_ok=True)
    text = table(summary) + "\n\n" + differences_table(found, first, second) + "\n"
    (args.out / "compare.md").write_text(text)
    (args.out / "compare.json").write_text(json.dumps({"summary": summary, "differences": found}, indent=2) + "\n")
    print(text)
    print(held_out_figure(summary, args.out, args.figure_name))
    return 0


if __name__ == "__main__":
    sys.exit(main())
