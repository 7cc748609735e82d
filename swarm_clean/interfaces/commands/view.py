"""swarm-clean view: a team playing live in MuJoCo's interactive viewer (needs a display)."""

from __future__ import annotations

from swarm_clean.analysis import viewer
from swarm_clean.interfaces.commands._args import check_output, integer, number, seed_argument
from swarm_clean.interfaces.commands.render import add_team_arguments, env_and_team

KEYS_HELP = ("Keys: Space pauses and resumes, Right arrow plays one step while paused, - and = halve and double "
             "the speed; MuJoCo's own controls as in its viewer (drag to rotate, right-drag to move, scroll to zoom, "
             "Esc frees the camera, Tab and Shift+Tab show its panels).")


def run(args) -> int:
    viewer.require_display()  # before the team is loaded: the missing display is the first thing to hear about
    if args.screenshot is not None:
        check_output(args.screenshot, "--screenshot", (".png",))
    env, team = env_and_team(args)
    tints = None
    if args.attention:
        from swarm_clean.analysis.attention_maps import LiveAttention

        tints = LiveAttention(team)
        team = tints.policies
    try:
        results = viewer.watch(env, team, episodes=args.episodes, seed=args.seed, follow=args.follow,
                               speed=None if args.speed == 0 else args.speed, seconds=args.seconds,
                               screenshot=args.screenshot, tints=tints)
    finally:
        if tints is not None:
            tints.close()
        env.close()
    for k, episode in enumerate(results):
        stats = episode.stats
        print(f"episode {k + 1}: {episode.steps} steps, cleaned "
              f"{stats['dirty_initial'] - stats['dirty_remaining']}/{stats['dirty_initial']} dirty tiles, "
              f"per robot {stats['cleaned_per_robot']}")
    if args.screenshot is not None:
        print(f"wrote {args.screenshot}")
    return 0


def register(subparsers) -> None:
    parser = subparsers.add_parser("view", help="watch a team live in MuJoCo's viewer (needs a display)",
                                   description="Plays episodes without learning in MuJoCo's interactive viewer: "
                                               "tiles by state (dark: dirty), marks, bases and obstacles, and an "
                                               "overlay of the step, the share cleaned and each robot's tiles and "
                                               "battery. " + KEYS_HELP)
    add_team_arguments(parser, "play")
    seed_argument(parser, default=0, help="env seed; episode k's policies get SEED+k, as in evaluate (default 0)")
    parser.add_argument("--deterministic", action="store_true",
                        help="learned policies take their most likely action instead of sampling")
    parser.add_argument("--follow", type=integer(0), metavar="K", default=None,
                        help="start with the camera tracking robot K (default: the top view of the arena)")
    parser.add_argument("--speed", type=number(0), default=1.0,
                        help="simulated seconds per second (default 1, real time; 0: as fast as it runs)")
    parser.add_argument("--seconds", type=number(0, above=True), metavar="S", default=None,
                        help="close the window after S seconds (default: when you close it); the window stays "
                             "open on the last state after the last episode")
    parser.add_argument("--screenshot", metavar="FILE",
                        help="write a PNG of the screen just before the window closes (X displays)")
    parser.add_argument("--attention", action="store_true",
                        help="tint each robot's patch tiles by its attention to them; needs PPO robots trained "
                             "with ppo.policy relational")
    parser.set_defaults(run=run)
