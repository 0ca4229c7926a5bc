"""The DAA networks: language encoder, gaze predictor, fovea, policy predictor (docs/model.md).

The networks import torch and timm, so they load on first use: `import daa.models.cli`
(every `daa` command builds its parser) stays light.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from daa.config import DaaConfig
    from daa.models.gaze import GazePredictor
    from daa.models.policy import PolicyOutput, PolicyPredictor
    from daa.models.rt1 import Rt1Policy


def build_gaze(cfg: DaaConfig) -> GazePredictor:
    """The gaze predictor of a full configuration."""
    from daa.models.gaze import GazePredictor

    return GazePredictor(cfg.gaze, cfg.language.dim)


POLICIES: dict[str, str] = {
    "daa": "daa.models.policy:PolicyPredictor",
    "rt1": "daa.models.rt1:Rt1Policy",
}
"""`policy.arch` -> "module:Class", imported only when built. A policy class takes the
whole config (`from_config`) and has the policy predictor's forward signature, so a new
architecture is a module, a `from_config` and one line here."""


def build_policy(cfg: DaaConfig) -> PolicyPredictor | Rt1Policy:
    """The policy network of a full configuration, by its `policy.arch`."""
    import importlib

    module, name = POLICIES[cfg.policy.arch].split(":")
    return getattr(importlib.import_module(module), name).from_config(cfg)


def __getattr__(name: str):
    if name == "GazePredictor":
        from daa.models.gaze import GazePredictor

        return GazePredictor
    if name in ("PolicyOutput", "PolicyPredictor"):
        from daa.models import policy

        return getattr(policy, name)
    raise AttributeError(f"module 'daa.models' has no attribute {name!r}")


__all__ = ["GazePredictor", "PolicyOutput", "PolicyPredictor", "build_gaze", "build_policy"]
