"""The e-puck robot's specification: dimensions, wheel limits and infra-red response (no MuJoCo).

Numbers from the GCtronic specifications and the Webots E-puck PROTO.
"""

from __future__ import annotations

import numpy as np

BODY_RADIUS = 0.037  # m
WHEEL_RADIUS = 0.0205  # m
AXLE_LENGTH = 0.052  # m, distance between the wheels
MASS = 0.15  # kg
MAX_WHEEL_SPEED = 6.28  # rad/s
MAX_LINEAR_SPEED = MAX_WHEEL_SPEED * WHEEL_RADIUS  # ≈ 0.129 m/s
MAX_SPIN_RATE = 2 * MAX_LINEAR_SPEED / AXLE_LENGTH  # ≈ 4.95 rad/s
ENCODER_RESOLUTION = 0.00628  # rad
N_PROXIMITY = 8
PROXIMITY_NAMES = tuple(f"ps{i}" for i in range(N_PROXIMITY))

# The e-puck IR lookup table: distance from the sensor (m) -> raw reading, relative noise sigma.
IR_DISTANCE = np.array([0.0, 0.005, 0.01, 0.015, 0.02, 0.03, 0.04, 0.05, 0.06, 0.07])
IR_RAW = np.array([4095.0, 2133.33, 1465.73, 601.46, 383.84, 234.93, 158.03, 120.0, 104.09, 67.19])
IR_SIGMA = np.array([0.002, 0.003, 0.007, 0.0406, 0.0147, 0.0241, 0.0287, 0.0423, 0.0307, 0.049])
IR_RANGE = IR_DISTANCE[-1]
IR_MAX_RAW = 4095.0


def ir_raw(distance: np.ndarray, rng: np.random.RandomState | None = None) -> np.ndarray:
    """Raw IR readings (0..4095) for rangefinder distances in metres.

    A negative distance (no surface hit) or one beyond range reads as the table's far end.
    With ``rng``, each reading gets the table's relative Gaussian noise.
    """
    distance = np.asarray(distance, dtype=float)
    d = np.where((distance < 0) | (distance > IR_RANGE), IR_RANGE, distance)
    raw = np.interp(d, IR_DISTANCE, IR_RAW)
    if rng is not None:
        sigma = np.interp(d, IR_DISTANCE, IR_SIGMA)
        raw = raw * (1.0 + sigma * rng.standard_normal(raw.shape))
    return np.clip(raw, 0.0, IR_MAX_RAW)


def ir_distance_for_raw(raw: float) -> float:
    """The noiseless distance (m) at which a sensor reads ``raw``; the table is monotonic."""
    if raw >= IR_MAX_RAW:
        return 0.0
    if raw <= IR_RAW[-1]:
        return IR_RANGE
    return float(np.interp(raw, IR_RAW[::-1], IR_DISTANCE[::-1]))


def wheel_speeds(linear: float, angular: float) -> tuple[float, float]:
    """Wheel angular velocities [left, right] in rad/s for body velocities (m/s, rad/s).

    When a wheel would exceed the limit, both are scaled down together so the path's curvature
    stays. Plain floats: the primitives call this ~10 times per robot and env step.
    """
    spin = angular * (AXLE_LENGTH / 2)
    left, right = (linear - spin) / WHEEL_RADIUS, (linear + spin) / WHEEL_RADIUS
    scale = min(1.0, MAX_WHEEL_SPEED / max(abs(left), abs(right), 1e-12))
    return left * scale, right * scale
