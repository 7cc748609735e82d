"""swarm-clean evaluate: runs one or more teams on the same seeds, prints a table, writes JSON/CSV/plot."""

from __future__ import annotations

import dataclasses
from pathlib import Path

from swarm_clean.arena import ArenaSpec, arena_changes
from swarm_clean.evaluate import compare, format_table, plot_progress, write_csv, write_json
from swarm_clean.policies.registry import team_defaults

POLICY_HELP = ("a built-in (random, braitenberg, grassfire, boustrophedon, cep), module:Class, path/to/file.py:Class, "
               "ppo:RUN_DIR, or a team 0=ppo:runs/x,1=grassfire")


def add_evaluation_arguments(parser) -> None:
    """The flags shared by ``evaluate`` and ``compare`` (all but the policies)."""
    parser.add_argument("--robots", type=int, default=None,
                        help="team size (default: the PPO run's, else 1)")
    parser.add_argument("--arena", default=None, help="ROWSxCOLS (default: the PPO run's, else 10x10)")
    parser.add_argument("--dirt", default=None,
                        help="reference | all | none | a count (8) | a fraction (0.3) | tiles 'ix,iy;ix,iy' "
                             "(default: the PPO run's, else reference)")
    parser.add_argument("--obstacles", default=None, help="reference | none | a count | tiles 'ix,iy;ix,iy' "
                                                           "(default: the PPO run's, else reference)")
    parser.add_argument("--max-steps", type=int, default=None,
                        help="steps per episode (default: the PPO run's, else 1000)")
    parser.add_argument("--comm", default=None, metavar="MODE[,KEY=VALUE…]",
                        help="radio for every team: off | ideal | random_error | rt_aloha, then CommConfig "
                             "fields, e.g. rt_aloha,p=0.3,range=2 (default: the PPO run's, else off)")
    parser.add_argument("--episodes", type=int, default=5, help="episodes per policy (default 5)")
    parser.add_argument("--seed", type=int, default=0, help="episode k runs on seed SEED+k (default 0)")
    parser.add_argument("--deterministic", action="store_true",
                        help="learned policies take their most likely action instead of sampling")
    parser.add_argument("--json", metavar="FILE", help="write mean ± std per policy, team and robot")
    parser.add_argument("--csv", metavar="FILE", help="write one row per policy, episode and robot")
    parser.add_argument("--plot", metavar="FILE", help="write cleaned fraction and coverage vs step (PNG)")
    parser.add_argument("--video", metavar="FILE",
                        help="also film the first policy's first episode (MP4 or GIF) and write floor.png and "
                             "coverage.png beside it")


def arena_from_args(args, specs: list[str]) -> ArenaSpec | None:
    """The ArenaSpec the flags ask for, over the PPO run's arena when given; None when no flag is set."""
    if args.arena is None and args.dirt is None and args.obstacles is None:
        return None
    base = next((team_defaults(s)["arena"] for s in specs if team_defaults(s)), ArenaSpec())
    return dataclasses.replace(base, **arena_changes(args.arena, args.dirt, args.obstacles))


def parse_comm_arg(value: str | None):
    """The CommConfig of --comm 'MODE,key=value,…'; None for 'off'. Values are numbers, true/false or inf."""
    from swarm_clean.comm import CommConfig

    mode, *pairs = [part.strip() for part in value.split(",")]
    if mode == "off" and not pairs:
        return None
    fields = {"mode": mode}
    for pair in pairs:
        key, sep, text = pair.partition("=")
        if not sep or not key.strip():
            raise ValueError(f"--comm={value!r}: {pair!r} must read KEY=VALUE, e.g. rt_aloha,p=0.3,range=2")
        fields[key.strip()] = _comm_value(text.strip())
    try:
        return CommConfig.from_dict(fields)
    except (TypeError, ValueError) as error:
        raise ValueError(f"--comm={value!r}: {error}") from None


def _comm_value(text: str):
    lowered = text.lower()
    if lowered in ("true", "false"):
        return lowered == "true"
    if lowered in ("none", "null"):
        return None
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text


def run_evaluation(args, specs: list[str]) -> int:
    """Evaluates ``specs`` side by side as the flags say; prints the table and writes the files."""
    if args.robots is not None and args.robots < 1:
        raise ValueError(f"--robots={args.robots} must be at least 1")
    if args.max_steps is not None and args.max_steps < 1:
        raise ValueError(f"--max-steps={args.max_steps} must be at least 1")
    if args.episodes < 1:
        raise ValueError(f"--episodes={args.episodes} must be at least 1")
    if args.video and Path(args.video).suffix.lower() not in (".mp4", ".gif"):
        raise ValueError(f"--video={args.video!r} must end in .mp4 or .gif")
    radio = {} if args.comm is None else {"comm": parse_comm_arg(args.comm)}
    evaluations = compare(specs, arena=arena_from_args(args, specs), n_robots=args.robots,
                          max_steps=args.max_steps, episodes=args.episodes, seed=args.seed,
                          deterministic=args.deterministic, **radio)
    settings = next(iter(evaluations.values())).settings
    arena = settings["arena"]
    radio = settings.get("comm")
    print(f"{settings['n_robots']} robot(s) on {arena.rows}x{arena.cols} tiles, {args.episodes} episode(s) of "
          f"at most {settings['max_steps']} steps, seeds {args.seed}..{args.seed + args.episodes - 1}, "
          f"radio {'off' if radio is None else radio.mode}")
    print(format_table(evaluations))
    for path, write in ((args.json, write_json), (args.csv, write_csv), (args.plot, plot_progress)):
        if path:
            write(evaluations, path)
            print(f"wrote {path}")
    if args.video:
        film_first_episode(specs[0], settings, args)
    return 0


def film_first_episode(spec: str, settings: dict, args) -> None:
    """Re-plays the first evaluation episode of ``spec`` on camera, with the floor and coverage PNGs."""
    from swarm_clean import render
    from swarm_clean.environment import make_env
    from swarm_clean.policies import load_team

    env = make_env(**settings, seed=args.seed)
    team = load_team(spec, settings["n_robots"], deterministic=args.deterministic)
    recording = render.record(env, team, args.video, seed=args.seed, progress=True)
    pictures = render.save_episode_pictures(env, Path(args.video).parent)
    print(f"wrote {recording.path} ({recording.frames} frames), {pictures['floor']}, {pictures['coverage']}")


def run(args) -> int:
    return run_evaluation(args, args.policy)


def register(subparsers) -> None:
    parser = subparsers.add_parser("evaluate", help="run teams of policies on the same seeds and report")
    parser.add_argument("--policy", action="append", required=True, metavar="SPEC",
                        help=POLICY_HELP + "; repeat to compare several on the same seeds")
    add_evaluation_arguments(parser)
    parser.set_defaults(run=run)
