"""swarm-clean render: films episodes of a team of policies as an MP4 or GIF (headless), or writes an
episode's HTML replay page."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from swarm_clean.analysis import render, replay
from swarm_clean.analysis.evaluate import load_fitted_team, resolve_settings
from swarm_clean.interfaces.commands._args import (
    add_arena_arguments,
    arena_from_args,
    check_output,
    given_arena_flags,
    integer,
    number,
    seed_argument,
)
from swarm_clean.interfaces.commands.evaluate import POLICY_HELP
from swarm_clean.maps import rooms


def env_and_team(args):
    """The environment and the team of policies the flags describe (--config, or arena and team flags)."""
    if args.config is not None:
        given = given_arena_flags(args) + (["--robots"] if args.robots is not None else [])
        if given:
            raise ValueError(f"--config sets the arena and the team; drop {', '.join(given)} or drop --config")
        from swarm_clean.learn.config import TrainConfig

        settings = TrainConfig.from_yaml(args.config).env_settings().replace(max_steps=args.max_steps)
    else:
        settings = resolve_settings(args.policy, n_robots=args.robots, max_steps=args.max_steps)
        settings = settings.replace(arena=arena_from_args(args, settings.arena))
    if args.room is not None:
        if given_arena_flags(args):
            raise ValueError(f"--room is the whole arena; drop {', '.join(given_arena_flags(args))} or drop --room")
        level, seed = args.room
        settings = settings.replace(arena=rooms.generate(level, seed, bases=settings.n_robots,
                                                         tile_size=settings.arena.tile_size))
    # Films, replays and the viewer play the MuJoCo physics, also for a run or config on backend 'tiles'.
    settings = settings.replace(backend="physics")
    settings, team = load_fitted_team(args.policy, settings, deterministic=args.deterministic)
    return settings.make_env(seed=args.seed), team


def room_argument(text: str) -> tuple[int, int]:
    """An argparse type: LEVEL:SEED, a generated room (``rooms.generate``)."""
    level, _, seed = text.partition(":")
    if not (level.isdigit() and seed.isdigit() and int(level) in rooms.LEVELS):
        raise argparse.ArgumentTypeError(f"{text!r} is not LEVEL:SEED with a level from {list(rooms.LEVELS)} "
                                         "and a whole-number seed, e.g. 2:5000")
    return int(level), int(seed)


OUTPUT_EXTENSIONS = render.VIDEO_EXTENSIONS + replay.PAGE_EXTENSIONS


def run(args) -> int:
    size = render.parse_size(args.size)
    check_output(args.out, "--out", OUTPUT_EXTENSIONS)
    if Path(args.out).suffix.lower() in replay.PAGE_EXTENSIONS:
        return write_replay(args)
    env, team = env_and_team(args)
    tints = None
    if args.attention:
        from swarm_clean.analysis.attention_maps import LiveAttention

        tints = LiveAttention(team)
        team = tints.policies
    start = time.perf_counter()
    try:
        recording = render.record(env, team, args.out, episodes=args.episodes, seed=args.seed, camera=args.camera,
                                  size=size, fps=args.fps, speed=args.speed, progress=not args.quiet, tints=tints)
    finally:
        if tints is not None:
            tints.close()
    elapsed = time.perf_counter() - start
    print(f"wrote {recording.path}: {recording.frames} frames, {recording.seconds:.1f} s at {args.fps} fps, "
          f"{size[0]}x{size[1]}, camera {args.camera} ({recording.frames / elapsed:.0f} frames/s)")
    for k, episode in enumerate(recording.episodes):
        stats = episode.stats
        print(f"episode {k + 1}: {episode.steps} steps, cleaned {stats['dirty_initial'] - stats['dirty_remaining']}"
              f"/{stats['dirty_initial']} dirty tiles, per robot {stats['cleaned_per_robot']}")
    return 0


def write_replay(args) -> int:
    """Plays the first episode and writes its HTML replay page to --out."""
    if args.episodes != 1:
        raise ValueError(f"--out={args.out!r}: a replay page holds one episode; drop --episodes={args.episodes}")
    if args.attention:
        raise ValueError(f"--out={args.out!r}: --attention tints videos only; drop it or write an .mp4 or .gif")
    env, team = env_and_team(args)
    record = replay.write_episode(env, team, args.out, seed=args.seed, title=args.policy)
    print(replay.describe(record, args.out))
    return 0


def add_team_arguments(parser: argparse.ArgumentParser, verb: str) -> None:
    """The team and floor a command plays (what ``env_and_team`` reads): --policy, --config, --robots, the
    arena flags, --room, --max-steps and --episodes; ``verb`` says in --room's help what it does there."""
    parser.add_argument("--policy", required=True, metavar="SPEC", help=POLICY_HELP)
    parser.add_argument("--config", metavar="FILE", help="a training config (YAML): its arena, team and episode "
                                                         "length; replaces --robots and the arena flags")
    parser.add_argument("--robots", type=integer(1), default=None, help="team size (default: the PPO run's, else 1)")
    add_arena_arguments(parser, default="the PPO run's, else the reference 10x10 floor")
    parser.add_argument("--room", type=room_argument, metavar="LEVEL:SEED",
                        help=f"{verb} on the generated room rooms.generate(LEVEL, SEED), one base per robot "
                             "(replaces the arena flags; e.g. a held-out vacuum room 2:5000)")
    parser.add_argument("--max-steps", type=integer(1), default=None,
                        help="steps per episode (default: the config's or PPO run's, else 1000)")
    parser.add_argument("--episodes", type=integer(1), default=1, help="episodes, one after the other (default 1)")


def register(subparsers) -> None:
    parser = subparsers.add_parser("render", help="film episodes of a team as an MP4 or GIF (headless), or write "
                                                  "an HTML replay page",
                                   description="Plays episodes without learning and writes them to a video "
                                               "(MP4 or GIF by the file's extension) with an overlay of the "
                                               "step, the share of the dirt cleaned and the tiles per robot, "
                                               "or (.html) one episode's replay page: a self-contained file to "
                                               "scrub through in a browser, offline.")
    add_team_arguments(parser, "film")
    seed_argument(parser, default=0,
                        help="env seed; episode k's policies get SEED+k, so episode 1 is evaluate's first "
                             "with the same --seed (default 0)")
    parser.add_argument("--deterministic", action="store_true",
                        help="learned policies take their most likely action instead of sampling")
    parser.add_argument("--out", required=True, metavar="FILE", help="video path ending in .mp4 or .gif, or a replay page "
                                                                   "ending in .html (one episode; the video flags "
                                                                   "--camera, --size, --fps, --speed do not apply)")
    parser.add_argument("--camera", default="top", help="top (whole arena) or robot:K (behind robot K)")
    parser.add_argument("--size", default="640x480", help="frame size WIDTHxHEIGHT, even numbers (default 640x480)")
    parser.add_argument("--fps", type=integer(1, 120), default=30, help="video frames per second (default 30)")
    parser.add_argument("--speed", type=number(0, above=True), default=4.0,
                        help="simulated seconds per video second (default 4)")
    parser.add_argument("--attention", action="store_true",
                        help="tint each robot's patch tiles by its attention to them (last block, heads averaged), "
                             "in its colour; needs PPO robots trained with ppo.policy relational")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.set_defaults(run=run)
