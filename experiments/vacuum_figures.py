"""Figures of the reduced-scale vacuum runs: the curriculum of every seed, and held-out figures per level.

    python experiments/vacuum_figures.py --runs experiments/results/vacuum/seed_11 experiments/results/vacuum/seed_12 \\
        --eval experiments/results/vacuum/eval --out experiments/results/vacuum

Writes ``curriculum_seeds.png`` (from each run's metrics.csv: the level each episode was drawn
from and the held-out success rate at each check) and ``held_out.png`` (from vacuum_eval.py's
summary.json: success, clean share and battery left per level, mean ± std, PPO against the
+return planners).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from swarm_clean.runs.folder import RunDir


def curriculum_figure(runs: list[Path], out: Path) -> Path:
    """Level and held-out success rate against episode, one colour per run."""
    fig = Figure(figsize=(8, 4.2))
    rate_axes = fig.add_subplot()
    level_axes = rate_axes.twinx()
    for k, run in enumerate(runs):
        first = {}
        for row in RunDir(run).read_metrics():
            first.setdefault(row["episode"], row)
        episodes = sorted(first)
        checked = [e for e in episodes if first[e]["success_rate"] is not None]
        colour = f"C{k}"
        rate_axes.plot(checked, [first[e]["success_rate"] for e in checked], "o-", ms=3, color=colour,
                       label=f"{run.name}: held-out success")
        level_axes.step(episodes, [first[e]["curriculum_level"] for e in episodes], where="post", color=colour,
                        ls="--", alpha=0.7)
        for e in episodes:
            if first[e]["unlocked"]:
                rate_axes.axvline(e, color=colour, alpha=0.3)
    rate_axes.set_xlabel("episode")
    rate_axes.set_ylabel("held-out success rate (4 rooms)")
    rate_axes.set_ylim(-0.05, 1.05)
    level_axes.set_ylabel("level (dashed); unlocks: vertical lines")
    level_axes.set_yticks(range(0, 5))
    rate_axes.legend(loc="lower right", fontsize=8)
    rate_axes.grid(alpha=0.3)
    path = out / "curriculum_seeds.png"
    fig.savefig(path, dpi=100, bbox_inches="tight")
    return path


def held_out_figure(summary: dict, out: Path, name: str = "held_out.png") -> Path:
    """Bars per level: success, clean share, battery left (mean ± std) for each policy, saved as ``out/name``."""
    figures = (("success", "success (returned, ≥ 80 % clean)"), ("clean", "share of the dirt cleaned"),
               ("battery_left", "battery left"))
    policies = list(summary)
    levels = sorted({level for entry in summary.values() for level in entry}, key=int)
    fig = Figure(figsize=(11, 3.6))
    width = 0.8 / len(policies)
    for i, (figure, title) in enumerate(figures):
        axes = fig.add_subplot(1, len(figures), i + 1)
        for k, policy in enumerate(policies):
            x = np.arange(len(levels)) + (k - (len(policies) - 1) / 2) * width
            means = [summary[policy].get(level, {figure: [np.nan, 0]})[figure][0] for level in levels]
            stds = [summary[policy].get(level, {figure: [np.nan, 0]})[figure][1] for level in levels]
            axes.bar(x, means, width, yerr=stds, capsize=2, label=policy, color=f"C{k}")
        axes.set_xticks(range(len(levels)), [f"level {level}" for level in levels])
        axes.set_ylim(0, 1.15)
        axes.set_title(title, fontsize=10)
        axes.grid(alpha=0.3, axis="y")
    fig.axes[0].legend(fontsize=7, loc="lower left")
    path = out / name
    fig.savefig(path, dpi=100, bbox_inches="tight")
    return path


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", nargs="+", type=Path, required=True)
    parser.add_argument("--eval", type=Path, help="vacuum_eval.py's --out folder (without it, no held_out.png)")
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args(argv)
    print(curriculum_figure(args.runs, args.out))
    if args.eval is not None:
        print(held_out_figure(json.loads((args.eval / "summary.json").read_text()), args.out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
