"""swarm-clean validate-backends: the tile backend checked step by step against the physics, as a table and JSON."""

from __future__ import annotations

import json
from pathlib import Path

from swarm_clean.interfaces.commands._args import check_output, integer, seed_argument

DEFAULT_OUT = Path("experiments") / "results" / "backend_agreement.json"


def _in_repo() -> bool:
    """Run from the repository's root (its experiments/results folder and pyproject are here)."""
    return DEFAULT_OUT.parent.is_dir() and Path("pyproject.toml").is_file()


def _percent(value) -> str:
    return "-" if value is None else f"{100 * value:.2f}"


def run(args) -> int:
    from swarm_clean.analysis.validate import validate_backends

    out = args.out if args.out is not None else (str(DEFAULT_OUT) if _in_repo() else None)
    if out is not None:
        check_output(out, "--out", (".json",))
    result = validate_backends(tuple(args.robots), episodes=args.episodes, steps=args.steps, seed=args.seed)
    print(f"{'robots':>6s}  {'floor':28s} {'steps':>6s} {'one-step %':>10s} {'target':>13s} {'contacts %':>10s} "
          f"{'IR MAE':>7s} {'IR noise sd':>11s} {'reward %':>8s}")
    for case in result["cases"]:
        target = case["target"]
        verdict = "-" if target is None else f">={100 * target:g} {'met' if case['target_met'] else 'NOT met'}"
        ir = case["ir"]
        print(f"{case['team_size']:6d}  {case['floor']:28s} {case['steps']:6d} {_percent(case['one_step_agreement']):>10s} "
              f"{verdict:>13s} {_percent(case['contacts_agreement']):>10s} {ir['mae_raw']:7.2f} "
              f"{ir['noise_std_raw']:11.2f} {_percent(case['reward_agreement']):>8s}")
    print("one-step: tile, heading and blocked flag all right per robot-step; reward: steps with identical rewards "
          "among those whose outcomes (one-step and contacts) agreed; IR in raw units, noiseless physics vs the "
          "tile table, against the noise's mean standard deviation")
    identity = result.get("identity")
    if identity:
        verdict = ("identical" if identity["identical"] else
                   f"differs at step {identity['first_difference_step']} in {', '.join(identity['differs_in'])}")
        print(f"1 robot, seed {identity['seed']}, {identity['steps']} steps on both backends: {verdict}")
    if out is not None:
        Path(out).write_text(json.dumps(result, indent=1) + "\n")
        print(f"wrote {out}")
    return 0


def register(subparsers) -> None:
    parser = subparsers.add_parser("validate-backends",
                                   help="check the tile backend step by step against the physics")
    parser.add_argument("--robots", type=integer(1, 64), nargs="+", default=[1, 2, 6], metavar="N",
                        help="team sizes (default 1 2 6)")
    parser.add_argument("--episodes", type=integer(1), default=10, help="physics episodes per team and floor (default 10)")
    parser.add_argument("--steps", type=integer(1), default=300, help="most steps per episode (default 300)")
    seed_argument(parser, default=0)
    parser.add_argument("--out", metavar="FILE.json",
                        help=f"write the figures here (default {DEFAULT_OUT} when run from the repository, "
                             "else print only)")
    parser.set_defaults(run=run)
