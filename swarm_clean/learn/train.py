"""Training: ``train(config, out_dir)`` runs a whole ``TrainConfig`` and writes its run folder.

One stable-baselines3 PPO learner per robot (``learner``; one for the team with ``sharing:
shared``), the run folder as ``swarm_clean.runs.folder`` lays it out. The run goes round by
round: a round plays an episode in each of the ``n_envs`` arenas, all at the epsilon of its
first episode, with every robot learning (``loop.play_round``, in this process for K = 1, in
worker processes for K > 1) or, where the imitation schedule says, with the expert driving and
the actors cloning it (``imitation``). After each round come the metrics and TensorBoard
figures, the curriculum's evaluation when one is due (``curriculum``), and a checkpoint when
one is due (``checkpoints``).
"""

from __future__ import annotations

import shutil
import time
from pathlib import Path

import numpy as np
import threadpoolctl
import torch
from tqdm import tqdm

from swarm_clean.learn.acting import TeamActor
from swarm_clean.learn.checkpoints import (
    EpisodeEnd,
    save_checkpoint,
    signals_deferred,
    sigterm_as_interrupt,
    starting_point,
)
from swarm_clean.learn.config import TrainConfig
from swarm_clean.learn.curriculum import Curriculum
from swarm_clean.learn.imitation import ExpertMemory, check_memory, imitation_round
from swarm_clean.learn.learner import RobotLearner, distinct
from swarm_clean.learn.batched import BatchArenas
from swarm_clean.learn.loop import Arenas, LockstepArenas, Timings, evaluation_episode, play_round
from swarm_clean.learn.rollout import ArenaWorkers
from swarm_clean.runs.folder import RunDir
from swarm_clean.runs.report import episode_rows, plot_run, summarize


def train(config: TrainConfig, out_dir: str | Path, *, resume: bool = False, overwrite: bool = False,
          progress: bool = True) -> dict:
    """Trains one PPO learner per robot as ``config`` says, writing the run folder ``out_dir``.

    ``resume`` continues ``out_dir`` from its newest intact checkpoint up to ``config.episodes``
    in all, replaying no finished episode and skipping none; ``overwrite`` clears another run's
    files from ``out_dir`` first (without it such a folder is refused). Everything is checked
    before anything is written, a start that fails leaves the folder as it was, and the folder
    is locked while the run goes. Ctrl-C (KeyboardInterrupt) or SIGTERM saves a checkpoint of
    the finished episodes and the summary, then re-raises (a second signal while the checkpoint is
    written is ignored, so it cannot lose it). Uses one torch thread (the networks
    are small; runs go in parallel processes instead).

    Returns:
      The summary written to ``summary.json`` (see ``swarm_clean.runs.report.summarize``), plus
      ``run_dir`` and ``interrupted``.
    """
    run = RunDir(out_dir)
    created = not run.path.exists()
    try:
        with run.lock(), sigterm_as_interrupt():
            return _train(config, run, resume=resume, overwrite=overwrite, progress=progress)
    except BaseException:
        if created and not run.run_files():  # a start that failed: leave nothing behind
            shutil.rmtree(run.path, ignore_errors=True)
        raise


def _train(config: TrainConfig, run: RunDir, *, resume: bool, overwrite: bool, progress: bool) -> dict:
    learners, state = _open(config, run, resume=resume, overwrite=overwrite)
    curriculum = None
    if config.curriculum is not None:
        curriculum = Curriculum(config.curriculum, config.robots, config.seed, config.arena.tile_size)
        if state.get("curriculum"):
            curriculum.restore(state["curriculum"])
    timings = Timings(state["timings"])
    for i, learner in enumerate(distinct(learners)):  # a shared learner logs to robot 0's folder
        learner.set_tensorboard(run.tensorboard_dir(i))
    metrics = run.open_metrics()
    bar = tqdm(total=config.episodes, initial=state["episodes_done"], unit="ep", disable=not progress,
               dynamic_ncols=True)

    def show_step(step: int) -> None:
        if step % 200 == 0:
            bar.set_postfix_str(f"step {step}/{config.steps}")

    actor = TeamActor([learner.model.policy for learner in learners])
    memories = []
    if config.imitation is not None:
        memories = [ExpertMemory(**saved) for saved in state.get("imitation_memory", [])] or [
            ExpertMemory(config.imitation.memory) for _ in distinct(learners)]
    arenas = None
    interrupted = failed = False
    episode_end = None
    try:
        # Tiles: one batch (a curriculum's rooms change per episode: single envs); physics: K = 1 here, K > 1 workers.
        arenas = (BatchArenas(config, actor) if config.backend == "tiles" and curriculum is None
                  else LockstepArenas(config, actor) if config.n_envs == 1 or config.backend == "tiles"
                  else ArenaWorkers(config, config.n_envs, actor))
        started = time.perf_counter() - state["wall_time"]  # the workers' start-up (a few seconds, once) left out
        while state["episodes_done"] < config.episodes:
            with timings("total"):
                first = state["episodes_done"] + 1
                episodes = list(range(first, min(first + config.n_envs, config.episodes + 1)))
                rooms = [{} if curriculum is None else {"arena": curriculum.arena(episode)} for episode in episodes]
                round_stats, cloned = _play(config, arenas, learners, actor, memories, episodes, rooms, timings,
                                            on_step=show_step if config.steps >= 2000 else None)
                if cloned is not None:
                    state["imitation_memory"] = [memory.state() for memory in memories]
                wall_time = time.perf_counter() - started
                state.update(episodes_done=episodes[-1],
                             env_steps=state["env_steps"] + sum(stats["steps"] for stats in round_stats),
                             wall_time=wall_time, timings=timings.seconds)
            columns, last_columns = _curriculum_columns(curriculum, config, learners, episodes, state, timings)
            with timings("total"):
                for episode, stats in zip(episodes, round_stats):  # the evaluation goes with the round's last
                    rows = episode_rows(episode, stats, wall_time, cloned,
                                        last_columns if episode == episodes[-1] else columns)
                    metrics.write_episode(rows)
                    for learner, row in zip(distinct(learners), rows):  # shared: robot 0's row
                        learner.log_episode(episode, row)
            checkpoint_due = (any(e % config.checkpoint_every == 0 for e in episodes)
                              or episodes[-1] == config.episodes)
            if checkpoint_due:
                save_checkpoint(run, learners, state)
                episode_end = None  # the checkpoint is this episode end
            else:
                with timings("snapshot"):
                    episode_end = EpisodeEnd(learners, state)
            stats = round_stats[-1]
            bar.set_postfix(reward=f"{np.mean(stats['reward_per_robot']):.1f}",
                            tiles=sum(stats["cleaned_per_robot"]),
                            steps_s=f"{state['env_steps'] / max(wall_time, 1e-9):.0f}",
                            robot_steps_s=f"{state['env_steps'] * config.robots / max(wall_time, 1e-9):.0f}",
                            refresh=False)
            bar.update(len(episodes))
    except KeyboardInterrupt:
        interrupted = True
        # The checkpoint holds the run as the last finished episode left it, never a part of the
        # episode in flight, so a resume replays that episode exactly as an uninterrupted run would.
        if episode_end is not None:
            with signals_deferred():  # a second signal is ignored until the checkpoint is written
                episode_end.save(run)
        raise
    except BaseException:
        failed = True  # an error on its way out (a full disk): a summary that fails as well must not hide it
        raise
    finally:
        if arenas is not None:
            arenas.close()
        bar.close()
        metrics.close()
        for learner in distinct(learners):
            learner.close()
        try:
            held = sum(learner.pending() for learner in distinct(learners))
            summary = _write_summary(run, config, state, timings, curriculum, interrupted, held)
        except OSError:
            if not (failed or interrupted):
                raise
    summary["run_dir"] = str(run.path)
    return summary


def _open(config: TrainConfig, run: RunDir, *, resume: bool, overwrite: bool) -> tuple[list[RobotLearner], dict]:
    """The learners and run state to train from, the folder claimed and its config and metrics brought in line.

    Everything is checked before anything in the folder changes.
    """
    if resume and overwrite:
        raise ValueError("--resume continues the run in the folder and --overwrite clears it; give one of them")
    if resume:
        stored = TrainConfig.from_run(run)
        _check_resumable(config, stored, run.path)
    torch.set_num_threads(config.torch_threads)
    # The acting forward passes are small numpy matmuls: OpenBLAS's threads only wait on each other
    # there, and on a loaded machine that costs 100x (30 ms instead of 0.25 ms for 2 robots x 16 arenas).
    threadpoolctl.threadpool_limits(1, user_api="blas")
    learners, state = starting_point(config, run, resume)
    if config.imitation is not None:
        check_memory(config, learners)
    if config.episodes < state["episodes_done"]:
        raise ValueError(f"episodes={config.episodes} is fewer than the {state['episodes_done']} episodes "
                         f"{run.path} has done; episodes is the run's total, so give at least that")
    if not resume:
        run.claim(overwrite=overwrite)
    if not resume or stored != config:
        run.write_config(config)
    run.truncate_metrics(state["episodes_done"])
    return learners, state


def _check_resumable(config: TrainConfig, stored: TrainConfig, path: Path) -> None:
    changed = [key for key, value in config.to_dict().items()
               if key != "episodes" and stored.to_dict()[key] != value]
    if changed:
        raise ValueError(f"--resume: {changed} differ from {path / 'config.yaml'}; a resumed run may only "
                         "change 'episodes' (its total)")


def _play(config: TrainConfig, arenas: Arenas, learners: list[RobotLearner], actor: TeamActor,
          memories: list[ExpertMemory], episodes: list[int], rooms: list[dict], timings: Timings,
          on_step=None) -> tuple[list[dict], list[dict] | None]:
    """One round: ``episodes`` on their ``rooms`` (``config.make_env`` overrides), all at the epsilon of the first.

    A PPO round plays in ``arenas``; an imitation round (the expert drives) in envs built here.
    Returns each episode's ``task.stats()`` and, for an imitation round, each robot's cloning
    figures (else None).
    """
    imitating = config.imitation is not None and config.imitation.is_imitation_episode(episodes[0], config.seed)
    with timings("simulation"):
        if imitating:
            envs = [config.make_env(seed=config.episode_seed(episode), **room)
                    for episode, room in zip(episodes, rooms)]
        else:
            arenas.start(episodes, rooms)
    for learner in learners:
        learner.epsilon = 0.0 if config.epsilon is None else config.epsilon.value(episodes[0])
    if not imitating:
        return play_round(arenas, learners, actor, config.update_interval, timings, on_step,
                          update_min=config.update_min, update_threads=config.update_threads), None
    with timings("imitation"):
        round_stats, cloned = imitation_round(envs, learners, memories, config)
    for robot in range(config.robots):
        actor.sync(robot)
    return round_stats, cloned


def _curriculum_columns(curriculum: Curriculum | None, config: TrainConfig, learners: list[RobotLearner],
                        episodes: list[int], state: dict, timings: Timings) -> tuple[dict | None, dict | None]:
    """The curriculum's metrics columns of the round's episodes, and of its last one (with the evaluation, if due).

    An evaluation due at one of ``episodes`` runs here, records its success rate (which may
    unlock the next level) and stores the curriculum's state in ``state``.
    """
    if curriculum is None:
        return None, None
    progress = {"curriculum_level": curriculum.level}
    if not any(curriculum.due(episode) for episode in episodes):
        return progress, progress
    with timings("evaluation"):
        rate = curriculum.evaluate(lambda arena: evaluation_episode(config.make_env(seed=0, arena=arena), learners,
                                                                    curriculum.config.deterministic))
    unlocked = curriculum.record(episodes[-1], rate)
    state["curriculum"] = curriculum.state()
    return progress, {**progress, "success_rate": round(rate, 6), "unlocked": int(unlocked)}


def _write_summary(run: RunDir, config: TrainConfig, state: dict, timings: Timings, curriculum: Curriculum | None,
                   interrupted: bool, held: int = 0) -> dict:
    """Writes the run's summary (returned), its plots and the curriculum's record, from the metrics written so far.

    With ``update_min`` it says how many transitions the learners still hold for an update to come.
    """
    summary = summarize(run.read_metrics(), config.robots, wall_time=state["wall_time"], timings=timings.seconds)
    summary.update(name=config.name, interrupted=interrupted)
    if config.update_min:
        summary["transitions_held"] = held
    if curriculum is not None:
        summary["curriculum"] = {"level": curriculum.level, "unlock_episodes": curriculum.unlock_episodes(),
                                 "evaluations": len(curriculum.history),
                                 "last_success_rate": (curriculum.history[-1]["success_rate"]
                                                       if curriculum.history else None)}
    run.write_summary(summary)
    plot_run(run, config.robots)
    if curriculum is not None:
        curriculum.write(run.path)
    return summary
