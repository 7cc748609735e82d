"""The e-puck drives and senses like the real robot."""

import numpy as np
import pytest

import swarm_clean as sc
from swarm_clean.core import epuck
from swarm_clean.sim.motion import wrap_angle


def _wheel_env(arena, pose):
    env = sc.make_env(arena, 1, action_mode="wheels", start_poses=[pose], seed=0)
    env.reset()
    return env


def test_full_speed_straight_is_about_0_128_m_per_s():
    env = _wheel_env(sc.ArenaSpec(dirt=[(9, 9)], obstacles="none"), (1, 5, 0))
    physics = env.physics
    physics.set_wheel_speeds(np.array([[6.28, 6.28]]))
    physics.advance(50)
    x0 = physics.robot_pose(0)[0]
    physics.advance(100)
    assert physics.robot_pose(0)[0] - x0 == pytest.approx(0.128, rel=0.05)


def test_spin_in_place_is_about_4_9_rad_per_s():
    env = _wheel_env(sc.ArenaSpec(dirt=[(9, 9)], obstacles="none"), (5, 5, 0))
    physics = env.physics
    physics.set_wheel_speeds(np.array([[-6.28, 6.28]]))
    physics.advance(30)
    yaw0 = physics.robot_pose(0)[2]
    physics.advance(20)
    rate = wrap_angle(physics.robot_pose(0)[2] - yaw0) / 0.2
    assert rate == pytest.approx(4.9, rel=0.05)
    np.testing.assert_allclose(physics.robot_pose(0)[:2], env.task.layout.tile_center(5, 5), atol=0.005)


def test_wheel_commands_are_clipped_to_the_motor_limit():
    env = _wheel_env(sc.ArenaSpec(dirt=[(9, 9)], obstacles="none"), (5, 5, 0))
    env.physics.set_wheel_speeds(np.array([[50.0, -50.0]]))
    np.testing.assert_allclose(env.physics.data.ctrl[:2], [6.28, -6.28])


def test_ir_lookup_table_values():
    np.testing.assert_allclose(epuck.ir_raw(np.array([0.0, 0.01, 0.07])), [4095, 1465.73, 67.19])
    np.testing.assert_allclose(epuck.ir_raw(np.array([-1.0, 0.5])), [67.19, 67.19])  # nothing in range
    assert epuck.ir_raw(np.array([0.025])) == pytest.approx((383.84 + 234.93) / 2)
    assert epuck.ir_distance_for_raw(1465.73) == pytest.approx(0.01)


def test_ir_reads_the_table_value_close_to_a_wall_and_far_value_in_open_space():
    arena = sc.ArenaSpec(dirt=[(9, 9)], obstacles="none")
    env = sc.make_env(arena, 1, start_poses=[(5, 5, 0)], seed=0)
    env.reset()
    physics = env.physics
    open_space = env.task.get_observation(physics)[0]["proximity"]
    np.testing.assert_allclose(open_space, 67.19, rtol=0.25)  # 5 sigma of the far-end noise

    wall_x = arena.cols * arena.tile_size / 2
    gap = 0.015  # ps0/ps7 sit 0.030 m ahead of the centre; put them 1.5 cm from the east wall
    physics.place_robot(0, wall_x - 0.030 - gap, 0.1, 0.0)
    physics.forward()
    distances = physics.proximity_distances()[0]
    for sensor in (0, 7):  # 17° off the wall normal
        assert distances[sensor] == pytest.approx(gap / np.cos(np.radians(17.15)), abs=0.001)
    readings = np.array([env.task.get_observation(physics)[0]["proximity"] for _ in range(200)])
    expected = np.interp(distances[[0, 7]], epuck.IR_DISTANCE, epuck.IR_RAW)
    np.testing.assert_allclose(readings[:, [0, 7]].mean(axis=0), expected, rtol=0.02)
    assert readings[:, [0, 7]].std(axis=0).min() > 1.0  # noisy, as the real sensor
    assert readings[:, [3, 4]].mean() < 80  # the back sensors still see nothing
