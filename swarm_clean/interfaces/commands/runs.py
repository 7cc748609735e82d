"""swarm-clean runs check DIR: verifies a training run folder and says what is wrong with it.

Besides the config, the metrics rows and every checkpoint, it checks that summary.json says what
metrics.csv gives (``summarize`` again; wall-time figures aside) and that evaluation.json's means
and stds recompute from its per-episode values and its checkpoint is the folder's, byte for byte.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

from swarm_clean.learn.config import TrainConfig
from swarm_clean.runs.folder import LOCK_FILE, RunDir

EVALUATION_FILE = "evaluation.json"
WALL_TIME_KEYS = ("wall_time_s", "steps_per_second", "time_s", "cpu_s")  # differ on every machine, not audited


def check_run(path) -> tuple[list[str], list[str]]:
    """(problems, notes) of the run folder ``path``: config, metrics rows against checkpoints, every checkpoint,
    summary.json against metrics.csv, evaluation.json against its episodes and the checkpoints."""
    from swarm_clean.learn.checkpoints import load_checkpoint

    run = RunDir(path)
    if not run.path.is_dir():
        raise ValueError(f"{run.path} is not a folder")
    problems, notes = [], []
    try:
        config = TrainConfig.from_run(run)
    except ValueError as error:
        return [f"config: {error}"], notes
    notes.append(f"config: {config.robots} robot(s), {config.episodes} episodes of {config.steps} steps")
    try:
        rows = run.read_metrics()
    except ValueError as error:
        problems.append(f"metrics: {error}")
        rows = []
    episodes = sorted({row["episode"] for row in rows})
    if episodes != list(range(1, len(episodes) + 1)):
        problems.append(f"metrics: episodes are not 1..{len(episodes)} in order without gaps")
    per_episode = {e: sum(1 for row in rows if row["episode"] == e) for e in episodes}
    uneven = [e for e, n in per_episode.items() if n != config.robots]
    if uneven:
        problems.append(f"metrics: episode(s) {uneven[:5]} do not have one row per robot ({config.robots})")
    intact = []
    for checkpoint in run.checkpoints():
        try:
            load_checkpoint(run, checkpoint, config.robots)
        except ValueError as error:
            problems.append(str(error))
        else:
            intact.append(RunDir.checkpoint_episodes(checkpoint))
    done = max(intact, default=0)
    if not run.checkpoints():
        notes.append("checkpoints: none yet (a resume starts from episode 1)")
    elif intact:
        notes.append(f"checkpoints: newest intact after episode {done}")
    last_row = episodes[-1] if episodes else 0
    if last_row < done:
        problems.append(f"metrics: rows end at episode {last_row} but the checkpoint is after episode {done}")
    elif last_row > done:
        notes.append(f"metrics: episodes {done + 1}..{last_row} come after the checkpoint; a resume reruns them")
    if (run.path / LOCK_FILE).is_file() and (run.path / LOCK_FILE).read_text().strip():
        notes.append(f"lock: {(run.path / LOCK_FILE).read_text().strip()} may be training it now")
    if rows and run.summary_path.is_file():
        problems += summary_problems(run, rows, config.robots)
    if (run.path / EVALUATION_FILE).is_file():
        evaluation_problems, evaluation_notes = check_evaluation(run)
        problems += evaluation_problems
        notes += evaluation_notes
    return problems, notes


def summary_problems(run: RunDir, rows: list[dict], n_robots: int) -> list[str]:
    """Where summary.json differs from what ``summarize`` makes of metrics.csv's ``rows``, one line each."""
    from swarm_clean.runs.report import summarize

    try:
        stored = json.loads(run.summary_path.read_text())
    except (OSError, ValueError) as error:
        return [f"summary.json does not read as JSON ({error})"]
    if not isinstance(stored, dict):
        return ["summary.json is not a JSON object; train --resume writes it again"]
    recomputed = summarize(rows, n_robots, wall_time=0.0)
    if stored.get("episodes") != recomputed["episodes"]:  # then every mean differs too: one line says it
        return [f"summary.json covers {stored.get('episodes')} episode(s), metrics.csv holds {recomputed['episodes']}"]
    return [f"summary.json says {key} = {given}, metrics.csv gives {value}"
            for key, value in _leaves(recomputed) if key.split(".")[0] not in WALL_TIME_KEYS
            and not _agrees(given := _lookup(stored, key), value)]


def check_evaluation(run: RunDir) -> tuple[list[str], list[str]]:
    """(problems, notes) of the folder's evaluation.json: each policy's means against its episodes, and
    each checkpoint it names against the folder's files."""
    from swarm_clean.analysis.evaluate import audit_problems

    path = run.path / EVALUATION_FILE
    try:
        stored = json.loads(path.read_text())
    except (OSError, ValueError) as error:
        return [f"{EVALUATION_FILE} does not read as JSON ({error})"], []
    # the demo and run_all.py keep the full entries under "policies"; --json writes them at the top
    entries = stored.get("policies", stored) if isinstance(stored, dict) else {}
    entries = {name: entry for name, entry in (entries.items() if isinstance(entries, dict) else ())
               if isinstance(entry, dict) and "team" in entry}
    unaudited = [name for name, entry in entries.items() if "episodes" not in entry]
    if not entries or unaudited:
        return [], [f"{EVALUATION_FILE}: written before evaluations kept their per-episode values, so it cannot "
                    f"be audited; rewrite it: remove it, then python experiments/run_all.py --report {run.path} "
                    f"--evaluate (or swarm-clean evaluate --policy ppo:{run.path} --json FILE)"]
    problems = []
    for name, entry in entries.items():
        try:
            problems += [f"{EVALUATION_FILE}: {name}: {problem}" for problem in audit_problems(entry)]
        except (KeyError, IndexError, TypeError, AttributeError) as error:
            problems.append(f"{EVALUATION_FILE}: {name}: malformed per-episode values ({type(error).__name__}: {error})")
        checkpoint = entry.get("checkpoint")
        if isinstance(checkpoint, dict):
            folder = run.checkpoints_dir / Path(str(checkpoint.get("path"))).name
            if not folder.is_dir():
                problems.append(f"{EVALUATION_FILE}: {name}: its checkpoint {checkpoint.get('path')} is not in "
                                f"{run.checkpoints_dir}")
            elif _sha256_or_error(folder) != checkpoint.get("sha256"):
                problems.append(f"{EVALUATION_FILE}: {name}: {folder.name}'s files changed after the evaluation "
                                "(sha256 differs); evaluate it again")
    notes = [] if problems else [f"{EVALUATION_FILE}: {len(entries)} policy entr{'y' if len(entries) == 1 else 'ies'}"
                                 " recompute from their episodes"]
    return problems, notes


def _leaves(tree, prefix: str = "") -> list[tuple[str, object]]:
    """(dotted key, value) of every number or None in a summary (list items by index)."""
    items = tree.items() if isinstance(tree, dict) else enumerate(tree) if isinstance(tree, list) else None
    if items is None:
        return [(prefix, tree)]
    return [leaf for key, value in items for leaf in _leaves(value, f"{prefix}.{key}" if prefix else str(key))]


def _sha256_or_error(folder: Path) -> str:
    """The checkpoint's hash, or why it has none (a file gone: the checkpoint checks name it)."""
    from swarm_clean.analysis.evaluate import checkpoint_sha256

    try:
        return checkpoint_sha256(folder)
    except OSError as error:
        return f"unreadable ({error})"


def _lookup(tree, key: str):
    """The value at a dotted ``_leaves`` key of ``tree``, or "missing"."""
    for part in key.split("."):
        try:
            tree = tree[int(part)] if isinstance(tree, list) else tree[part]
        except (KeyError, IndexError, TypeError, ValueError):
            return "missing"
    return tree


def _agrees(given, value) -> bool:
    """Equal, numbers allowing float rounding (metrics.csv keeps rewards to 6 decimals)."""
    if isinstance(value, (int, float)) and isinstance(given, (int, float)):
        return math.isclose(given, value, rel_tol=1e-6, abs_tol=1e-6)
    return given == value


def run_check(args) -> int:
    problems, notes = check_run(args.dir)
    for note in notes:
        print(note)
    for problem in problems:
        print(f"problem: {problem}", file=sys.stderr)
    print(f"{args.dir}: {'ok' if not problems else f'{len(problems)} problem(s)'}")
    return 1 if problems else 0


def register(subparsers) -> None:
    parser = subparsers.add_parser("runs", help="inspect training run folders")
    sub = parser.add_subparsers(dest="action", metavar="ACTION", required=True)
    check = sub.add_parser("check", help="verify a run folder: config, metrics rows, every checkpoint loadable, "
                           "summary.json and evaluation.json agree with them",
                           description="Exit 0 when the run folder is sound, 1 with one line per problem.")
    check.add_argument("dir", metavar="DIR", help="the run folder (the --out of swarm-clean train)")
    check.set_defaults(run=run_check)
