"""swarm-clean evaluate: runs one or more teams on the same seeds, prints a table, writes JSON/CSV/plot."""

from __future__ import annotations

import dataclasses
from pathlib import Path

from swarm_clean.analysis.evaluate import (
    compare,
    format_table,
    load_fitted_team,
    plot_progress,
    shared_settings,
    write_csv,
    write_json,
)
from swarm_clean.interfaces.commands._args import (
    SEED_MAX,
    add_arena_arguments,
    add_backend_argument,
    add_marks_arguments,
    arena_from_args,
    check_output,
    integer,
    marks_from_args,
    seed_argument,
)
from swarm_clean.task.settings import EnvSettings

POLICY_HELP = ("a built-in (random, braitenberg, grassfire, boustrophedon, cep), module:Class, path/to/file.py:Class, "
               "ppo:RUN_DIR, or a team 0=ppo:runs/x,1=grassfire")


def add_evaluation_arguments(parser) -> None:
    """The flags shared by ``evaluate`` and ``compare`` (all but the policies)."""
    parser.add_argument("--robots", type=integer(1), default=None,
                        help="team size (default: the PPO run's, else 1)")
    add_arena_arguments(parser, default="the PPO run's, else the reference 10x10 floor")
    parser.add_argument("--max-steps", type=integer(1), default=None,
                        help="steps per episode (default: the PPO run's, else 1000)")
    parser.add_argument("--comm", default=None, metavar="MODE[,KEY=VALUE…]",
                        help="radio for every team: off | ideal | random_error | rt_aloha, then CommConfig "
                             "fields, e.g. rt_aloha,p=0.3,range=2 (default: the PPO run's, else off)")
    add_marks_arguments(parser, default="the PPO run's, else off")
    add_backend_argument(parser, default="physics, the judge, also for a team trained on tiles")
    parser.add_argument("--episodes", type=integer(1), default=5, help="episodes per policy (default 5)")
    seed_argument(parser, default=0, help="episode k runs on seed SEED+k (default 0)")
    parser.add_argument("--deterministic", action="store_true",
                        help="learned policies take their most likely action instead of sampling")
    parser.add_argument("--json", metavar="FILE", help="write mean ± std per policy, team and robot")
    parser.add_argument("--csv", metavar="FILE", help="write one row per policy, episode and robot")
    parser.add_argument("--plot", metavar="FILE", help="write cleaned fraction and coverage vs step (PNG)")
    parser.add_argument("--video", metavar="FILE",
                        help="also film the first policy's first episode (MP4 or GIF) and write floor.png and "
                             "coverage.png beside it")


def settings_from_args(args, specs: list[str]) -> EnvSettings:
    """The settings every team runs on: the env the first PPO run trained in (``shared_settings``), else
    the defaults, with the flags given applied over them."""
    base = shared_settings(specs)
    settings = base.replace(arena=arena_from_args(args, base.arena), n_robots=args.robots, max_steps=args.max_steps,
                            backend=args.backend)
    if args.comm is not None:
        settings = dataclasses.replace(settings, comm=parse_comm_arg(args.comm))
    return dataclasses.replace(settings, marks=marks_from_args(args, settings.marks))


def parse_comm_arg(value: str | None):
    """The CommConfig of --comm 'MODE,key=value,…'; None for 'off'. Values are numbers, true/false or inf."""
    from swarm_clean.task.features.radio import CommConfig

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
    if args.seed + args.episodes - 1 > SEED_MAX:
        raise ValueError(f"--seed={args.seed} with --episodes={args.episodes} runs past the last seed {SEED_MAX}")
    settings = settings_from_args(args, specs)
    outputs = [("--json", None), ("--csv", None), ("--plot", None), ("--video", (".mp4", ".gif")),
               ("--replay", (".html",))]
    for flag, suffixes in outputs:
        if getattr(args, flag[2:], None):
            check_output(getattr(args, flag[2:]), flag, suffixes)
    evaluations = compare(specs, settings=settings, episodes=args.episodes, seed=args.seed,
                          deterministic=args.deterministic)
    arena, radio, marks = settings.arena, settings.comm, settings.marks
    print(f"{settings.n_robots} robot(s) on {arena.rows}x{arena.cols} tiles, {args.episodes} episode(s) of "
          f"at most {settings.max_steps} steps, seeds {args.seed}..{args.seed + args.episodes - 1}, "
          f"radio {'off' if radio is None else radio.mode}, marks {'off' if marks is None else marks.kind}, "
          f"backend {settings.backend}")
    print(format_table(evaluations))
    for path, write in ((args.json, write_json), (args.csv, write_csv), (args.plot, plot_progress)):
        if path:
            write(evaluations, path)
            print(f"wrote {path}")
    if args.video:
        film_first_episode(specs[0], settings, args)
    if getattr(args, "replay", None):
        replay_first_episode(specs[0], settings, args)
    return 0


def film_first_episode(spec: str, settings: EnvSettings, args) -> None:
    """Re-plays the first evaluation episode of ``spec`` on camera, with the floor and coverage PNGs."""
    from swarm_clean.analysis import render

    settings, team = load_fitted_team(spec, settings.replace(backend="physics"), deterministic=args.deterministic)
    env = settings.make_env(seed=args.seed)  # filmed in MuJoCo, whatever the evaluation ran on
    recording = render.record(env, team, args.video, seed=args.seed, progress=True)
    pictures = render.save_episode_pictures(env, Path(args.video).parent)
    print(f"wrote {recording.path} ({recording.frames} frames), {pictures['floor']}, {pictures['coverage']}")


def replay_first_episode(spec: str, settings: EnvSettings, args) -> None:
    """Re-plays the first evaluation episode of ``spec`` (seed --seed) into an HTML replay page."""
    from swarm_clean.analysis import replay

    settings, team = load_fitted_team(spec, settings, deterministic=args.deterministic)
    record = replay.write_episode(settings.make_env(seed=args.seed), team, args.replay, seed=args.seed, title=spec)
    print(replay.describe(record, args.replay))


def run(args) -> int:
    if args.attention and Path(args.attention).suffix != ".npz":
        raise ValueError(f"--attention={args.attention!r} must end in .npz")
    # Recorded first so that a team without attention fails before the evaluation runs.
    record = record_attention(args.policy[0], settings_from_args(args, args.policy), args) if args.attention else None
    status = run_evaluation(args, args.policy)
    if record is not None:
        from swarm_clean.analysis import attention_maps

        npz = attention_maps.save(record, args.attention)
        png = attention_maps.plot(record, npz.with_suffix(".png"))
        print(f"wrote {npz} ({len(record['tiles'])} steps of attention weights) and {png}")
    return status


def record_attention(spec: str, settings: EnvSettings, args) -> dict:
    """The attention weights of ``spec``'s first evaluation episode (see ``swarm_clean.analysis.attention_maps``)."""
    from swarm_clean.analysis import attention_maps

    return attention_maps.record_episode(spec, settings, seed=args.seed, deterministic=args.deterministic)


def register(subparsers) -> None:
    parser = subparsers.add_parser("evaluate", help="run teams of policies on the same seeds and report")
    parser.add_argument("--policy", action="append", required=True, metavar="SPEC",
                        help=POLICY_HELP + "; repeat to compare several on the same seeds")
    add_evaluation_arguments(parser)
    parser.add_argument("--replay", metavar="FILE.html",
                        help="also write the first policy's first episode (seed SEED) as an HTML replay page: "
                             "one self-contained file to scrub through in a browser, offline")
    parser.add_argument("--attention", metavar="OUT.npz",
                        help="also keep the first policy's attention weights (ppo.policy relational) over its "
                             "first episode, and draw them over the floor in OUT.png")
    parser.set_defaults(run=run)
