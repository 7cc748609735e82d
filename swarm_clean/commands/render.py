"""swarm-clean render: films episodes of a team of policies as an MP4 or GIF (headless)."""

from __future__ import annotations

import time

from swarm_clean import render
from swarm_clean.commands.evaluate import POLICY_HELP, arena_from_args
from swarm_clean.evaluate import resolve_settings
from swarm_clean.policies.registry import load_team, team_requirements


def env_and_team(args):
    """The environment and the team of policies the flags describe (--config, or arena and team flags)."""
    if args.config is not None:
        given = [flag for flag, value in (("--robots", args.robots), ("--arena", args.arena),
                                          ("--dirt", args.dirt), ("--obstacles", args.obstacles))
                 if value is not None]
        if given:
            raise ValueError(f"--config sets the arena and the team; drop {', '.join(given)} or drop --config")
        from swarm_clean.runs import TrainConfig

        config = TrainConfig.from_yaml(args.config)
        settings = {"n_robots": config.robots, "observation": config.observation}
    else:
        if args.robots is not None and args.robots < 1:
            raise ValueError(f"--robots={args.robots} must be at least 1")
        settings = resolve_settings(args.policy, arena=arena_from_args(args, [args.policy]), n_robots=args.robots,
                                    max_steps=args.max_steps)
    team = load_team(args.policy, settings["n_robots"], deterministic=args.deterministic)
    action_mode, observation = team_requirements(team)
    if observation is not None and settings.get("observation", observation) != observation:
        raise ValueError(f"policy {args.policy!r} needs observation={observation!r}, "
                         f"but the {'config' if args.config else 'PPO run'} gives {settings['observation']!r}")
    overrides = {"action_mode": action_mode, **({"observation": observation} if observation else {})}
    if args.config is not None:
        steps = {"max_steps": args.max_steps} if args.max_steps is not None else {}
        return config.make_env(seed=args.seed, **overrides, **steps), team
    from swarm_clean.environment import make_env

    return make_env(**{**settings, **overrides}, seed=args.seed), team


def run(args) -> int:
    if args.max_steps is not None and args.max_steps < 1:
        raise ValueError(f"--max-steps={args.max_steps} must be at least 1")
    size = render.parse_size(args.size)
    env, team = env_and_team(args)
    start = time.perf_counter()
    recording = render.record(env, team, args.out, episodes=args.episodes, seed=args.seed, camera=args.camera,
                              size=size, fps=args.fps, speed=args.speed, progress=not args.quiet)
    elapsed = time.perf_counter() - start
    print(f"wrote {recording.path}: {recording.frames} frames, {recording.seconds:.1f} s at {args.fps} fps, "
          f"{size[0]}x{size[1]}, camera {args.camera} ({recording.frames / elapsed:.0f} frames/s)")
    for k, episode in enumerate(recording.episodes):
        stats = episode.stats
        print(f"episode {k + 1}: {episode.steps} steps, cleaned {stats['dirty_initial'] - stats['dirty_remaining']}"
              f"/{stats['dirty_initial']} dirty tiles, per robot {stats['cleaned_per_robot']}")
    return 0


def register(subparsers) -> None:
    parser = subparsers.add_parser("render", help="film episodes of a team as an MP4 or GIF (headless)",
                                   description="Plays episodes without learning and writes them to a video "
                                               "(MP4 or GIF by the file's extension) with an overlay of the "
                                               "step, the share of the dirt cleaned and the tiles per robot.")
    parser.add_argument("--policy", required=True, metavar="SPEC", help=POLICY_HELP)
    parser.add_argument("--config", metavar="FILE", help="a training config (YAML): its arena, team and episode "
                                                         "length; replaces --robots/--arena/--dirt/--obstacles")
    parser.add_argument("--robots", type=int, default=None, help="team size (default: the PPO run's, else 1)")
    parser.add_argument("--arena", default=None, help="ROWSxCOLS (default: the PPO run's, else 10x10)")
    parser.add_argument("--dirt", default=None,
                        help="reference | all | none | a count (8) | a fraction (0.3) | tiles 'ix,iy;ix,iy'")
    parser.add_argument("--obstacles", default=None, help="reference | none | a count | tiles 'ix,iy;ix,iy'")
    parser.add_argument("--max-steps", type=int, default=None,
                        help="steps per episode (default: the config's or PPO run's, else 1000)")
    parser.add_argument("--episodes", type=int, default=1, help="episodes, one after the other (default 1)")
    parser.add_argument("--seed", type=int, default=0,
                        help="env seed; episode k's policies get SEED+k, so episode 1 is evaluate's first "
                             "with the same --seed (default 0)")
    parser.add_argument("--deterministic", action="store_true",
                        help="learned policies take their most likely action instead of sampling")
    parser.add_argument("--out", required=True, metavar="FILE", help="video path ending in .mp4 or .gif")
    parser.add_argument("--camera", default="top", help="top (whole arena) or robot:K (behind robot K)")
    parser.add_argument("--size", default="640x480", help="frame size WIDTHxHEIGHT, even numbers (default 640x480)")
    parser.add_argument("--fps", type=int, default=30, help="video frames per second (default 30)")
    parser.add_argument("--speed", type=float, default=4.0,
                        help="simulated seconds per video second (default 4)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.set_defaults(run=run)
