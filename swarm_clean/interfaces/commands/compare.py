"""swarm-clean compare: ``evaluate`` for several policies side by side, always with a plot."""

from __future__ import annotations

from swarm_clean.interfaces.commands.evaluate import POLICY_HELP, add_evaluation_arguments, run_evaluation


def run(args) -> int:
    if len(args.policies) < 2:
        raise ValueError("compare needs at least two policies, e.g. swarm-clean compare grassfire random")
    return run_evaluation(args, args.policies)


def register(subparsers) -> None:
    parser = subparsers.add_parser("compare", help="evaluate several policies on the same seeds and plot them",
                                   description="swarm-clean evaluate with several policies; the plot goes to "
                                               "compare.png unless --plot says otherwise")
    parser.add_argument("policies", nargs="+", metavar="SPEC", help=POLICY_HELP)
    add_evaluation_arguments(parser)
    parser.set_defaults(run=run, plot="compare.png")
