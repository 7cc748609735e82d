"""How robots act: the two action modes, each a small strategy the task drives through a step.

- ``DiscreteActions`` ("discrete"): one motion primitive per robot and step (0 FORWARD,
  1 TURN_LEFT, 2 TURN_RIGHT), driven to the next tile centre or heading by the
  ``PrimitiveController``; the step ends when every robot's primitive has.
- ``WheelActions`` ("wheels"): each robot's [left, right] wheel speeds in rad/s, held for
  ``wheel_period`` seconds; speeds beyond the e-puck's limit are clipped (one warning per env).

A mode checks and starts a step's actions (``start``), stops the robots a feature halts
(``hold``), runs the motion while the task tracks tiles and contacts (``run``), and gives its
dm_env spec.
"""

from __future__ import annotations

import warnings
from typing import Callable

import numpy as np
from dm_env import specs

from swarm_clean.core import epuck
from swarm_clean.maps.arena import ArenaLayout
from swarm_clean.sim.motion import MotionConfig, PrimitiveController
from swarm_clean.sim.physics import CleaningPhysics
from swarm_clean.task.rewards import StepEvents

Track = Callable[[CleaningPhysics, list], None]  # the task's tile and contact tracking, given the poses


class DiscreteActions:
    """Motion primitives, one per robot and step."""

    mode = "discrete"

    def __init__(self, n_robots: int, motion: MotionConfig, wheel_period: float):
        self.n_robots = n_robots
        self.motion = motion
        self._controller = PrimitiveController(n_robots, motion)

    def spec(self) -> specs.BoundedArray:
        """(n,) ints in 0..2."""
        return specs.BoundedArray((self.n_robots,), np.int64, 0, 2, name="primitive")

    def start(self, action, physics: CleaningPhysics, layout: ArenaLayout, tiles: list) -> None:
        """Checks ``action`` (n ints in 0..2) and starts every robot's primitive from its tile."""
        actions = np.asarray(action)
        if actions.shape != (self.n_robots,) or not set(actions.tolist()) <= {0, 1, 2}:
            raise ValueError(f"discrete actions must be {self.n_robots} ints in {{0, 1, 2}} "
                             f"(FORWARD, TURN_LEFT, TURN_RIGHT), got {action!r}")
        self._actions = actions
        self._controller.start(actions, physics.robot_poses(), layout.tile_center, tiles)

    def hold(self, halted: list[int], physics: CleaningPhysics) -> None:
        """The ``halted`` robots' primitives do nothing this step."""
        self._controller.hold(halted)

    def run(self, physics: CleaningPhysics, advance: Callable[[int], None], events: StepEvents, track: Track) -> None:
        """Drives the primitives to their end, control period by control period, then stops the wheels.

        On the tile backend (``sim.tile_physics``) the physics resolves the primitives whole; the
        robots a feature halted (their primitive ended before it began) stand still there too.
        """
        if physics.tile_backend:
            halted = np.array([phase == 0 for phase in self._controller.phase])
            physics.run_primitives(self._actions, halted, events, track)
            return
        nstep = max(1, int(round(self.motion.control_period / physics.timestep())))
        controller = self._controller
        poses = physics.pose_list()
        while not controller.done:
            in_contact = physics.mark_contacts(events.wall, events.obstacle, events.robot)
            physics.set_wheel_speeds(controller.command(poses, in_contact))
            advance(nstep)
            poses = physics.pose_list()
            track(physics, poses)
        physics.set_wheel_speeds(np.zeros((self.n_robots, 2)))


class WheelActions:
    """Wheel speeds, held for one wheel period per step."""

    mode = "wheels"

    def __init__(self, n_robots: int, motion: MotionConfig, wheel_period: float):
        self.n_robots = n_robots
        self.motion = motion
        self.wheel_period = wheel_period
        self._warned_clip = False

    def spec(self) -> specs.BoundedArray:
        """(n, 2) rad/s within the e-puck's limit."""
        limit = epuck.MAX_WHEEL_SPEED
        return specs.BoundedArray((self.n_robots, 2), np.float64, -limit, limit, name="wheel_speeds")

    def start(self, action, physics: CleaningPhysics, layout: ArenaLayout, tiles: list) -> None:
        """Checks ``action`` (a finite (n, 2) array of rad/s); warns once when a speed is beyond the limit."""
        if not np.isrealobj(action) or not np.issubdtype(np.asarray(action).dtype, np.number):
            raise ValueError(f"wheel actions must be real numbers of rad/s, got {action!r}")
        speeds = np.asarray(action, dtype=float)
        if speeds.shape != (self.n_robots, 2) or not np.isfinite(speeds).all():
            raise ValueError(f"wheel actions must be a finite ({self.n_robots}, 2) array of "
                             f"[left, right] rad/s, got shape {speeds.shape}")
        # float32 action spaces round the limit up by ~1e-7: that much is not worth a warning.
        if not self._warned_clip and np.abs(speeds).max() > epuck.MAX_WHEEL_SPEED * (1 + 1e-6):
            self._warned_clip = True
            warnings.warn(f"wheel speeds beyond the e-puck's limit of {epuck.MAX_WHEEL_SPEED} rad/s are "
                          f"clipped to it (got {np.abs(speeds).max():.3g}); this warning is shown once per env",
                          UserWarning, stacklevel=4)
        self._speeds = speeds

    def hold(self, halted: list[int], physics: CleaningPhysics) -> None:
        """Sets the wheel speeds, zero for the ``halted`` robots."""
        self._speeds[halted] = 0.0
        physics.set_wheel_speeds(self._speeds)

    def run(self, physics: CleaningPhysics, advance: Callable[[int], None], events: StepEvents, track: Track) -> None:
        """Holds the speeds for the wheel period, then notes the contacts at its end."""
        nstep = max(1, int(round(self.motion.control_period / physics.timestep())))
        for _ in range(max(1, int(round(self.wheel_period / self.motion.control_period)))):
            advance(nstep)
            track(physics, physics.pose_list())
        physics.mark_contacts(events.wall, events.obstacle, events.robot)


ACTION_MODES: dict[str, type[DiscreteActions | WheelActions]] = {
    mode.mode: mode for mode in (DiscreteActions, WheelActions)}
