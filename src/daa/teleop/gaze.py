"""Where the operator looks: gaze sources behind one small interface.

A source gives the left-image gaze of this control step (normalised x, y; NaN when it
lost the eye). The right eye's gaze follows from the depth at the left gaze, x_r = x_l -
f B / Z, as the paper computes it and as the stereo head would see a fixation on that
surface. An eye tracker's SDK (e.g. `pupil-labs-realtime-api`, mapped to the screen's
image) plugs in as one more class with `name` and `left_gaze()`.
"""

from __future__ import annotations

import math
from typing import Protocol, runtime_checkable

import numpy as np

from daa.data.schema import StereoCalibration
from daa.geometry import right_gaze_from_left
from daa.teleop.inputs import InputError
from daa.vergence import FALLBACK_DEPTH

BROWSER_SOURCES = ("pointer",)
"""Gaze sources the page itself reports (the pointer over the image)."""


@runtime_checkable
class GazeSource(Protocol):
    """The left-image gaze, sampled once per control step."""

    name: str
    """Recorded in each episode's metadata as `gaze_source`."""

    def left_gaze(self) -> np.ndarray:
        """(2,) normalised left-image gaze now; NaN where the eye is lost."""
        ...


class PageGaze:
    """The gaze the page reports (the pointer over the image): the latest point wins."""

    def __init__(self, name: str = "pointer"):
        if name not in BROWSER_SOURCES:
            raise InputError(f"gaze source must be one of {', '.join(BROWSER_SOURCES)}, got {name!r}")
        self.name = name
        self._xy = np.full(2, np.nan)

    def update(self, message: dict) -> None:
        """Take a `{"type": "gaze", "x": .., "y": ..}` message (x, y null: off the image)."""
        x, y = message.get("x"), message.get("y")
        if x is None or y is None:
            self._xy = np.full(2, np.nan)
            return
        for v in (x, y):
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
                raise InputError(f"gaze x and y must be finite numbers or null, got {x!r}, {y!r}")
        inside = 0.0 <= x <= 1.0 and 0.0 <= y <= 1.0
        self._xy = np.array([x, y], np.float64) if inside else np.full(2, np.nan)

    def left_gaze(self) -> np.ndarray:
        return self._xy.copy()


def stereo_gaze(left_xy: np.ndarray, depth_m: float, calibration: StereoCalibration,
                fallback_depth: float = FALLBACK_DEPTH) -> np.ndarray:
    """(4,) float32 left and right gaze from the left gaze and the depth (m) there."""
    left_xy = np.asarray(left_xy, np.float64).reshape(2)
    if not np.all(np.isfinite(left_xy)):
        return np.full(4, np.nan, np.float32)
    cam = calibration.left
    right = right_gaze_from_left(left_xy, np.asarray(depth_m, np.float64), cam.fx,
                                 calibration.baseline, cam.width, fallback_depth)
    return np.concatenate([left_xy, right]).astype(np.float32)
