"""Video overlays show what the policy was given: the fovea window and, enlarged, its content."""

from __future__ import annotations

import numpy as np

from daa.eval.draw import draw_overlay


def test_the_fovea_inset_shows_the_window_around_the_gaze():
    image = np.zeros((90, 160, 3), np.uint8)
    image[40:50, 30:40] = (0, 0, 255)  # a blue cube at (35, 45), far from the inset's corner
    gaze = np.array([35 / 160, 45 / 90, np.nan, np.nan])
    with_inset = draw_overlay(image, gaze, 1, side_frac=0.2)
    without = draw_overlay(image, gaze, 1, side_frac=0.2, inset=0.0)
    corner = (slice(3, 36), slice(160 - 37, 158))  # the inset: 0.4 x 90 = 36 px
    assert with_inset.shape == image.shape
    blue = (with_inset[corner][..., 2] > 200) & (with_inset[corner][..., 0] < 50)
    assert blue.mean() > 0.06  # the 10-px cube: a tenth of the 32-px window
    assert not ((without[corner][..., 2] > 200) & (without[corner][..., 0] < 50)).any()
    lost = draw_overlay(image, np.full(4, np.nan), 0, side_frac=0.2)
    assert not (lost[corner][..., 2] > 200).any()  # no gaze, no inset
