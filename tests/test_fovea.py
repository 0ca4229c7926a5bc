import numpy as np
import pytest
import torch

from daa.data.schema import CameraIntrinsics, StereoCalibration
from daa.data.views import ViewSettings
from daa.errors import ConfigError
from daa.fovea import (
    GLOBAL,
    LOCAL,
    SIDE_FRAC,
    Fovea,
    crop_fovea,
    crop_fovea_pair,
    crop_squares,
    dual_action_mode,
    resize_frames,
    resize_global,
    to_chw_float,
)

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


# --- the crop: one sampling, a numpy and a batched torch form ------------------------------


def _image(b=1, h=50, w=100):
    return torch.rand(b, 3, h, w)


def test_numpy_and_torch_crops_are_the_same_crop():
    """The pin between the two forms: the torch crop of the same frames, rounded as the
    numpy form rounds, is the numpy crop bit for bit (float input in 0..255 passes
    through), and from uint8 input it differs only by that rounding."""
    rng = np.random.default_rng(0)
    images = rng.integers(0, 256, size=(3, 36, 64, 3), dtype=np.uint8)
    centres = np.array([[0.5, 0.5], [0.05, 0.9], [0.97, 0.1]], dtype=np.float32)
    side_frac, size = 0.3, 12
    want = crop_squares(images, centres, side_frac * 64, size)
    exact = crop_fovea(to_chw_float(images), torch.from_numpy(centres), side_frac, size)
    assert np.array_equal(exact.round().clamp(0, 255).to(torch.uint8).permute(0, 2, 3, 1).numpy(), want)
    unit = crop_fovea(torch.from_numpy(images).permute(0, 3, 1, 2), torch.from_numpy(centres),
                      side_frac, size)
    assert np.abs((unit * 255).permute(0, 2, 3, 1).numpy() - want).max() <= 0.51


def test_numpy_and_torch_resizes_are_the_same_resize():
    images = np.random.default_rng(1).integers(0, 256, size=(2, 72, 128, 3), dtype=np.uint8)
    want = resize_frames(images, 36, 64)
    got = resize_global(torch.from_numpy(images).permute(0, 3, 1, 2), 36, 64)
    assert got.shape == (2, 3, 36, 64) and got.dtype == torch.float32 and got.max() <= 1
    assert np.abs((got * 255).permute(0, 2, 3, 1).numpy() - want).max() <= 0.51


def test_crop_squares_at_unit_scale_copies_the_pixels_around_the_centre():
    img = np.arange(20 * 20 * 3, dtype=np.int64).reshape(1, 20, 20, 3) % 256
    crop = crop_squares(img.astype(np.uint8), np.array([[0.5, 0.5]]), 4, 4)
    assert np.array_equal(crop[0], img[0, 8:12, 8:12].astype(np.uint8))


def test_crop_squares_outside_the_image_is_black():
    img = np.full((1, 10, 10, 3), 200, np.uint8)
    crop = crop_squares(img, np.array([[0.0, 0.0]]), 4, 4)
    assert crop[0, 0, 0].tolist() == [0, 0, 0] and crop[0, 3, 3].tolist() == [200, 200, 200]


def test_centre_crop_at_native_size_copies_the_pixels():
    img = _image()
    crop = crop_fovea(img, torch.tensor([[0.5, 0.5]]), side_frac=0.2, out_size=20)
    assert crop.shape == (1, 3, 20, 20)
    assert torch.allclose(crop, img[:, :, 15:35, 40:60], atol=1e-5)


def test_crop_at_a_corner_is_zero_outside_the_image():
    img = _image()
    crop = crop_fovea(img, torch.tensor([[0.0, 0.0]]), side_frac=0.2, out_size=20)
    assert crop[:, :, :10, :].abs().max() < 1e-5
    assert crop[:, :, :, :10].abs().max() < 1e-5
    assert torch.allclose(crop[:, :, 10:, 10:], img[:, :, :10, :10], atol=1e-5)


def test_crop_at_the_far_border_keeps_the_gaze_centred():
    img = _image()
    crop = crop_fovea(img, torch.tensor([[1.0, 1.0]]), side_frac=0.2, out_size=20)
    assert torch.allclose(crop[:, :, :10, :10], img[:, :, -10:, -10:], atol=1e-5)
    assert crop[:, :, 10:, :].abs().max() < 1e-5
    assert crop[:, :, :, 10:].abs().max() < 1e-5


def test_batch_crops_match_one_by_one_crops():
    img = _image(b=3)
    gaze = torch.tensor([[0.1, 0.9], [0.5, 0.3], [0.95, 0.02]])
    batch = crop_fovea(img, gaze, 0.3, 16)
    for i in range(3):
        assert torch.allclose(batch[i], crop_fovea(img[i : i + 1], gaze[i : i + 1], 0.3, 16)[0])


def test_uint8_images_are_scaled_to_unit_range_and_lost_gaze_crops_the_centre():
    img = (torch.rand(1, 3, 50, 100) * 255).to(torch.uint8)
    crop = crop_fovea(img, torch.tensor([[float("nan"), float("nan")]]), 0.2, 20)
    assert torch.allclose(crop, img[:, :, 15:35, 40:60].float() / 255, atol=1e-5)


def test_pair_uses_each_eyes_gaze():
    left, right = _image(b=2), _image(b=2)
    gaze = torch.tensor([[0.2, 0.5, 0.7, 0.5], [0.5, 0.5, 0.4, 0.6]])
    cl, cr = crop_fovea_pair(left, right, gaze, 0.2, 20)
    assert torch.allclose(cl, crop_fovea(left, gaze[:, :2], 0.2, 20))
    assert torch.allclose(cr, crop_fovea(right, gaze[:, 2:], 0.2, 20))


def test_every_default_fovea_side_is_the_one_constant():
    from daa.config import AnnotatorConfig, preset
    from daa.eval.controller import ControllerConfig
    from daa.sim.config import SimConfig

    sides = {Fovea().side_frac, AnnotatorConfig().fovea.side_frac, ViewSettings().fovea.side_frac,
             ControllerConfig().fovea.side_frac, SimConfig().fovea_frac,
             *(preset(p).fovea.side_frac for p in ("tiny", "small", "paper"))}
    assert sides == {SIDE_FRAC}


def test_one_fovea_value_goes_from_the_config_to_the_views_and_the_controller():
    from daa.config import preset
    from daa.eval.controller import ControllerConfig
    from daa.train.trainer import view_settings

    cfg = preset("tiny").override(["fovea.side_frac=0.3", "fovea.vergence_hold=0.25"])
    views = view_settings(cfg)
    assert views.fovea is cfg.fovea
    assert ViewSettings.from_key(views.key_dict()) == views  # a store's view.json reads back
    policy = type("Trained", (), {"fovea": cfg.fovea})()
    assert ControllerConfig().trained_with(policy).fovea == cfg.fovea
    with pytest.raises(ConfigError, match="fovea.size"):
        Fovea(size=0)
