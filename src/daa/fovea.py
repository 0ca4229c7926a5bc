"""The fovea, on the ground floor: its size, the crop that cuts it, and the rule it defines.

One place for every fact about the fovea, so that recording, training views, the model
and the controller cannot drift apart:

- `Fovea`, the one value of what a fovea is: its side as a fraction of the image width
  (the paper's 256 of 1280 px), its size in pixels as a network sees it, and the vergence
  hold that derives the right gaze. A run's config holds one (`DaaConfig.fovea`), and the
  same value goes to its training views (`ViewSettings.fovea`), the controller
  (`ControllerConfig.fovea`, taken from the policy) and the annotator
  (`AnnotatorConfig.fovea`), so none of them can crop at another side.
- The crop in two forms of one sampling: `crop_squares` on numpy uint8 frames (training
  views, the policies at test time, the annotator) and `crop_fovea` on batched torch
  tensors on the model's device (no per-sample loop). Both build the same sampling grid
  (`_crop_grid`) and call one `grid_sample`; a test pins them equal. Beside them the
  whole frame resized, the low-resolution global view, in the same two forms
  (`resize_frames`, `resize_global`).
- The dual-action rule (`dual_action_mode`): a frame is local-action (1) when an end
  effector of the state projects into the fovea window around the left gaze, else
  global-action (0). The simulator's experts label every recorded frame with it and the
  controller picks its mode with it at test time, so replaying a recorded episode through
  the controller reproduces its labels step by step (the `oracle` agent).

torch is imported on first use of a crop: the experts use the rule without it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from daa.errors import ConfigError
from daa.geometry import inside_fovea, invert_transform, normalize_pixels, project_points
from daa.rig import ARM_OFFSET, ARMS, StereoCalibration

if TYPE_CHECKING:
    import torch

SIDE_FRAC = 0.2
"""Default fovea side as a fraction of the image width (256 of 1280 px in the paper)."""


@dataclass(frozen=True)
class Fovea:
    """The foveated crop taken around the gaze from the full-resolution images."""

    side_frac: float = SIDE_FRAC
    """Side of the square crop as a fraction of the image width (256 of 1280 px)."""
    size: int = 256
    """Side in pixels of the crop as the network sees it (after resizing)."""
    vergence_hold: float = 0.5
    """The right gaze comes from the left one and the fixation's depth, measured where the
    gaze lands and held while it stays within this fraction of the fovea side
    (`daa.vergence`); the training views and the controller both use it. 0 measures
    every step."""

    def __post_init__(self):
        if not 1e-3 <= self.side_frac <= 1.0:
            raise ConfigError(f"fovea.side_frac must be in [0.001, 1], got {self.side_frac!r}")
        if isinstance(self.size, bool) or not isinstance(self.size, int) or self.size < 1:
            raise ConfigError(f"fovea.size must be a positive integer, got {self.size!r}")
        if not 0 <= self.vergence_hold <= 4:
            raise ConfigError(f"fovea.vergence_hold must be in [0, 4], got {self.vergence_hold!r}")

    def side_px(self, width: int) -> float:
        """Side of the crop in pixels of an image `width` wide."""
        return self.side_frac * width

GLOBAL, LOCAL = 0, 1
"""The two dual-action modes (the `dual_action` column's values)."""


# --- the crop, one sampling in two forms ----------------------------------------------------


def _crop_grid(centres: torch.Tensor, side_px: float, out_px: int, height: int,
               width: int) -> torch.Tensor:
    """`grid_sample` grid [B, S, S, 2] of square crops of `side_px` image pixels centred on
    `centres` [B, 2] (x, y in [0, 1] of width / height), S = out_px output pixels.

    Output pixel i's centre lies at (i + 0.5) / S * side - side / 2 image pixels from the
    centre, mapped to grid_sample's [-1, 1] with align_corners=False (pixel edges).
    """
    import torch

    b = centres.shape[0]
    steps = (torch.arange(out_px, dtype=centres.dtype, device=centres.device) + 0.5) / out_px \
        * side_px - side_px / 2
    xs = centres[:, 0:1] * width + steps[None]  # (B, S) image pixels
    ys = centres[:, 1:2] * height + steps[None]
    gx = (2 * xs / width - 1)[:, None, :].expand(b, out_px, out_px)
    gy = (2 * ys / height - 1)[:, :, None].expand(b, out_px, out_px)
    return torch.stack([gx, gy], dim=-1)


def _sample(images: torch.Tensor, grid: torch.Tensor) -> torch.Tensor:
    """Bilinear samples of [B, 3, H, W] at `grid`; outside the image is zero (black)."""
    import torch.nn.functional as F

    return F.grid_sample(images, grid, mode="bilinear", padding_mode="zeros", align_corners=False)


def to_chw_float(images: np.ndarray) -> torch.Tensor:
    """(B, H, W, 3) uint8 -> (B, 3, H, W) float32 in [0, 255]."""
    import torch

    return torch.from_numpy(np.ascontiguousarray(images)).permute(0, 3, 1, 2).float()


def _to_uint8_hwc(x: torch.Tensor) -> np.ndarray:
    """(B, 3, H, W) float in [0, 255] -> (B, H, W, 3) uint8, rounded."""
    import torch

    return x.round().clamp(0, 255).to(torch.uint8).permute(0, 2, 3, 1).numpy()


def crop_squares(images: np.ndarray, centres: np.ndarray, side_px: float, out_px: int) -> np.ndarray:
    """Square crops of `side_px` image pixels centred on `centres`, resized to `out_px`.

    images: (B, H, W, 3) uint8; centres: (B, 2) x, y in [0, 1] of width / height ->
    (B, out_px, out_px, 3) uint8. Bilinear; outside the image is black (zeros). The side
    is in pixels, not a fraction, so a view store can cut its crops with a margin.
    """
    import torch

    b, h, w, _ = images.shape
    c = torch.as_tensor(centres, dtype=torch.float32).reshape(b, 2)
    return _to_uint8_hwc(_sample(to_chw_float(images), _crop_grid(c, side_px, out_px, h, w)))


def _as_float_images(images: torch.Tensor) -> torch.Tensor:
    """uint8 [B,3,H,W] in 0..255 or float in [0,1] -> float in [0,1]."""
    import torch

    if images.dtype == torch.uint8:
        return images.float() / 255.0
    return images if images.is_floating_point() else images.float()


def crop_fovea(images: torch.Tensor, gaze_xy: torch.Tensor, side_frac: float,
               out_size: int) -> torch.Tensor:
    """Square crops [B,3,S,S] centred on the gaze, S = out_size, float in [0, 1].

    images: [B,3,H,W], uint8 or float in [0,1]. gaze_xy: [B,2] normalised (x of the width,
    y of the height, origin top-left); a NaN gaze (eye lost) crops the image centre.
    The crop's side is `side_frac * W` pixels, resampled bilinearly to S x S (the sampling
    of `crop_squares`); pixels outside the image are zero.
    """
    import torch

    x = _as_float_images(images)
    _, _, h, w = x.shape
    g = torch.nan_to_num(gaze_xy.to(x.dtype), nan=0.5)
    return _sample(x, _crop_grid(g, side_frac * w, out_size, h, w))


def crop_fovea_pair(left: torch.Tensor, right: torch.Tensor, gaze: torch.Tensor, side_frac: float,
                    out_size: int) -> tuple[torch.Tensor, torch.Tensor]:
    """Left and right crops from the 4-D gaze [B, 4] (left x, y, right x, y) in one call."""
    import torch

    both = crop_fovea(
        torch.cat([left, right]), torch.cat([gaze[:, 0:2], gaze[:, 2:4]]), side_frac, out_size
    )
    return both[: left.shape[0]], both[left.shape[0]:]


def _resize(x: torch.Tensor, height: int, width: int) -> torch.Tensor:
    import torch.nn.functional as F

    return F.interpolate(x, size=(height, width), mode="bilinear", antialias=True,
                         align_corners=False)


def resize_frames(images: np.ndarray, height: int, width: int) -> np.ndarray:
    """Antialiased bilinear resize: (B, H, W, 3) uint8 -> (B, height, width, 3) uint8.

    The gaze predictor's global view and, for the No-gaze ablation (`vision="global"`),
    the S x S whole frames that replace the fovea."""
    return _to_uint8_hwc(_resize(to_chw_float(images), height, width))


def resize_global(images: torch.Tensor, height: int, width: int) -> torch.Tensor:
    """The batched torch form of `resize_frames`: [B,3,H,W] -> float [B,3,height,width] in [0,1]."""
    x = _as_float_images(images)
    if x.shape[-2:] == (height, width):
        return x
    return _resize(x, height, width)


# --- the dual-action rule -------------------------------------------------------------------


def end_effector_xy(state: np.ndarray, calibration: StereoCalibration,
                    arms: Sequence[str] = ARMS) -> tuple[np.ndarray, np.ndarray]:
    """Left-image positions [len(arms), 2] (normalised) and depths of the arms' end effectors."""
    K = calibration.left.matrix()
    cam_from_world = invert_transform(np.asarray(calibration.world_from_left, dtype=np.float64))
    state = np.asarray(state, np.float64)
    points = np.stack([state[ARM_OFFSET[a] : ARM_OFFSET[a] + 3] for a in arms])
    uv, z = project_points(points, cam_from_world, K)
    return normalize_pixels(uv, calibration.left.width, calibration.left.height), z


def dual_action_mode(state: np.ndarray, gaze_left: np.ndarray, calibration: StereoCalibration,
                     side_frac: float) -> int:
    """LOCAL when either end effector of the 20-D `state` is inside the fovea around the
    left gaze (x, y in [0, 1]), else GLOBAL; a lost (NaN) gaze gives GLOBAL.

    Both arms, not only the one the instruction names: the controller cannot know which
    arm acts, and the rule must be the same on both sides of the recording.
    """
    xy, z = end_effector_xy(state, calibration)
    aspect = calibration.left.width / calibration.left.height
    gaze = np.asarray(gaze_left, np.float64).reshape(1, 2)
    inside = inside_fovea(xy, gaze, side_frac, aspect) & (z > 0)
    return LOCAL if bool(np.any(inside)) else GLOBAL
