"""Agent kind `lerobot`: a policy trained by LeRobot 0.6 (`lerobot-train`, ACT, Diffusion
Policy, ...) on a daa dataset, run through our runner and controller on our seeds.

The folder is the `pretrained_model` LeRobot saves (`config.json`, `model.safetensors`
and its processors' files, the normaliser among them). The policy sees what it was trained
on, in LeRobot's layout: the cameras as float (1, 3, H, W) in [0, 1], the 20-D state and
the instruction as `task`. Its action is the dataset's `action`, our absolute commanded
target, so the controller executes it as it executes the scripted expert's: one step,
either mode. It has no gaze; the controller's fovea rule then sees none.

LeRobot needs Python 3.12: run in the side environment (`scripts/lerobot_env.sh`), e.g.
`.venv-lerobot/bin/daa eval --agent lerobot:act=runs/act/checkpoints/last/pretrained_model`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from daa.data.schema import CAMERA_KEYS, STATE
from daa.errors import ConfigError
from daa.eval.agents import AgentSpec
from daa.eval.controller import Plan
from daa.eval.experiments import EpisodeSpec


def policy_folder(path: str | Path) -> Path:
    """The `pretrained_model` folder under `path` (a LeRobot output dir, a checkpoint or the
    folder itself), or ConfigError naming what is missing."""
    path = Path(path)
    for candidate in (path, path / "pretrained_model", path / "checkpoints" / "last" / "pretrained_model"):
        if (candidate / "config.json").is_file() and (candidate / "model.safetensors").is_file():
            return candidate
    raise ConfigError(f"{path}: not a LeRobot policy folder (no config.json and model.safetensors "
                      "here, in pretrained_model/ or in checkpoints/last/pretrained_model/)")


def trained_size(folder: str | Path) -> tuple[int, int] | None:
    """(height, width) of the camera images a LeRobot policy was trained on (its
    `config.json`, read without LeRobot), None when it names no camera of ours."""
    import json

    config = json.loads((policy_folder(folder) / "config.json").read_text())
    for key in CAMERA_KEYS:
        shape = (config.get("input_features") or {}).get(key, {}).get("shape")
        if shape and len(shape) == 3:
            return int(shape[1]), int(shape[2])
    return None


class LeRobotPolicy:
    """A LeRobot policy as a controller `Policy`: `gaze` is NaN, `plan` one absolute target."""

    def __init__(self, folder: str | Path, device: str = "cpu"):
        try:
            import torch
            from lerobot.configs.policies import PreTrainedConfig
            from lerobot.policies.factory import get_policy_class, make_pre_post_processors
        except ImportError as e:
            raise ConfigError(f"agent kind lerobot needs LeRobot 0.6 ({e}): build the side env with "
                              "scripts/lerobot_env.sh and run .venv-lerobot/bin/daa") from e
        folder = policy_folder(folder)
        self.config = PreTrainedConfig.from_pretrained(folder)
        self.config.device = device
        self.policy = get_policy_class(self.config.type).from_pretrained(folder, config=self.config)
        self.policy.eval()
        self.pre, self.post = make_pre_post_processors(
            self.config, pretrained_path=str(folder),
            preprocessor_overrides={"device_processor": {"device": device}})
        self.torch = torch
        self.cameras = [k for k in CAMERA_KEYS if k in self.config.input_features]
        self.image_shape = {k: tuple(self.config.input_features[k].shape) for k in self.cameras}
        unknown = [k for k in self.config.input_features if k not in (*CAMERA_KEYS, STATE)]
        if unknown:
            raise ConfigError(f"{folder}: the policy takes {', '.join(unknown)}, which the robot "
                              f"does not observe (it observes {', '.join((*CAMERA_KEYS, STATE))})")

    def reset(self) -> None:
        """Empty the policy's action queue (ACT's chunk, Diffusion Policy's observation history)."""
        self.policy.reset()

    def encode(self, instruction: str) -> Any:
        return instruction

    def gaze(self, obs: dict[str, np.ndarray], lang: Any) -> np.ndarray:
        return np.full(2, np.nan)

    def batch(self, obs: dict[str, np.ndarray], task: str) -> dict:
        """One observation in LeRobot's layout (what its dataset gives the policy in training)."""
        torch = self.torch
        out: dict[str, Any] = {"task": [task]}
        for key in self.cameras:
            img = torch.from_numpy(np.ascontiguousarray(obs[key])).permute(2, 0, 1)[None].float() / 255.0
            if tuple(img.shape[1:]) != self.image_shape[key]:
                raise ConfigError(f"{key}: the robot gives {tuple(img.shape[1:])}, the policy was "
                                  f"trained on {self.image_shape[key]} (evaluate at its image size)")
            out[key] = img
        out[STATE] = torch.from_numpy(np.asarray(obs[STATE], np.float32))[None]
        return out

    def plan(self, obs: dict[str, np.ndarray], gaze: np.ndarray, lang: Any) -> Plan:
        with self.torch.inference_mode():
            action = self.post(self.policy.select_action(self.pre(self.batch(obs, lang))))
        target = action.to("cpu").numpy().reshape(-1).astype(np.float64)
        state = np.asarray(obs[STATE], np.float64)
        return Plan(target - state, target[None], 1)


class LeRobotAgent:
    """One LeRobot policy per worker, its queue emptied at every episode."""

    recorded_gaze = False

    def __init__(self, spec: AgentSpec, device: str):
        self.policy = LeRobotPolicy(spec.run_dir, device)

    def policy_for(self, env, episode: EpisodeSpec) -> LeRobotPolicy:
        self.policy.torch.manual_seed(episode.seed)  # Diffusion Policy samples its noise
        self.policy.reset()
        return self.policy
