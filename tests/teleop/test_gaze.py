"""The pointer is the left gaze; the right gaze follows from the depth there."""

import numpy as np
import pytest

from daa.teleop.gaze import PageGaze, stereo_gaze
from daa.teleop.inputs import InputError


def test_the_pointer_is_the_gaze_and_off_the_image_it_is_lost():
    g = PageGaze()
    assert np.all(np.isnan(g.left_gaze()))
    g.update({"x": 0.25, "y": 0.75})
    np.testing.assert_allclose(g.left_gaze(), [0.25, 0.75])
    g.update({"x": 1.2, "y": 0.5})
    assert np.all(np.isnan(g.left_gaze()))
    g.update({"x": None, "y": None})
    assert np.all(np.isnan(g.left_gaze()))
    with pytest.raises(InputError, match="finite"):
        g.update({"x": "left", "y": 0.5})


def test_right_gaze_is_shifted_by_the_disparity_at_the_depth():
    from daa.sim.camera import StereoRig, calibration

    cal = calibration(StereoRig(), 320, 180)
    g = stereo_gaze(np.array([0.5, 0.4]), 1.0, cal)
    expected = 0.5 - cal.left.fx * cal.baseline / 1.0 / 320
    np.testing.assert_allclose(g, [0.5, 0.4, expected, 0.4], rtol=1e-6)
    assert np.all(np.isnan(stereo_gaze(np.full(2, np.nan), 1.0, cal)))
