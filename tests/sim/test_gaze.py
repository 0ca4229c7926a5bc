import numpy as np

from daa.sim.gaze import GazeConfig, GazeModel, dual_action_label


def test_label_is_one_inside_the_fovea_square_and_zero_outside():
    gaze = np.array([0.5, 0.5, 0.45, 0.5])
    aspect = 640 / 360  # a 0.2-wide square is 0.2 * 16/9 tall in normalised units
    assert dual_action_label(np.array([[0.59, 0.5]]), gaze, 0.2, aspect) == 1
    assert dual_action_label(np.array([[0.61, 0.5]]), gaze, 0.2, aspect) == 0
    assert dual_action_label(np.array([[0.5, 0.5 + 0.17]]), gaze, 0.2, aspect) == 1
    assert dual_action_label(np.array([[0.5, 0.5 + 0.18]]), gaze, 0.2, aspect) == 0


def test_label_counts_any_acting_arm_and_nan_gaze_is_global():
    gaze = np.array([0.5, 0.5, 0.45, 0.5])
    assert dual_action_label(np.array([[0.0, 0.0], [0.52, 0.48]]), gaze, 0.2, 16 / 9) == 1
    assert dual_action_label(np.array([[0.5, 0.5]]), np.full(4, np.nan), 0.2, 16 / 9) == 0


def _project(p):
    p = np.asarray(p, float)
    return p[..., :2], p[..., :2] - np.array([0.01, 0.0])


def test_gaze_keeps_its_fixation_offset_until_the_target_changes():
    model = GazeModel(GazeConfig(fixation_sigma=0.01, jitter_sigma=0.0), np.random.default_rng(0))
    a = model.attend("object", np.zeros(3), _project)
    b = model.attend("object", np.zeros(3), _project)
    c = model.attend("target", np.zeros(3), _project)
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a, c)
    np.testing.assert_allclose(a[2:], a[:2] - np.array([0.01, 0.0]), atol=1e-6)


def test_dropout_gives_nan_gaze():
    model = GazeModel(GazeConfig(dropout=1.0), np.random.default_rng(0))
    assert np.isnan(model.attend("object", np.zeros(3), _project)).all()
