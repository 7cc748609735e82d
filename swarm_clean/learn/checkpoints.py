"""Checkpoints of a run and the stops that write them: what a resumed run continues from, exactly.

A checkpoint (``swarm_clean.runs.folder`` lays it out) holds every robot's SB3 zip (policy,
critic, optimiser) and ``state.pt``: the episodes done, env steps, wall time, timings, the
curriculum's and the imitation memories' states, and both global random generators' states, so a
resumed run replays no finished episode and skips none, bit for bit. ``EpisodeEnd`` keeps the run
as the last finished episode left it, for the checkpoint a Ctrl-C or SIGTERM writes at any moment
(the episode in flight, its update included, is never part of one); while it is written a second
signal is ignored. A checkpoint is written to a temporary folder and renamed once whole: a write
that fails (a full disk) removes its partial files and leaves the older checkpoints as they were.
"""

from __future__ import annotations

import contextlib
import errno
import io
import shutil
import signal
import threading
import warnings
from pathlib import Path

import numpy as np
import torch

from swarm_clean.core.memory import format_bytes
from swarm_clean.learn.config import TrainConfig
from swarm_clean.learn.learner import RobotLearner, create_learners
from swarm_clean.runs.folder import RunDir


def _rng_state() -> dict:
    """The global generators' states: torch's (initial weights, SB3's sampling) and numpy's (acting, minibatches)."""
    return {"torch_rng": torch.get_rng_state(), "numpy_rng": np.random.get_state()}


def _first_copies(learners: list[RobotLearner]) -> list[bool]:
    """Whether robot i's zip is its learner's first: only that one carries the held transitions (a shared
    learner's robots 1.. are never loaded, ``load_checkpoint``)."""
    return [learners.index(learner) == i for i, learner in enumerate(learners)]


def save_checkpoint(run: RunDir, learners: list[RobotLearner], state: dict) -> Path:
    """Writes the checkpoint of ``state``'s episode: the learners, the run state and the random generators' states."""
    def write(folder: Path) -> None:
        for i, (learner, first) in enumerate(zip(learners, _first_copies(learners))):
            learner.save(folder / f"robot_{i}.zip", held=first)
        torch.save({**state, **_rng_state()}, folder / "state.pt")

    return write_checkpoint(run, state["episodes_done"], write)


def write_checkpoint(run: RunDir, episodes_done: int, write) -> Path:
    """``run.write_checkpoint``, its partial files removed when ``write`` fails; a full disk is one line saying
    what to do."""
    def write_or_remove(folder: Path) -> None:
        try:
            write(folder)
        except BaseException:
            shutil.rmtree(folder, ignore_errors=True)
            raise

    try:
        return run.write_checkpoint(episodes_done, write_or_remove)
    except OSError as error:
        if error.errno not in (errno.ENOSPC, errno.EDQUOT):
            raise
        newest = run.latest_checkpoint()
        kept = (f"{newest.name} is intact" if newest is not None
                else "no earlier one was written (a resume begins at episode 1)")
        raise OSError(error.errno, f"no space left on the disk that holds {run.path} "
                      f"({format_bytes(shutil.disk_usage(run.path).free)} free): checkpoint "
                      f"{run.checkpoint_path(episodes_done).name} was not written (its partial files are removed); "
                      f"{kept}: free some space, then continue with swarm-clean train --out {run.path} --resume"
                      ) from None


class EpisodeEnd:
    """The run as the last finished episode left it: what a checkpoint written on Ctrl-C must hold.

    The random generators' states, the run state and every learner's zip (weights, optimiser, SB3's
    counters) are copied in memory, so a stop at any later moment -- inside the next episode, or in
    the middle of its update -- writes this episode end exactly. The copy costs a few milliseconds
    per learner and episode (``timings["snapshot"]`` in the summary).
    """

    def __init__(self, learners: list[RobotLearner], state: dict):
        self.state = {**state, "timings": dict(state["timings"]), **_rng_state()}
        zips, keys = {}, []
        for learner, first in zip(learners, _first_copies(learners)):  # a shared learner is copied once (twice
            key = (id(learner), first and bool(learner.pending()))  # when its first copy holds transitions)
            if key not in zips:
                buffer = io.BytesIO()
                learner.save(buffer, held=key[1])
                zips[key] = buffer.getvalue()
            keys.append(key)
        self.zips = [zips[key] for key in keys]

    def save(self, run: RunDir) -> Path | None:
        """Writes this episode end as a checkpoint; None when it is one already (or no episode is done)."""
        episodes_done = self.state["episodes_done"]
        if not episodes_done or run.latest_checkpoint() == run.checkpoint_path(episodes_done):
            return None

        def write(folder: Path) -> None:
            for i, data in enumerate(self.zips):
                (folder / f"robot_{i}.zip").write_bytes(data)
            torch.save(self.state, folder / "state.pt")

        return write_checkpoint(run, episodes_done, write)


@contextlib.contextmanager
def _signal_handlers(signums, handler):
    """``handler`` for the signals ``signums`` while the block runs (in the main thread; elsewhere
    Python cannot set handlers, and the block runs as it is), the previous handlers after."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {signum: signal.signal(signum, handler) for signum in signums}
    try:
        yield
    finally:
        for signum, old in previous.items():
            signal.signal(signum, old)


def _raise_interrupt(signum, frame):
    raise KeyboardInterrupt


def sigterm_as_interrupt():
    """SIGTERM raises KeyboardInterrupt (as Ctrl-C does) while training."""
    return _signal_handlers((signal.SIGTERM,), _raise_interrupt)


def signals_deferred():
    """Ctrl-C and SIGTERM do nothing while the block runs, so a second signal cannot cut short the
    checkpoint that the first one asked for; the run stops right after it.

    The handlers are swapped rather than the signals masked: a process-directed signal reaches
    whichever thread does not mask it (torch's, TensorBoard's), and Python then runs the handler
    in the main thread all the same.
    """
    return _signal_handlers((signal.SIGINT, signal.SIGTERM), lambda signum, frame: None)


def load_checkpoint(run: RunDir, checkpoint: Path, n_robots: int, *,
                    shared: bool = False) -> tuple[list[RobotLearner], dict]:
    """The learners (one entry per robot; ``shared``: robot 0's for all) and run state in ``checkpoint``.

    A ValueError says what is wrong with the checkpoint.
    """
    problem = run.checkpoint_problem(checkpoint, n_robots)
    if problem is None:
        try:
            state = torch.load(checkpoint / "state.pt", weights_only=False)
            if shared:
                return [RobotLearner.load(run.robot_checkpoint(0, checkpoint))] * n_robots, state
            return [RobotLearner.load(run.robot_checkpoint(i, checkpoint)) for i in range(n_robots)], state
        except Exception as error:  # SB3 and torch raise many types for a damaged or foreign file
            problem = f"it does not load ({type(error).__name__}: {error})"
    raise ValueError(f"checkpoint {checkpoint.name}: {problem}")


def starting_point(config: TrainConfig, run: RunDir, resume: bool) -> tuple[list[RobotLearner], dict]:
    """Learners and run state (episodes done, env steps, wall time, timings) to continue from.

    Resuming uses the newest checkpoint that loads, with a warning for each one skipped; a run
    that stopped before its first checkpoint starts again from episode 1. Reads only: nothing in
    the run folder changes here.
    """
    checkpoints = run.checkpoints() if resume else []
    for checkpoint in reversed(checkpoints):
        try:
            learners, state = load_checkpoint(run, checkpoint, config.robots, shared=config.sharing == "shared")
        except ValueError as error:
            warnings.warn(f"{run.path}: skipping {error}", stacklevel=4)
            continue
        torch.set_rng_state(state["torch_rng"])
        np.random.set_state(state["numpy_rng"])
        return learners, state
    if checkpoints:
        raise ValueError(f"{run.path}: no checkpoint loads ({', '.join(c.name for c in checkpoints)}); "
                         "start the run again with --overwrite")
    # SB3 draws initial weights and action samples from torch's global generator, and minibatch
    # order from numpy's: seeding both makes a run repeatable.
    torch.manual_seed(config.seed)
    np.random.seed(config.seed)
    state = dict(episodes_done=0, env_steps=0, wall_time=0.0, timings={})
    return create_learners(config), state
