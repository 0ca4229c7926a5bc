"""Vergence: the right eye's gaze from the left one and the depth of the fixation.

The paper computes the right gaze from the predicted left gaze and the stereo depth there
(x_r = x_l - f B / Z). Measured anew every step, that depth is the depth of whatever is in
front of the fixated object, and in a reach the arm itself comes between camera and
object: on the demonstrations the stereo gaze so computed triangulates to a point a median
90-580 mm from the recorded one on four of six task groups (grasp 576, pick 270, thread
314, move-bowl 91), because it lands on the arm. The policy's gaze anchor, its strongest
input, then jumps onto its own arm just as the local phase starts.

A fixation's depth is therefore measured when the gaze lands (a saccade) and held while
the left gaze stays within `hold` of the fovea side of where it landed, as eyes keep
their vergence through a fixation whatever passes in front. The controller applies the
rule step by step (`Vergence`); the training views apply it to the recorded left gaze
and depth (`stereo_gaze_track`), so that the stereo gaze the policy is trained on is the
one it is given at execution.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from daa.geometry import right_gaze_from_left
from daa.rig import StereoCalibration

FALLBACK_DEPTH = 0.8
"""Depth (m) assumed where none can be measured at the left gaze (the table's distance)."""


def depth_from_map(depth_mm: np.ndarray, xy: np.ndarray, radius: int = 2) -> float:
    """Median of the valid (non-zero) depths in a (2r+1)^2 patch at normalised `xy`, in m.

    depth_mm: H x W uint16 millimetres, 0 = no depth. NaN outside the image or with no
    valid depth in the patch.
    """
    h, w = depth_mm.shape[:2]
    x, y = float(xy[0]), float(xy[1])
    if not (np.isfinite(x) and np.isfinite(y) and 0 <= x < 1 and 0 <= y < 1):
        return float("nan")
    c, r = int(x * w), int(y * h)
    patch = depth_mm[max(0, r - radius) : r + radius + 1, max(0, c - radius) : c + radius + 1]
    valid = patch[patch > 0]
    return float(np.median(valid)) / 1000.0 if valid.size else float("nan")


class Vergence:
    """The stereo gaze of one episode, step by step, with the fixation's depth held.

    `hold` is a fraction of the fovea side (`side_frac` of the image width); 0 measures the
    depth every step (the paper's rule, literally). `fallback_depth` (m) stands in where no
    depth can be measured."""

    def __init__(self, calibration: StereoCalibration, side_frac: float, hold: float,
                 fallback_depth: float):
        if hold < 0:
            raise ValueError(f"vergence hold must be >= 0, got {hold}")
        self.calibration, self.fallback_depth = calibration, fallback_depth
        cam = calibration.left
        self.radius = hold * side_frac * np.array([1.0, cam.width / cam.height])  # normalised units
        self.hold = hold
        self.reset()

    def reset(self) -> None:
        """Forget the fixation (a new episode)."""
        self.landed: np.ndarray | None = None
        self.depth = float("nan")

    def __call__(self, left_xy: np.ndarray, measure: Callable[[np.ndarray], float]) -> np.ndarray:
        """(4,) left and right gaze; `measure(left_xy)` gives the depth (m, NaN if none) and
        is called only when the gaze lands somewhere new."""
        left_xy = np.asarray(left_xy, np.float64).reshape(2)
        if not np.all(np.isfinite(left_xy)):
            self.reset()
            return np.full(4, np.nan)
        moved = self.landed is None or self.hold <= 0 or np.any(
            np.abs(left_xy - self.landed) > self.radius)
        if moved:
            self.landed, self.depth = left_xy, float(measure(left_xy))
        cal = self.calibration
        right = right_gaze_from_left(left_xy, np.asarray(self.depth), cal.left.fx, cal.baseline,
                                     cal.left.width, self.fallback_depth)
        return np.concatenate([left_xy, np.asarray(right, np.float64)])


def stereo_gaze_track(left_xy: np.ndarray, depth_mm: np.ndarray, calibration: StereoCalibration,
                      side_frac: float, hold: float, fallback_depth: float) -> np.ndarray:
    """The stereo gaze [T, 4] the controller would compute for an episode's left gaze
    [T, 2] and its depth maps [T, H, W] (uint16 mm, aligned to the left camera)."""
    vergence = Vergence(calibration, side_frac, hold, fallback_depth)
    return np.stack([vergence(xy, lambda p, d=d: depth_from_map(d, p))
                     for xy, d in zip(left_xy, depth_mm, strict=True)])
