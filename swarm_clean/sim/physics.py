"""CleaningPhysics: named accessors over the MuJoCo state of an arena with e-pucks.

Everything else in the package reads and writes the simulation through these methods; index
arrays are resolved from names once, so the accessors stay cheap on the hot path.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
from dm_control import mujoco as dm_mujoco

from swarm_clean.core import epuck
from swarm_clean.maps.arena import ArenaLayout
from swarm_clean.sim.mjcf import build_mjcf

GEOM_OTHER, GEOM_WALL, GEOM_OBSTACLE = 0, 1, 2
_SENSORS_OFF = int(mujoco.mjtDisableBit.mjDSBL_SENSOR)
_ARENA_GROUP = np.array([1, 0, 0, 0, 0, 0], dtype=np.uint8)  # walls, obstacles, floor; robots are groups 1 and 3


def _planar_pose(free_joint: list[float]) -> tuple[float, float, float]:
    """(x, y, yaw) of a free joint's [x, y, z, qw, qx, qy, qz], in plain floats."""
    x, y, _, w, qx, qy, qz = free_joint
    return x, y, math.atan2(2 * (w * qz + qx * qy), 1 - 2 * (qy * qy + qz * qz))


class CleaningPhysics(dm_mujoco.Physics):
    """Physics of one arena with ``n_robots`` e-pucks."""

    tile_backend = False  # the MuJoCo backend; ``sim.tile_physics.TilePhysics`` is the other one

    @classmethod
    def from_layout(cls, layout: ArenaLayout, n_robots: int) -> "CleaningPhysics":
        """Generates the arena MJCF, compiles it and binds the named accessors."""
        model = build_mjcf(layout, n_robots)
        physics = cls.from_xml_string(model.to_xml_string(), assets=model.get_assets())
        physics.bind(layout, n_robots)
        return physics

    def bind(self, layout: ArenaLayout, n_robots: int) -> None:
        """Resolves the per-robot index arrays used by the accessors.

        Also keeps the raw ``mujoco.MjModel``/``MjData`` and views of their arrays: the hot
        accessors skip dm_control's wrappers. (This physics is never reloaded, so they stay valid.)
        """
        m = self.model.ptr
        self._raw_model, self._raw_data, self._option = m, self.data.ptr, m.opt
        self._qpos, self._ctrl, self._sensordata = self._raw_data.qpos, self._raw_data.ctrl, self._raw_data.sensordata
        self.layout = layout
        self.n_robots = n_robots
        def ids(kind, name):
            index = mujoco.mj_name2id(m, kind, name)
            if index < 0:
                raise KeyError(f"the compiled arena has no {kind.name[6:].lower()} named {name!r}")
            return index

        # dm_control names an attachment frame's free joint "<model>/<joint>/".
        joints = [ids(mujoco.mjtObj.mjOBJ_JOINT, f"epuck_{i}/root/") for i in range(n_robots)]
        self._qpos_adr = np.array([m.jnt_qposadr[j] for j in joints], dtype=int)
        self._qpos_adr_list = self._qpos_adr.tolist()
        self._qvel_adr = np.array([m.jnt_dofadr[j] for j in joints], dtype=int)
        self._xy_idx = self._qpos_adr[:, None] + np.arange(2)
        self._ctrl_idx = np.array([[ids(mujoco.mjtObj.mjOBJ_ACTUATOR, f"epuck_{i}/{side}_wheel")
                                    for side in ("left", "right")] for i in range(n_robots)], dtype=int)
        self._ctrl_idx_list = self._ctrl_idx.tolist()
        sensor = lambda name: m.sensor_adr[ids(mujoco.mjtObj.mjOBJ_SENSOR, name)]  # noqa: E731
        self._prox_idx = np.array([[sensor(f"epuck_{i}/{ps}") for ps in epuck.PROXIMITY_NAMES]
                                   for i in range(n_robots)], dtype=int)
        self.command_log = None  # a list: every advance() appends (physics steps, wheel targets) to it
        # Per geom: the robot whose shell it is (-1 otherwise) and whether it is a wall or an obstacle.
        self._geom_robot_list = [-1] * m.ngeom
        for i in range(n_robots):
            self._geom_robot_list[ids(mujoco.mjtObj.mjOBJ_GEOM, f"epuck_{i}/shell")] = i
        self._geom_kind_list = [GEOM_OTHER] * m.ngeom
        for g in range(m.ngeom):
            name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g) or ""
            if name.startswith("wall_"):
                self._geom_kind_list[g] = GEOM_WALL
            elif name.startswith("obstacle_"):
                self._geom_kind_list[g] = GEOM_OBSTACLE

    # --- robot state -------------------------------------------------------------------------
    def robot_poses(self) -> np.ndarray:
        """(n, 3) array of x (m), y (m), yaw (rad, 0 = +x) for every robot."""
        return np.array(self.pose_list())

    def pose_list(self) -> list[tuple[float, float, float]]:
        """``robot_poses`` as a list of (x, y, yaw) floats, for the per-control-period hot path."""
        # Scalar maths on a few robots: several times cheaper than numpy's per-call cost here.
        q = self._qpos
        return [_planar_pose(q[adr:adr + 7].tolist()) for adr in self._qpos_adr_list]

    def robot_pose(self, i: int) -> np.ndarray:
        """x (m), y (m), yaw (rad) of robot ``i`` (only its own pose is computed)."""
        adr = self._qpos_adr_list[i]
        return np.array(_planar_pose(self._qpos[adr:adr + 7].tolist()))

    def robot_tiles(self) -> np.ndarray:
        """(n, 2) integer tile (ix, iy) under each robot's centre."""
        return self.layout.tile_of(self._qpos[self._xy_idx])

    def place_robot(self, i: int, x: float, y: float, yaw: float) -> None:
        """Puts robot ``i`` at rest on the floor at (x, y) facing ``yaw``."""
        adr = self._qpos_adr[i]
        self.data.qpos[adr:adr + 7] = (x, y, 0.0, np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2))
        self.data.qvel[self._qvel_adr[i]:self._qvel_adr[i] + 6] = 0.0

    # --- wheels and sensors --------------------------------------------------------------------
    def set_wheel_speeds(self, speeds) -> None:
        """Sets the wheel servo targets, (n, 2) [left, right] in rad/s (clipped to the e-puck's limit)."""
        limit = epuck.MAX_WHEEL_SPEED
        ctrl = self._ctrl
        pairs = speeds.tolist() if isinstance(speeds, np.ndarray) else speeds
        for (left, right), (i_left, i_right) in zip(pairs, self._ctrl_idx_list):
            ctrl[i_left] = min(max(left, -limit), limit)
            ctrl[i_right] = min(max(right, -limit), limit)

    def proximity_distances(self) -> np.ndarray:
        """(n, 8) distance (m) from each IR sensor ps0..ps7 to the nearest surface; -1 when none."""
        return self._sensordata[self._prox_idx]

    def contacts(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(wall, obstacle, robot): (n,) bool arrays, which robots touch each kind of thing now."""
        n = self.n_robots
        marks = (np.zeros(n, bool), np.zeros(n, bool), np.zeros(n, bool))
        self.mark_contacts(*marks)
        return marks

    def mark_contacts(self, wall, obstacle, robot) -> list[bool]:
        """Sets ``wall[i]`` / ``obstacle[i]`` / ``robot[i]`` where robot i touches one now; returns (n,) touching anything.

        The accumulating form of ``contacts`` for the motion primitives' hot path: the three
        arguments are mutable sequences of n bools that keep what earlier calls marked.
        """
        touching = [False] * self.n_robots
        owner, kind = self._geom_robot_list, self._geom_kind_list
        # A few contacts per robot, most of them tyres on the floor: a plain loop is cheapest.
        for g1, g2 in self._raw_data.contact.geom.tolist():
            r1, r2 = owner[g1], owner[g2]
            if r1 < 0 and r2 < 0:  # tyres and casters on the floor
                continue
            if r1 >= 0 and r2 >= 0:
                robot[r1] = robot[r2] = touching[r1] = touching[r2] = True
                continue
            i, other = (r1, kind[g2]) if r1 >= 0 else (r2, kind[g1])
            if other == GEOM_WALL:
                wall[i] = touching[i] = True
            elif other == GEOM_OBSTACLE:
                obstacle[i] = touching[i] = True
        return touching

    def cast_static_rays(self, origins: np.ndarray, dirs: np.ndarray, max_range: float, height: float):
        """Casts rays from each robot's (x, y) in ``origins`` (n, 2+) along ``dirs`` (n, beams, 2) at ``height``
        against the walls, obstacles and floor (geom group 0; robots are not hit).

        Returns (n, beams) distances (m; ``max_range`` where nothing is within it) and (n, beams, 2)
        the surface normals (x, y) at the hits.
        """
        n, beams = dirs.shape[:2]
        vectors = np.zeros((beams, 3))
        geomid = np.zeros(beams, dtype=np.int32)
        found = np.zeros(beams)
        normal3 = np.zeros((beams, 3))
        distances = np.full((n, beams), float(max_range))
        normals = np.zeros((n, beams, 2))
        for i in range(n):
            vectors[:, :2] = dirs[i]
            mujoco.mj_multiRay(self._raw_model, self._raw_data, np.array([origins[i, 0], origins[i, 1], height]),
                               vectors.ravel(), _ARENA_GROUP, 1, -1, geomid, found, normal3.ravel(), beams, max_range)
            hit = (found >= 0) & (found <= max_range)
            distances[i, hit] = found[hit]
            normals[i] = normal3[:, :2]
        return distances, normals

    def advance(self, nstep: int) -> None:
        """Steps the physics ``nstep`` times; sensors are evaluated on the last step only.

        Nothing reads the IR rays or encoders between two control updates, and the ray casts are
        a quarter of a step's cost, so the steps in between run with sensors disabled. Sensor
        values are exact for the state they are read in.
        """
        model, data, option = self._raw_model, self._raw_data, self._option
        if self.command_log is not None:
            self.command_log.append((nstep, self._ctrl.copy()))
        if nstep > 1:
            option.disableflags |= _SENSORS_OFF
            try:
                mujoco.mj_step(model, data, nstep=nstep - 1)
            finally:
                option.disableflags &= ~_SENSORS_OFF
        mujoco.mj_step(model, data)
