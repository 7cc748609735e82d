"""Discrete motion primitives, run closed loop on the wheels for every robot at once.

FORWARD drives to the centre of the next tile along the robot's cardinal heading; TURN_LEFT and
TURN_RIGHT rotate in place to the next cardinal heading. A blocked FORWARD (a contact) backs up to
the tile it started from. Each primitive ends when done, after backing up, or at its timeout.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from swarm_clean import epuck

FORWARD, TURN_LEFT, TURN_RIGHT = 0, 1, 2
ACTION_NAMES = ("FORWARD", "TURN_LEFT", "TURN_RIGHT")

_DONE, _DRIVE, _RETURN, _TURN = 0, 1, 2, 3
_HALF_PI = np.pi / 2


def wrap_angle(a: np.ndarray) -> np.ndarray:
    """Angles wrapped to [-pi, pi)."""
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


def cardinal(yaw: np.ndarray) -> np.ndarray:
    """The nearest cardinal heading (multiple of 90°) in radians."""
    return np.round(np.asarray(yaw) / _HALF_PI) * _HALF_PI


@dataclass(frozen=True)
class MotionConfig:
    """Gains and limits of the primitives; times in simulated seconds."""

    control_period: float = 0.1  # s between controller updates (10 physics steps)
    forward_timeout: float = 4.0
    turn_timeout: float = 2.0
    position_tolerance: float = 0.004  # m
    heading_tolerance: float = np.radians(1.5)  # rad
    position_gain: float = 5.0  # 1/s
    lateral_gain: float = 8.0  # rad/m
    heading_gain: float = 7.0  # 1/s
    min_speed: float = 0.015  # m/s, so the approach never crawls

    def __post_init__(self):
        for name in ("control_period", "forward_timeout", "turn_timeout", "position_tolerance",
                     "heading_tolerance", "position_gain", "heading_gain"):
            if not getattr(self, name) > 0:
                raise ValueError(f"MotionConfig.{name} must be positive, got {getattr(self, name)}")


class PrimitiveController:
    """Vectorised controller: one primitive per robot, all robots at once.

    Runs every control period inside an env step, so it is written as a handful of whole-team
    numpy expressions; the heading's cosine and sine are fixed for a primitive and cached.
    """

    def __init__(self, n_robots: int, config: MotionConfig = MotionConfig()):
        self.config = config
        self.n = n_robots
        self.phase = np.zeros(n_robots, dtype=int)
        self.target = np.zeros((n_robots, 2))
        self.origin = np.zeros((n_robots, 2))
        self.heading = np.zeros(n_robots)
        self.elapsed = 0.0
        self.blocked = np.zeros(n_robots, dtype=bool)
        self._cos = np.ones(n_robots)
        self._sin = np.zeros(n_robots)

    def start(self, actions: np.ndarray, poses: np.ndarray, tile_centers, current_tiles: np.ndarray) -> None:
        """Begins one primitive per robot.

        Args:
          actions: (n,) ints in {FORWARD, TURN_LEFT, TURN_RIGHT}.
          poses: (n, 3) x, y, yaw.
          tile_centers: callable (ix, iy) -> (..., 2) world centres.
          current_tiles: (n, 2) tile under each robot.
        """
        heading = cardinal(poses[:, 2])
        step = np.rint(np.column_stack([np.cos(heading), np.sin(heading)])).astype(int)
        forward = actions == FORWARD
        self.origin = tile_centers(current_tiles[:, 0], current_tiles[:, 1])
        nxt = current_tiles + step
        self.target = np.where(forward[:, None], tile_centers(nxt[:, 0], nxt[:, 1]), self.origin)
        self.heading = heading + _HALF_PI * ((actions == TURN_LEFT).astype(float) - (actions == TURN_RIGHT))
        self._cos, self._sin = np.cos(self.heading), np.sin(self.heading)
        self.phase = np.where(forward, _DRIVE, _TURN)
        self.blocked = np.zeros(self.n, dtype=bool)
        self.elapsed = 0.0

    @property
    def done(self) -> bool:
        """True when every robot's primitive has ended."""
        return not self.phase.any()

    def command(self, poses: np.ndarray, in_contact: np.ndarray) -> np.ndarray:
        """Wheel speeds (n, 2) for the next control period; advances the primitives' phases.

        Args:
          poses: (n, 3) x, y, yaw now.
          in_contact: (n,) bool, robot touching a wall, an obstacle or another robot.
        """
        cfg = self.config
        phase = self.phase
        self.elapsed += cfg.control_period
        hit = (phase == _DRIVE) & (in_contact | (self.elapsed >= cfg.forward_timeout))
        if hit.any():  # blocked: back up to the tile the move started from
            phase[hit] = _RETURN
            self.target[hit] = self.origin[hit]
            self.blocked |= hit
        if self.elapsed >= cfg.forward_timeout + cfg.turn_timeout:
            phase[:] = _DONE

        dx = self.target[:, 0] - poses[:, 0]
        dy = self.target[:, 1] - poses[:, 1]
        along = dx * self._cos + dy * self._sin
        lateral = dy * self._cos - dx * self._sin
        moving = phase >= _DRIVE
        moving &= phase != _TURN
        turning = phase == _TURN

        speed = np.minimum(np.abs(along) * cfg.position_gain, epuck.MAX_LINEAR_SPEED)
        speed = np.copysign(np.maximum(speed, cfg.min_speed), along)
        steer = np.where(moving, np.copysign(0.5, speed) * np.arctan(cfg.lateral_gain * lateral), 0.0)
        heading_error = (self.heading + steer - poses[:, 2] + np.pi) % (2 * np.pi) - np.pi
        finished = moving & (np.abs(along) < cfg.position_tolerance)
        finished |= turning & ((np.abs(heading_error) < cfg.heading_tolerance) | (self.elapsed >= cfg.turn_timeout))
        phase[finished] = _DONE

        active = phase != _DONE
        linear = np.where(moving & active, speed, 0.0)
        angular = np.where(active, np.clip(cfg.heading_gain * heading_error, -epuck.MAX_SPIN_RATE,
                                           epuck.MAX_SPIN_RATE), 0.0)
        return epuck.wheel_speeds(linear, angular)
