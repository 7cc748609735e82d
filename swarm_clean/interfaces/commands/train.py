"""swarm-clean train: independent PPO per robot (swarm_clean.learn.train), from a YAML config and flags."""

from __future__ import annotations

import dataclasses
import shlex
import sys
import time
from pathlib import Path

from swarm_clean.interfaces.cli import interrupted
from swarm_clean.interfaces.commands._args import (
    add_arena_arguments,
    add_backend_argument,
    add_marks_arguments,
    arena_changes,
    check_output,
    integer,
    marks_from_args,
    seed_argument,
)
from swarm_clean.learn.config import UPDATE_HELP, TrainConfig, parse_update
from swarm_clean.runs.folder import RunDir

VIDEO_SUFFIXES = (".mp4", ".gif")


def resolve_config(args) -> TrainConfig:
    """The config the flags describe: --config (or, with --resume, the run's own), then each flag given."""
    if args.config:
        config = TrainConfig.from_yaml(args.config)
    elif args.resume:
        config = TrainConfig.from_run(args.out)
    else:
        config = TrainConfig()
    changes = {}
    if args.robots is not None:
        changes["robots"] = args.robots
    if args.steps is not None:
        changes["steps"] = args.steps
    if args.episodes is not None:
        changes["episodes"] = args.episodes
    if args.seed is not None:
        changes["seed"] = args.seed
    if args.envs is not None:
        changes["n_envs"] = args.envs
    if args.backend is not None:
        changes["backend"] = args.backend
    if args.update is not None:
        try:
            changes["update"] = parse_update(args.update)
        except ValueError:
            raise ValueError(f"--update={args.update!r}: use {UPDATE_HELP}") from None
    arena = arena_changes(args)
    if arena:
        changes["arena"] = dataclasses.replace(config.arena, **arena)
    marks = marks_from_args(args, config.marks)
    if marks != config.marks:
        changes["marks"] = marks
    return dataclasses.replace(config, **changes) if changes else config


def default_out(config: TrainConfig) -> Path:
    """runs/<name>-<UTC time> for a run started without --out."""
    return Path("runs") / f"{config.name}-{time.strftime('%Y%m%d-%H%M%S', time.gmtime())}"


def run(args) -> int:
    if args.resume and not args.out:
        raise ValueError("--resume needs --out DIR, the run folder to continue")
    if args.resume and args.overwrite:
        raise ValueError("--resume continues the run in --out and --overwrite clears it; give one of them")
    if args.video and Path(args.video).suffix.lower() not in VIDEO_SUFFIXES:
        raise ValueError(f"--video={args.video!r} must end in .mp4 or .gif")
    config = resolve_config(args)
    out = Path(args.out) if args.out else default_out(config)
    if args.dry_run:
        print(f"# swarm-clean train --dry-run: would {'resume' if args.resume else 'write'} {out}")
        print(config.to_yaml(), end="")
        return 0
    if args.video:
        check_output(args.video, "--video", VIDEO_SUFFIXES)
    try:  # a Ctrl-C or SIGTERM from here on (torch's import included) says what was saved and what goes on
        from swarm_clean.learn.train import train  # torch and SB3 load only when training

        print(f"training {config.robots} robot(s) on {config.arena.cols}x{config.arena.rows}, {config.steps} steps "
              f"x {config.episodes} episodes, update {config.update} -> {out}", file=sys.stderr)
        summary = train(config, out, resume=args.resume, overwrite=args.overwrite, progress=not args.quiet)
    except (KeyboardInterrupt, ImportError) as error:
        if not interrupted(error):
            raise
        print(interrupted_advice(out, args.command_line), file=sys.stderr)
        return 130
    team = summary["team"]
    print(f"done: {summary['episodes']} episodes, {summary['env_steps']} env steps in {summary['wall_time_s']} s "
          f"({summary['steps_per_second']} steps/s); last {summary['last_episodes_averaged']} episode(s): team "
          f"reward {team['mean_reward']:.1f}, tiles cleaned {team['mean_tiles_cleaned']:.1f}; see {out}/summary.json")
    if args.video:
        film_evaluation_episode(out, Path(args.video), args.video_seed)
    return 0


def interrupted_advice(out: Path, command_line: list[str]) -> str:
    """What an interrupted ``swarm-clean train`` kept in ``out``, and the command that goes on from there.

    ``command_line``: the arguments the run was started with, to start it again when nothing was kept.
    """
    run = RunDir(out)
    if not run.holds_run():
        return (f"interrupted before the run began: nothing was saved in {out}; start it again with "
                f"{shlex.join(['swarm-clean', *command_line])}")
    checkpoint = run.latest_checkpoint()
    if checkpoint is None:
        return (f"interrupted before the first episode ended: {out} holds the run's config and no episode; "
                f"start it with swarm-clean train --out {out} --resume (it begins at episode 1)")
    return (f"interrupted: episodes 1-{RunDir.checkpoint_episodes(checkpoint)} are saved in {out}; continue with "
            f"swarm-clean train --out {out} --resume")


def film_evaluation_episode(run_dir: Path, video: Path, seed: int) -> None:
    """Films one episode of the trained team (no learning) on ``seed``, with the floor and coverage PNGs."""
    from swarm_clean.analysis import render
    from swarm_clean.learn.trained import load_run

    trained = load_run(run_dir)
    env = trained.config.make_env(seed=seed, backend="physics")  # filmed in MuJoCo, whatever the run trained on
    recording = render.record(env, trained.policies, video, seed=seed, progress=True)
    pictures = render.save_episode_pictures(env, video.parent)
    print(f"video of an evaluation episode (seed {seed}): {recording.path} ({recording.frames} frames); "
          f"{pictures['floor']}, {pictures['coverage']}", file=sys.stderr)


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "train", help="train one PPO learner per robot",
        description="Train independent PPO learners, one per robot. Without --config the defaults are the "
                    "reference's run 1 (1 robot, 10x10, 1000 steps x 300 episodes, episodic updates); "
                    "flags override the config.")
    parser.add_argument("--config", help="YAML TrainConfig (see experiments/*.yaml)")
    parser.add_argument("--robots", type=integer(1), help="number of e-pucks")
    add_arena_arguments(parser, default="the config's")
    parser.add_argument("--steps", type=integer(1), help="env steps per episode")
    parser.add_argument("--episodes", type=integer(1), help="episodes in the run, in total (a resumed run does what is left)")
    parser.add_argument("--update", help=f"update schedule: {UPDATE_HELP}")
    add_marks_arguments(parser, default="the config's")
    add_backend_argument(parser, default="the config's, else physics")
    parser.add_argument("--envs", type=integer(1, 64), metavar="K",
                        help="arenas per learner (n_envs): K episodes at once, each in its own worker process "
                             "between updates, each update on all K")
    parser.add_argument("--out", help="run folder (default runs/<name>-<time>)")
    parser.add_argument("--resume", action="store_true",
                        help="continue the run in --out from its newest intact checkpoint")
    parser.add_argument("--overwrite", action="store_true",
                        help="clear the run files (config, metrics, checkpoints, …) already in --out, then start")
    seed_argument(parser, help="seed of the run (weights, start poses, sensor noise)")
    parser.add_argument("--dry-run", action="store_true", help="print the resolved config and exit")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.add_argument("--video", metavar="FILE",
                        help="at the end, film one evaluation episode (MP4 or GIF) and write floor.png and "
                             "coverage.png beside it (training itself never renders)")
    seed_argument(parser, "--video-seed", default=5000,
                        help="env seed of the filmed episode (default 5000, never a training seed)")
    parser.set_defaults(run=run)
