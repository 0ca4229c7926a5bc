"""The fovea window and the dual-action rule it defines, on the ground floor.

One rule, used by the simulator's experts to label every recorded frame and by the
dual-action controller to pick its mode at test time: a frame is local-action (1) when an
end effector of the state projects into the fovea window around the left gaze, else
global-action (0). Because labels and execution share this function, replaying a recorded
episode through the controller reproduces its labels step by step (the `oracle` agent).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from daa.data.schema import ARM_OFFSET, ARMS, StereoCalibration
from daa.geometry import inside_fovea, invert_transform, normalize_pixels, project_points

GLOBAL, LOCAL = 0, 1
"""The two dual-action modes (the `dual_action` column's values)."""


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
