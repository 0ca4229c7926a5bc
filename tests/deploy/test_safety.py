"""What a real arm may be asked: the workspace box, the speed ramp, the rotation rate, the watchdog."""

import numpy as np

from daa.deploy.safety import ArmLimits, Watchdog, limit_target, rotation_step
from daa.geometry import matrix_from_rotvec

EYE = np.eye(3)


def test_a_far_target_is_approached_at_a_ramped_speed_and_reached_without_overshoot():
    limits = ArmLimits(max_speed=0.2, max_acceleration=1.0)
    last, v = (np.array([0.0, 0.0, 1.0]), EYE, 1.0), np.zeros(3)
    target = (np.array([0.3, 0.0, 1.0]), EYE, 1.0)
    xs, speeds = [], []
    for _ in range(40):
        last, v = limit_target(target, last, v, 0.1, limits)
        xs.append(last[0][0])
        speeds.append(np.linalg.norm(v))
    np.testing.assert_allclose(speeds[:3], [0.1, 0.2, 0.2])  # +0.1 m/s a step up to the cap
    assert max(xs) <= 0.3 + 1e-12 and xs[-1] == 0.3  # reached, never passed
    assert all(b >= a for a, b in zip(xs, xs[1:], strict=False))


def test_positions_stay_in_the_box_and_grippers_in_range():
    limits = ArmLimits(max_speed=100.0, max_acceleration=1e4)
    (p, _, g), _ = limit_target((np.array([5.0, -5.0, 0.0]), EYE, 1.7), (np.array([0.0, 0.0, 1.0]), EYE, 1.0),
                                np.zeros(3), 0.1, limits)
    np.testing.assert_allclose(p, [limits.workspace_high[0], limits.workspace_low[1], limits.workspace_low[2]])
    assert g == 1.0


def test_rotation_is_limited_to_its_rate_along_the_geodesic():
    R_to = matrix_from_rotvec(np.array([0.0, 0.0, 1.0]))  # one radian about z
    R = rotation_step(EYE, R_to, 0.15)
    np.testing.assert_allclose(R, matrix_from_rotvec(np.array([0.0, 0.0, 0.15])), atol=1e-12)
    np.testing.assert_allclose(rotation_step(EYE, R_to, 2.0), R_to)
    half = matrix_from_rotvec(np.array([np.pi, 0.0, 0.0]))
    R = rotation_step(EYE, half, 0.1)
    assert np.isclose(np.arccos((np.trace(R) - 1) / 2), 0.1)


def test_the_watchdog_stops_once_when_commands_go_stale_and_rearms_on_a_command():
    now = [0.0]
    stops = []
    dog = Watchdog(0.25, lambda: stops.append(now[0]), clock=lambda: now[0])
    now[0] = 0.2
    assert not dog.check()
    now[0] = 0.3
    assert dog.check() and dog.check() and stops == [0.3]
    dog.feed()
    now[0] = 0.5
    assert not dog.check()
    now[0] = 0.6
    assert dog.check() and stops == [0.3, 0.6]
