import numpy as np

from daa.data.schema import CameraIntrinsics, StereoCalibration
from daa.fovea import GLOBAL, LOCAL, dual_action_mode

W, H = 640, 360
EYE = tuple(tuple(float(v) for v in row) for row in np.eye(4))
# Camera at the world origin looking along +z: a point (x, y, 1) lands at (0.5 + x fx/W, ...).
CAL = StereoCalibration(
    CameraIntrinsics(W, W, W / 2, H / 2, W, H), CameraIntrinsics(W, W, W / 2, H / 2, W, H),
    0.063, EYE, EYE,
)
CENTRE = np.array([0.5, 0.5])


def state(left=(0.0, 0.0, 1.0), right=(3.0, 0.0, 1.0)) -> np.ndarray:
    arm = lambda p: np.concatenate([p, [1, 0, 0, 0, 1, 0], [0.5]])  # noqa: E731
    return np.concatenate([arm(np.asarray(left, float)), arm(np.asarray(right, float))])


def test_local_inside_the_fovea_square_and_global_outside():
    # the window is 0.2 of the width wide (0.1 each side) and 0.2 * 16/9 of the height tall
    assert dual_action_mode(state(left=(0.09, 0.0, 1.0)), CENTRE, CAL, 0.2) == LOCAL
    assert dual_action_mode(state(left=(0.11, 0.0, 1.0)), CENTRE, CAL, 0.2) == GLOBAL
    assert dual_action_mode(state(left=(0.0, 0.17 * H / W, 1.0)), CENTRE, CAL, 0.2) == LOCAL
    assert dual_action_mode(state(left=(0.0, 0.18 * H / W, 1.0)), CENTRE, CAL, 0.2) == GLOBAL


def test_either_arm_counts_and_a_lost_gaze_is_global():
    assert dual_action_mode(state(left=(3.0, 0.0, 1.0), right=(0.0, 0.0, 1.0)), CENTRE, CAL, 0.2) == LOCAL
    assert dual_action_mode(state(), np.full(2, np.nan), CAL, 0.2) == GLOBAL


def test_points_behind_the_camera_are_never_inside():
    assert dual_action_mode(state(left=(0.0, 0.0, -1.0)), CENTRE, CAL, 0.2) == GLOBAL
