"""Depth at the gaze point, for triangulating the right gaze from the left one.

Two sources: a depth image aligned to the left camera (the simulator's render, a stereo
camera's depth output), or, without one, block matching of the rectified stereo pair
along the gaze's image row. Both return metres along the optical axis, NaN where no
depth can be measured (the caller falls back to a default depth).
"""

from __future__ import annotations

import numpy as np

from daa.vergence import depth_from_map

__all__ = ["depth_from_map", "depth_from_stereo"]


def depth_from_stereo(
    left: np.ndarray,
    right: np.ndarray,
    xy: np.ndarray,
    fx: float,
    baseline: float,
    half: int = 7,
    max_disparity_frac: float = 0.25,
) -> float:
    """Depth (m) at normalised left-image `xy` by sum-of-absolute-differences block matching.

    left, right: H x W x 3 uint8 rectified images; fx in pixels of this image size. The
    (2*half+1)^2 patch around the point is searched in the right image at disparities
    0 .. max_disparity_frac * W along the same row; Z = fx * B / d. NaN where the patch
    leaves the image, the best disparity is 0, or the patch has no texture.
    """
    h, w = left.shape[:2]
    x, y = float(xy[0]), float(xy[1])
    if not (np.isfinite(x) and np.isfinite(y)):
        return float("nan")
    c, r = int(x * w), int(y * h)
    if r - half < 0 or r + half >= h or c - half < 0 or c + half >= w:
        return float("nan")
    gl = left[r - half : r + half + 1].astype(np.float32).mean(-1)
    gr = right[r - half : r + half + 1].astype(np.float32).mean(-1)
    patch = gl[:, c - half : c + half + 1]
    if patch.std() < 2.0:  # flat patch: any disparity matches
        return float("nan")
    max_d = min(int(max_disparity_frac * w), c - half)
    if max_d < 1:
        return float("nan")
    # windows[d] = the right-image patch at column c - d
    cols = np.arange(c - half, c + half + 1)[None, :] - np.arange(max_d + 1)[:, None]
    windows = gr[:, cols]  # [2h+1, D+1, 2h+1]
    cost = np.abs(windows - patch[:, None, :]).sum(axis=(0, 2))
    d = int(np.argmin(cost))
    if d == 0:
        return float("nan")
    # sub-pixel refinement by a parabola through the neighbouring costs
    if 0 < d < max_d:
        c0, c1, c2 = cost[d - 1], cost[d], cost[d + 1]
        denom = c0 - 2 * c1 + c2
        d = d + (0.5 * (c0 - c2) / denom if denom > 0 else 0.0)
    return float(fx * baseline / d)
