import numpy as np

from daa.sim.gaze import GazeConfig, GazeModel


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
