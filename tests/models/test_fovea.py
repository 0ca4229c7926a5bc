import torch

from daa.models.fovea import crop_fovea, crop_fovea_pair, resize_global


def _image(b=1, h=50, w=100):
    return torch.rand(b, 3, h, w)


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


def test_resize_global_gives_the_requested_size():
    out = resize_global((torch.rand(2, 3, 72, 128) * 255).to(torch.uint8), 36, 64)
    assert out.shape == (2, 3, 36, 64) and out.dtype == torch.float32 and out.max() <= 1


def test_crop_fovea_samples_exactly_like_the_training_view_crops():
    """Training views crop with numpy-side `crop_squares`; the model-side crop must agree."""
    import numpy as np

    from daa.data.views import crop_squares

    rng = np.random.default_rng(0)
    images = rng.integers(0, 256, size=(3, 36, 64, 3), dtype=np.uint8)
    centres = np.array([[0.5, 0.5], [0.05, 0.9], [0.97, 0.1]], dtype=np.float32)
    side_frac, size = 0.3, 12
    want = crop_squares(images, centres, side_frac * 64, size).astype(np.float32)
    got = crop_fovea(torch.from_numpy(images).permute(0, 3, 1, 2), torch.from_numpy(centres), side_frac, size)
    got = (got * 255).permute(0, 2, 3, 1).numpy()
    assert np.abs(got - want).max() <= 0.51  # the views round to uint8
