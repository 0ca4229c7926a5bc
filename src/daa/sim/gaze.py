"""The demonstrator's gaze and the dual-action label rule.

Human gaze fixates the thing the hand is about to act on, and moves there a few hundred
milliseconds before the hand does; it also jitters around the fixation point. The model:
the attended 3-D point is the expert's attention target `lead_steps` control steps ahead,
plus a per-fixation offset (drawn when the target changes) and per-frame jitter; its
projection into both eyes is the gaze. The dual-action label is `daa.fovea.dual_action_mode`,
the rule the controller applies at test time.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class GazeConfig:
    """Parameters of the gaze model."""

    lead_steps: int = 3
    """How many 10 Hz steps the gaze leads the hand (3 = 300 ms)."""
    fixation_sigma: float = 0.004
    """Std (m) of the offset from the attended point, drawn once per fixation."""
    jitter_sigma: float = 0.0015
    """Std (m) of the frame-to-frame fixation jitter."""
    dropout: float = 0.0
    """Probability that a frame's gaze is lost (NaN), as an eye tracker loses the eye."""


class GazeModel:
    """Turns attended world points into stereo gaze, with offsets, jitter and dropouts."""

    def __init__(self, config: GazeConfig, rng: np.random.Generator):
        self.config, self.rng = config, rng
        self._fixation: str | None = None
        self._offset = np.zeros(3)

    def attend(self, target_name: str, point_world: np.ndarray, project) -> np.ndarray:
        """Gaze (4,) float32 [left x, y, right x, y] looking at `point_world` (named target).

        `project` maps world points [..., 3] to (left_xy, right_xy), as `DaaEnv.project`.
        """
        cfg = self.config
        if target_name != self._fixation:  # a saccade: a new fixation offset
            self._fixation = target_name
            self._offset = self.rng.normal(0.0, cfg.fixation_sigma, 3)
        point = np.asarray(point_world, float) + self._offset + self.rng.normal(0.0, cfg.jitter_sigma, 3)
        left, right = project(point)
        gaze = np.concatenate([left, right]).astype(np.float32)
        if cfg.dropout > 0 and self.rng.random() < cfg.dropout:
            gaze[:] = np.nan
        return gaze
