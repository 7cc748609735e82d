"""The tile backend's numbers, measured from the MuJoCo model: primitive durations and the IR table.

``measure()`` runs the motion primitives in small MuJoCo arenas and records how many control
periods each kind of primitive takes (a free FORWARD, a turn, a FORWARD blocked by a wall or an
obstacle, by a robot that stays, head-on, two robots contesting a tile), and the IR distances each
sensor reads at a tile centre for each of the 256 ways the 8 neighbouring tiles can be blocked
(robots at other tile centres are beyond the IR's 7 cm range). ``swarm-clean measure-tiles``
writes them to the package's ``data/tile_model.json``; ``load()`` reads it.
"""

from __future__ import annotations

import functools
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from swarm_clean.core import epuck
from swarm_clean.maps.arena import ArenaSpec
from swarm_clean.sim import tiles
from swarm_clean.sim.motion import FORWARD, TURN_LEFT, TURN_RIGHT, MotionConfig, PrimitiveController
from swarm_clean.sim.physics import CleaningPhysics

DATA_PATH = Path(__file__).with_name("data") / "tile_model.json"
DURATION_KINDS = ("idle", "turn", "move", "blocked_static", "blocked_robot", "head_on", "contested")
_SIDE = 5  # the measuring arena: 5 x 5 tiles, the robot in the middle, the walls beyond IR range


@dataclass(frozen=True)
class TileModel:
    """Control periods per primitive kind (index: ``tiles.IDLE`` ..) and IR distances (256, 8) in m."""

    periods: np.ndarray  # (7,) int
    ir_table: np.ndarray  # (256, 8) float, -1 where a sensor sees nothing
    control_period: float
    source: dict

    def to_dict(self) -> dict:
        return {"control_period": self.control_period,
                "periods": dict(zip(DURATION_KINDS, self.periods.tolist())),
                "ir_table": np.round(self.ir_table, 6).tolist(), "source": self.source}


def _run(physics: CleaningPhysics, layout, actions, motion: MotionConfig) -> list[int]:
    """Runs one primitive per robot as ``task.actions.DiscreteActions`` does; control periods until each ended."""
    n = len(actions)
    controller = PrimitiveController(n, motion)
    controller.start(np.array(actions), physics.robot_poses(), layout.tile_center, physics.robot_tiles())
    nstep = max(1, int(round(motion.control_period / physics.timestep())))
    wall, obstacle, robot = [False] * n, [False] * n, [False] * n
    ended = [0] * n
    periods, poses = 0, physics.pose_list()
    while not controller.done:
        in_contact = physics.mark_contacts(wall, obstacle, robot)
        physics.set_wheel_speeds(controller.command(poses, in_contact))
        physics.advance(nstep)
        periods += 1
        poses = physics.pose_list()
        for i in range(n):
            if not ended[i] and controller.phase[i] == 0:
                ended[i] = periods
    return ended


def _scene(robots, obstacles=(), offset: float = 0.0):
    """A 5 x 5 physics with robots at (ix, iy, quarter), ``offset`` m along their heading, and obstacle tiles."""
    spec = ArenaSpec(rows=_SIDE, cols=_SIDE, dirt="none", obstacles=[tuple(t) for t in obstacles])
    layout = spec.layout()
    physics = CleaningPhysics.from_layout(layout, len(robots))
    for i, (ix, iy, quarter) in enumerate(robots):
        yaw = quarter * np.pi / 2
        x, y = layout.tile_center(ix, iy) + offset * np.array([np.cos(yaw), np.sin(yaw)])
        physics.place_robot(i, x, y, yaw)
    physics.forward()
    return physics, layout


# A primitive starts where the last one ended: within the position tolerance of a tile centre.
_OFFSETS = (-0.003, -0.0015, 0.0, 0.0015, 0.003)


def measure(motion: MotionConfig = MotionConfig()) -> TileModel:
    """Measures the durations and the IR table in MuJoCo (about half a minute).

    A duration is the most common count of control periods over starts a few mm before and past the
    tile centre (``_OFFSETS``, within the primitives' 4 mm tolerance), the longest robot's of a pair.
    """
    def periods(robots, actions, obstacles=()):
        counts = [max(_run(*_scene(robots, obstacles, offset), actions, motion)) for offset in _OFFSETS]
        values, times = np.unique(counts, return_counts=True)
        return int(values[np.argmax(times)])

    c = _SIDE // 2
    counts = np.zeros(len(DURATION_KINDS), dtype=np.int64)
    counts[tiles.TURN] = max(periods([(c, c, 0)], [TURN_LEFT]), periods([(c, c, 0)], [TURN_RIGHT]))
    counts[tiles.MOVE] = periods([(c, c, 0)], [FORWARD])
    counts[tiles.BLOCKED_STATIC] = periods([(c, c, 0)], [FORWARD], obstacles=[(c + 1, c)])
    counts[tiles.BLOCKED_ROBOT] = periods([(c - 1, c, 0), (c, c, 1)], [FORWARD, TURN_LEFT])
    counts[tiles.HEAD_ON] = periods([(c - 1, c, 0), (c, c, 2)], [FORWARD, FORWARD])
    counts[tiles.CONTESTED] = periods([(c - 1, c, 0), (c + 1, c, 2)], [FORWARD, FORWARD])
    table = np.full((256, 8), -1.0)
    for code in range(256):
        blocked = [(c + dx, c + dy) for k, (dx, dy) in enumerate(tiles.NEIGHBOURS.tolist()) if code >> k & 1]
        physics, _ = _scene([(c, c, 0)], blocked)
        table[code] = physics.proximity_distances()[0]
    source = {"arena": f"{_SIDE}x{_SIDE}, robot at the centre tile facing +x",
              "motion": {k: float(v) for k, v in vars(motion).items()}}
    return TileModel(counts, table, motion.control_period, source)


def write(model: TileModel, path: Path = DATA_PATH) -> Path:
    """Writes ``model`` as JSON (the package's copy by default)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(model.to_dict(), indent=1) + "\n")
    return path


@functools.cache
def load(path: Path = DATA_PATH) -> TileModel:
    """The shipped (or the given) measurements."""
    data = json.loads(Path(path).read_text())
    periods = np.array([data["periods"][k] for k in DURATION_KINDS], dtype=np.int64)
    return TileModel(periods, np.array(data["ir_table"], dtype=float), float(data["control_period"]), data["source"])


def ir_distances(model: TileModel, codes: np.ndarray) -> np.ndarray:
    """(..., 8) IR distances (m, -1 for nothing) for (...) neighbourhood codes; beyond range reads as nothing."""
    d = model.ir_table[codes]
    return np.where(d > epuck.IR_RANGE, -1.0, d)
