"""swarm-clean measure-tiles: measures the tile backend's durations and IR table in MuJoCo and writes them.

Runs ``swarm_clean.sim.tile_model.measure()`` (about half a minute) and writes its JSON to the
package's ``data/tile_model.json``, what ``make_env(backend="tiles")`` reads, or to ``--out``;
prints the control periods each kind of primitive takes and how many IR table entries differ from
the shipped file's.
"""

from __future__ import annotations

import numpy as np

from swarm_clean.interfaces.commands._args import check_output

IR_TOLERANCE = 1e-6  # m: the file keeps 6 decimals, so a smaller difference is only rounding


def run(args) -> int:
    from swarm_clean.sim import tile_model

    out = check_output(args.out, "--out", (".json",)) if args.out else tile_model.DATA_PATH
    shipped = tile_model.load() if tile_model.DATA_PATH.is_file() else None
    model = tile_model.measure()
    print(f"{'primitive':16s} {'control periods':>15s} {'seconds':>8s}")
    for kind, periods in zip(tile_model.DURATION_KINDS, model.periods.tolist()):
        print(f"{kind:16s} {periods:15d} {periods * model.control_period:8.3f}")
    if shipped is None:
        print(f"IR table: {model.ir_table.size} entries (256 neighbourhoods x 8 sensors); no shipped file to compare")
    else:
        changed = int((np.abs(np.round(model.ir_table, 6) - shipped.ir_table) > IR_TOLERANCE).sum())
        periods = "the same" if np.array_equal(model.periods, shipped.periods) else "changed"
        print(f"IR table: {changed} of {model.ir_table.size} entries differ from the shipped file's by more than "
              f"{IR_TOLERANCE:g} m; durations {periods}")
    path = tile_model.write(model, out)
    tile_model.load.cache_clear()  # this process reads the new measurements from now on
    print(f"wrote {path}")
    return 0


def register(subparsers) -> None:
    parser = subparsers.add_parser("measure-tiles", help="measure the tile backend's durations and IR table in MuJoCo",
                                   description="Measures in MuJoCo how many control periods each kind of motion "
                                               "primitive takes and each IR sensor's reading at a tile centre for "
                                               "every neighbourhood of blocked tiles, and writes them where "
                                               "make_env(backend='tiles') reads them (or to --out).")
    parser.add_argument("--out", metavar="FILE.json",
                        help="write here instead of the package's data/tile_model.json")
    parser.set_defaults(run=run)
