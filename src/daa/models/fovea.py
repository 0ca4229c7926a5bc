"""Foveated vision: a high-resolution square crop around the gaze, for the whole batch at once.

Foveation is why the policy can see fine detail at all: 1280x720 pixels shrink to a
256x256 crop around the gaze (the paper), while the low-resolution global view
(`resize_global`) keeps only enough to choose where to look. One `grid_sample` call
crops and resizes every image of the batch on its device; outside the image the crop
is zero (black), so a gaze near a border keeps the crop centred on it.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F


def _as_float_images(images: torch.Tensor) -> torch.Tensor:
    """uint8 [B,3,H,W] in 0..255 or float in [0,1] -> float in [0,1]."""
    if images.dtype == torch.uint8:
        return images.float() / 255.0
    return images if images.is_floating_point() else images.float()


def crop_fovea(
    images: torch.Tensor, gaze_xy: torch.Tensor, side_frac: float = 0.2, out_size: int = 256
) -> torch.Tensor:
    """Square crops [B,3,S,S] centred on the gaze, S = out_size.

    images: [B,3,H,W], uint8 or float in [0,1]. gaze_xy: [B,2] normalised (x of the width,
    y of the height, origin top-left); a NaN gaze (eye lost) crops the image centre.
    The crop's side is `side_frac * W` pixels, resampled bilinearly to S x S; pixels
    outside the image are zero.
    """
    x = _as_float_images(images)
    b, _, h, w = x.shape
    g = torch.nan_to_num(gaze_xy.to(x.dtype), nan=0.5)
    side = side_frac * w  # pixels
    # affine_grid maps output [-1,1] to input [-1,1] (align_corners=False: pixel edges)
    theta = torch.zeros(b, 2, 3, dtype=x.dtype, device=x.device)
    theta[:, 0, 0] = side / w
    theta[:, 1, 1] = side / h
    theta[:, 0, 2] = 2.0 * g[:, 0] - 1.0
    theta[:, 1, 2] = 2.0 * g[:, 1] - 1.0
    grid = F.affine_grid(theta, [b, 3, out_size, out_size], align_corners=False)
    return F.grid_sample(x, grid, mode="bilinear", padding_mode="zeros", align_corners=False)


def crop_fovea_pair(
    left: torch.Tensor, right: torch.Tensor, gaze: torch.Tensor, side_frac: float, out_size: int
) -> tuple[torch.Tensor, torch.Tensor]:
    """Left and right crops from the 4-D gaze [B, 4] (left x, y, right x, y) in one call."""
    both = crop_fovea(
        torch.cat([left, right]), torch.cat([gaze[:, 0:2], gaze[:, 2:4]]), side_frac, out_size
    )
    return both[: left.shape[0]], both[left.shape[0]:]


def resize_global(images: torch.Tensor, height: int, width: int) -> torch.Tensor:
    """The whole frame resized (antialiased) to height x width, float in [0,1].

    Gives the gaze predictor's 144x256 input and, for the No-gaze ablation
    (`vision="global"`), the S x S whole-image input that replaces the fovea."""
    x = _as_float_images(images)
    if x.shape[-2:] == (height, width):
        return x
    return F.interpolate(x, size=(height, width), mode="bilinear", antialias=True, align_corners=False)
