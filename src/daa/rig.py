"""The dual-arm rig as every layer sees it: the two arms and their slots in the 20-D state,
and the stereo head camera's calibration. On the ground floor, so that the fovea, the
vergence rule and the data schema read one definition."""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

ARMS = ("left", "right")
ARM_STATE_NAMES = ("x", "y", "z", "r0", "r1", "r2", "r3", "r4", "r5", "gripper")
ARM_STATE_DIM = len(ARM_STATE_NAMES)  # 10

# Slices into one arm's 10-D state, and the offset of each arm in the 20-D state.
POS = slice(0, 3)
ROT6D = slice(3, 9)
GRIPPER = 9
ARM_OFFSET = {"left": 0, "right": ARM_STATE_DIM}


@dataclass(frozen=True)
class CameraIntrinsics:
    """Pinhole intrinsics of one camera, in pixels, for the stored image size."""

    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int

    def matrix(self) -> np.ndarray:
        """The 3x3 camera matrix K."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    def scaled(self, width: int, height: int) -> CameraIntrinsics:
        """The intrinsics of the same camera rendered (or resized) to another image size."""
        sx, sy = width / self.width, height / self.height
        return CameraIntrinsics(
            self.fx * sx, self.fy * sy, self.cx * sx, self.cy * sy, width, height
        )


@dataclass(frozen=True)
class StereoCalibration:
    """A rectified stereo pair: both cameras share intrinsics and differ by `baseline` along x.

    `world_from_left` / `world_from_right` are 4x4 homogeneous transforms taking points in
    the (OpenCV-convention) camera frame to the world frame.
    """

    left: CameraIntrinsics
    right: CameraIntrinsics
    baseline: float
    """Distance between the optical centres in metres (ZED-mini: 0.063)."""
    world_from_left: tuple[tuple[float, ...], ...]
    world_from_right: tuple[tuple[float, ...], ...]

    def to_dict(self) -> dict:
        return asdict(self)

    @staticmethod
    def from_dict(d: dict) -> StereoCalibration:
        """The inverse of to_dict. KeyError, TypeError or ValueError on a malformed dict (a
        dataset's metadata: numbers are converted, transforms must be 4x4)."""
        return StereoCalibration(
            left=_intrinsics(d["left"]),
            right=_intrinsics(d["right"]),
            baseline=float(d["baseline"]),
            world_from_left=_transform(d["world_from_left"]),
            world_from_right=_transform(d["world_from_right"]),
        )


def _intrinsics(d: dict) -> CameraIntrinsics:
    """CameraIntrinsics from a dict with exactly its fields, numbers converted."""
    k = CameraIntrinsics(**d)
    return CameraIntrinsics(
        float(k.fx), float(k.fy), float(k.cx), float(k.cy), int(k.width), int(k.height)
    )


def _transform(rows) -> tuple[tuple[float, ...], ...]:
    """A 4x4 homogeneous transform as nested tuples of floats."""
    out = tuple(tuple(float(v) for v in row) for row in rows)
    if len(out) != 4 or any(len(row) != 4 for row in out):
        raise ValueError(f"transform must be 4x4, got {[len(r) for r in out]} columns per row")
    return out
