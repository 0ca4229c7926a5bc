"""The DAA networks: language encoder, gaze predictor, fovea, policy predictor (docs/model.md)."""

from __future__ import annotations

from daa.config import DaaConfig
from daa.models.gaze import GazePredictor
from daa.models.policy import PolicyOutput, PolicyPredictor


def build_gaze(cfg: DaaConfig) -> GazePredictor:
    """The gaze predictor of a full configuration."""
    return GazePredictor(cfg.gaze, cfg.language.dim)


def build_policy(cfg: DaaConfig) -> PolicyPredictor:
    """The policy predictor of a full configuration."""
    return PolicyPredictor(cfg.policy, cfg.language.dim)


__all__ = ["GazePredictor", "PolicyOutput", "PolicyPredictor", "build_gaze", "build_policy"]
