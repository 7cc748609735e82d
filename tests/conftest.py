"""Shared fixtures: small arenas keep the physics tests quick."""

import numpy as np
import pytest

import swarm_clean as sc


@pytest.fixture
def open_arena():
    """A 5 x 5 floor without obstacles, one dirty tile in a corner (a clean floor would end the episode at once)."""
    return sc.ArenaSpec(rows=5, cols=5, dirt=[(4, 4)], obstacles="none")


def heading_deg(env, i=0):
    """Robot i's yaw in degrees, in [-180, 180)."""
    return float(np.degrees(env.physics.robot_pose(i)[2]))
