import numpy as np
import pytest

from daa.data.schema import CameraIntrinsics, StereoCalibration
from daa.geometry import triangulate_gaze
from daa.vergence import Vergence, stereo_gaze_track

W, H = 640, 360
EYE = tuple(tuple(float(v) for v in row) for row in np.eye(4))
CAL = StereoCalibration(
    CameraIntrinsics(W, W, W / 2, H / 2, W, H), CameraIntrinsics(W, W, W / 2, H / 2, W, H),
    0.063, EYE, EYE,
)
CAMERA = np.array([W, W, W / 2, H / 2, W, H, 0.063])


def _depth(t_far: float, near: float | None = None) -> np.ndarray:
    d = np.full((H, W), int(1000 * t_far), np.uint16)
    if near is not None:  # an arm in front of the whole centre of the image
        d[H // 4 : 3 * H // 4, W // 4 : 3 * W // 4] = int(1000 * near)
    return d


def test_an_arm_passing_in_front_does_not_move_the_fixated_point():
    """The anchor stays on the object (1.3 m) while the arm (0.66 m) covers it, as long as
    the gaze stays in its fixation; measured anew each step it would jump onto the arm."""
    gaze = np.array([[0.5, 0.5], [0.505, 0.5], [0.51, 0.502]])
    depth = np.stack([_depth(1.3), _depth(1.3, near=0.66), _depth(1.3, near=0.66)])
    held = stereo_gaze_track(gaze, depth, CAL, 0.2, 0.5, 0.8)
    points = triangulate_gaze(held, CAMERA, np.eye(4))
    np.testing.assert_allclose(points[:, 2], 1.3, atol=1e-3)
    every_step = stereo_gaze_track(gaze, depth, CAL, 0.2, 0.0, 0.8)
    np.testing.assert_allclose(triangulate_gaze(every_step, CAMERA, np.eye(4))[1:, 2], 0.66, atol=1e-3)


def test_a_saccade_beyond_the_hold_measures_the_new_fixation():
    calls = []
    v = Vergence(CAL, side_frac=0.2, hold=0.5, fallback_depth=0.8)

    def measure(xy):
        calls.append(tuple(xy))
        return 1.0 if xy[0] < 0.6 else 2.0

    v([0.5, 0.5], measure)
    v([0.5 + 0.049, 0.5], measure)  # inside half a fovea side (0.1 of the width): held
    assert len(calls) == 1
    right = v([0.5 + 0.2, 0.5], measure)  # a saccade: the new point's depth
    assert len(calls) == 2
    assert right[2] == pytest.approx(0.7 - W * 0.063 / 2.0 / W)


def test_the_hold_is_a_square_in_image_units_and_a_lost_gaze_forgets_the_fixation():
    v = Vergence(CAL, side_frac=0.2, hold=0.5, fallback_depth=0.8)
    calls = []
    measure = lambda xy: calls.append(1) or 1.0  # noqa: E731
    v([0.5, 0.5], measure)
    v([0.5, 0.5 + 0.17], measure)  # 0.1 of the width is 0.178 of the height: still held
    assert len(calls) == 1
    assert np.isnan(v([np.nan, 0.5], measure)).all()
    v([0.5, 0.5], measure)
    assert len(calls) == 2


def test_no_depth_at_the_gaze_uses_the_fallback_depth():
    v = Vergence(CAL, side_frac=0.2, hold=0.5, fallback_depth=0.8)
    right = v([0.5, 0.5], lambda xy: float("nan"))
    assert right[2] == pytest.approx(0.5 - 0.063 / 0.8)
    with pytest.raises(ValueError, match="hold"):
        Vergence(CAL, 0.2, -1.0, 0.8)
