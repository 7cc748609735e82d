"""swarm-clean runs check DIR: verifies a training run folder and says what is wrong with it."""

from __future__ import annotations

import sys

from swarm_clean.learn.config import TrainConfig
from swarm_clean.runs.folder import LOCK_FILE, RunDir


def check_run(path) -> tuple[list[str], list[str]]:
    """(problems, notes) of the run folder ``path``: config, metrics rows against checkpoints, every checkpoint."""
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
    return problems, notes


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
    check = sub.add_parser("check", help="verify a run folder: config, metrics rows, every checkpoint loadable",
                           description="Exit 0 when the run folder is sound, 1 with one line per problem.")
    check.add_argument("dir", metavar="DIR", help="the run folder (the --out of swarm-clean train)")
    check.set_defaults(run=run_check)
