"""Discrete motion primitives, run closed loop on the wheels for every robot at once.

FORWARD drives to the centre of the next tile along the robot's cardinal heading; TURN_LEFT and
TURN_RIGHT rotate in place to the next cardinal heading. A blocked FORWARD (a contact) backs up to
the tile it started from. Each primitive ends when done, after backing up, or at its timeout.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from swarm_clean.core import epuck

FORWARD, TURN_LEFT, TURN_RIGHT = 0, 1, 2

_DONE, _DRIVE, _RETURN, _TURN = 0, 1, 2, 3
_HALF_PI = np.pi / 2


def wrap_angle(a):
    """Angles wrapped to [-pi, pi): a float for a float, an array for an array."""
    return (a + math.pi) % (2 * math.pi) - math.pi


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
    """One primitive per robot, all robots at once, updated every control period.

    The controller runs ~10 times per env step for every robot, on a handful of numbers each, so
    it is plain scalar Python (for a team of up to ~20 robots that beats numpy's per-call cost).
    FORWARD is a proportional approach along the heading with a lateral correction; a turn is a
    proportional rotation in place; both saturate at the e-puck's wheel-speed limit.
    """

    def __init__(self, n_robots: int, config: MotionConfig = MotionConfig()):
        self.config = config
        self.n = n_robots
        self.phase = [_DONE] * n_robots
        self.target = [(0.0, 0.0)] * n_robots
        self.origin = [(0.0, 0.0)] * n_robots
        self.heading = [0.0] * n_robots
        self.elapsed = 0.0

    def start(self, actions: np.ndarray, poses: np.ndarray, tile_centers, current_tiles: np.ndarray) -> None:
        """Begins one primitive per robot.

        Args:
          actions: (n,) ints in {FORWARD, TURN_LEFT, TURN_RIGHT}.
          poses: (n, 3) x, y, yaw.
          tile_centers: callable (ix, iy) -> (2,) world centre of a tile.
          current_tiles: (n, 2) tile under each robot.
        """
        self.origin, self.target, self.heading, self._axes, self.phase = [], [], [], [], []
        for action, (_, _, yaw), (ix, iy) in zip(np.asarray(actions).tolist(), poses.tolist(),
                                                 np.asarray(current_tiles).tolist()):
            quarter = round(yaw / _HALF_PI)  # the nearest cardinal heading, in quarter turns
            origin = tuple(tile_centers(ix, iy).tolist())
            if action == FORWARD:
                dx, dy = ((1, 0), (0, 1), (-1, 0), (0, -1))[quarter % 4]
                target = tuple(tile_centers(ix + dx, iy + dy).tolist())
            else:
                target = origin
                quarter += 1 if action == TURN_LEFT else -1
            heading = quarter * _HALF_PI
            self.origin.append(origin)
            self.target.append(target)
            self.heading.append(heading)
            self._axes.append((math.cos(heading), math.sin(heading)))
            self.phase.append(_DRIVE if action == FORWARD else _TURN)
        self.elapsed = 0.0

    def hold(self, robots) -> None:
        """Ends the primitives of ``robots`` (indices) now: they stand still for the rest of the step."""
        for i in robots:
            self.phase[i] = _DONE

    @property
    def done(self) -> bool:
        """True when every robot's primitive has ended."""
        return not any(self.phase)

    def command(self, poses, in_contact) -> list[tuple[float, float]]:
        """Wheel speeds [left, right] in rad/s per robot for the next control period.

        Advances each primitive's phase first: a FORWARD that touches something (or times out)
        backs up to the tile it started from; a primitive ends within tolerance or at its timeout.

        Args:
          poses: (n, 3) x, y, yaw now (an array or a list of triples).
          in_contact: (n,) bool, robot touching a wall, an obstacle or another robot.
        """
        cfg = self.config
        self.elapsed += cfg.control_period
        forward_over = self.elapsed >= cfg.forward_timeout
        turn_over = self.elapsed >= cfg.turn_timeout
        all_over = self.elapsed >= cfg.forward_timeout + cfg.turn_timeout
        speeds = [(0.0, 0.0)] * self.n
        for i, (x, y, yaw) in enumerate(poses.tolist() if isinstance(poses, np.ndarray) else poses):
            phase = self.phase[i]
            if phase == _DONE:
                continue
            if all_over:
                self.phase[i] = _DONE
                continue
            if phase == _DRIVE and (in_contact[i] or forward_over):
                phase = self.phase[i] = _RETURN
                self.target[i] = self.origin[i]
            c, s = self._axes[i]
            linear = 0.0
            if phase == _TURN:
                heading_error = wrap_angle(self.heading[i] - yaw)
                if abs(heading_error) < cfg.heading_tolerance or turn_over:
                    self.phase[i] = _DONE
                    continue
            else:
                dx, dy = self.target[i][0] - x, self.target[i][1] - y
                along, lateral = dx * c + dy * s, dy * c - dx * s
                if abs(along) < cfg.position_tolerance:
                    self.phase[i] = _DONE
                    continue
                linear = math.copysign(max(min(abs(along) * cfg.position_gain, epuck.MAX_LINEAR_SPEED),
                                           cfg.min_speed), along)
                steer = math.copysign(0.5, linear) * math.atan(cfg.lateral_gain * lateral)
                heading_error = wrap_angle(self.heading[i] + steer - yaw)
            angular = max(-epuck.MAX_SPIN_RATE, min(epuck.MAX_SPIN_RATE, cfg.heading_gain * heading_error))
            speeds[i] = epuck.wheel_speeds(linear, angular)
        return speeds

