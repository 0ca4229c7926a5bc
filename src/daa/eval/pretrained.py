"""A trained DAA policy as one object with LeRobot's face: `from_pretrained`, `reset`,
`select_action`, `save_pretrained`.

    agent = PretrainedPolicy.from_pretrained("models/reference")   # a run folder or an export
    agent.reset("pick up the small white cube using the right arm", calibration)
    target = agent.select_action(observation)              # each 10 Hz step: 20-D target

`select_action` is one step of the dual-action controller (`daa.eval.controller`), so the
inference state (the global trajectory being executed, the mode, the fixation, the
temporal ensemble) lives there and the networks stay pure functions of one observation.
The observation is the dataset's frame: `observation.images.left` / `.right` (H x W x 3
uint8), `observation.state` (20-D) and, where the robot has one, `depth.left`
(uint16 mm); the calibration is the stereo head's (`env.unwrapped.calibration` in the
simulator, the robot's otherwise).

`save_pretrained(path)` writes an export: `config.json` (the run's `DaaConfig`),
`model.safetensors` (both networks, keys `gaze.*` and `policy.*`; an ensemble's further
policies as `member1.*`, `member2.*`, ..., with their normalisers in `member1/`, ...), the normaliser,
`checksums.json` (SHA-256 of every tensor file, checked on load) and a model card
`README.md`. Nothing is pickled and nothing downloads.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from daa.data.schema import StereoCalibration
from daa.errors import CheckpointError, ConfigError
from daa.eval.controller import ControllerConfig, DualActionController
from daa.eval.policies import DaaPolicy, EnsemblePolicy, load_policy

MODEL_FILE = "model.safetensors"
CHECKSUMS_FILE = "checksums.json"
TENSOR_FILES = (MODEL_FILE, "normalizer.safetensors")


class PretrainedPolicy:
    """The gaze predictor, the policy and the controller that turns them into actions."""

    def __init__(self, policy: DaaPolicy | EnsemblePolicy, controller: ControllerConfig | None = None):
        policy.require_gaze()
        self.policy = policy
        self.controller_config = (controller or ControllerConfig()).trained_with(policy)
        self.controller: DualActionController | None = None
        self.calibration: StereoCalibration | None = None

    # --- loading and saving ------------------------------------------------------------

    @classmethod
    def from_pretrained(cls, path: str | Path, device: str = "cpu",
                        controller: ControllerConfig | None = None,
                        gaze_run: str | Path | None = None) -> PretrainedPolicy:
        """An export written by `save_pretrained`, or a training run folder: one that
        trained both networks (like `models/reference`), one that links to its gaze run
        (`daa demo`'s, an experiment's), or any policy run with `gaze_run` given."""
        path = Path(path)
        if not path.is_dir():
            raise CheckpointError(f"{path}: not a folder (an export or a training run)")
        if (path / MODEL_FILE).is_file():
            policy = _load_export(path, device)
        else:
            policy = load_policy(path, device, gaze_run)
            policy.require_gaze(path)
        return cls(policy, controller)

    def save_pretrained(self, path: str | Path, card: str = "") -> Path:
        """Write the export to `path` (created; files replaced). `card` is extra text for
        the model card (where it came from, what it reached)."""
        from daa.checksum import sha256_file
        from daa.train.checkpoint import save_tensors

        members = self.policy.members if isinstance(self.policy, EnsemblePolicy) else [self.policy]
        p = members[0]
        if p.cfg.gaze.state_input and not p.gaze_normalizer.same_states(p.normalizer):
            raise ConfigError(f"{path}: the gaze predictor reads arm states normalised by its "
                              "own run's statistics, not the policy's; an export holds one "
                              "normaliser, so export networks trained on the same data")
        for m in members[1:]:
            if m.cfg.policy != p.cfg.policy:
                raise ConfigError(f"{path}: an export holds one policy config; its ensemble's "
                                  "members must be trained alike (their seeds may differ)")
        out = Path(path)
        out.mkdir(parents=True, exist_ok=True)
        tensors = {f"gaze.{k}": v for k, v in p.gaze_model.state_dict().items()}
        for i, m in enumerate(members):
            prefix = "policy." if i == 0 else f"member{i}."
            tensors |= {f"{prefix}{k}": v for k, v in m.policy_model.state_dict().items()}
        save_tensors(tensors, out / MODEL_FILE)
        p.normalizer.save(out)
        names = list(TENSOR_FILES)
        for i, m in enumerate(members[1:], 1):  # each member's own split, its own statistics
            m.normalizer.save(out / f"member{i}")
            names.append(f"member{i}/normalizer.safetensors")
        p.cfg.to_json(out / "config.json")
        sums = {name: sha256_file(out / name) for name in names}
        (out / CHECKSUMS_FILE).write_text(json.dumps(sums, indent=1) + "\n")
        (out / "README.md").write_text(model_card(self.policy, card))
        return out

    # --- acting ------------------------------------------------------------------------

    def reset(self, instruction: str, calibration: StereoCalibration | None = None) -> None:
        """Start an episode: the instruction, and the stereo head's calibration (needed once;
        kept for later episodes)."""
        if calibration is not None:
            self.calibration = calibration
        if self.calibration is None:
            raise ConfigError("PretrainedPolicy.reset needs the stereo calibration of the cameras "
                                  "(env.unwrapped.calibration in the simulator)")
        self.controller = DualActionController(self.policy, self.calibration, self.controller_config)
        self.controller.reset(instruction)

    def select_action(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        """The 20-D target state for this observation (both arms' position, 6D rotation and
        gripper), to send to the arms' controllers."""
        if self.controller is None:
            raise RuntimeError("call PretrainedPolicy.reset(instruction, calibration) before select_action")
        return self.controller.step(observation).target


def _load_export(path: Path, device: str) -> DaaPolicy | EnsemblePolicy:
    """The networks of an export, each tensor file checked against checksums.json."""
    from daa.config import bare_backbones
    from daa.data.normalize import Normalizer
    from daa.train.checkpoint import (
        load_config,
        load_weights,
        read_json_object,
        read_tensors,
    )
    from daa.train.modules import build_models

    sums = read_json_object(path / CHECKSUMS_FILE)
    for name in TENSOR_FILES:
        if not isinstance(sums.get(name), str):
            raise CheckpointError(f"{path / CHECKSUMS_FILE}: no SHA-256 for {name}")
    cfg = load_config(path)
    tensors = read_tensors(path / MODEL_FILE, sums[MODEL_FILE])
    read_tensors(path / "normalizer.safetensors", sums["normalizer.safetensors"])
    language, gaze, policy = build_models(bare_backbones(cfg), ("gaze", "policy"))
    normalizer = Normalizer.load(path)
    policies = [DaaPolicy(cfg, gaze, policy, normalizer, language, device)]
    parts = [("gaze.", gaze), ("policy.", policy)]
    while any(k.startswith(f"member{len(policies)}.") for k in tensors):
        name = f"member{len(policies)}"
        stats = f"{name}/normalizer.safetensors"
        if not isinstance(sums.get(stats), str):
            raise CheckpointError(f"{path / CHECKSUMS_FILE}: no SHA-256 for {stats}")
        read_tensors(path / stats, sums[stats])
        member = build_models(bare_backbones(cfg), ("policy",), language)[2]
        parts.append((f"{name}.", member))
        policies.append(DaaPolicy(cfg, None, member, Normalizer.load(path / name), language, device))
    for prefix, model in parts:
        weights = {k[len(prefix):]: v for k, v in tensors.items() if k.startswith(prefix)}
        load_weights(model, weights, path / MODEL_FILE, device)
    return policies[0] if len(policies) == 1 else EnsemblePolicy(policies)


def model_card(policy: DaaPolicy | EnsemblePolicy, extra: str = "") -> str:
    """The export's README.md: what the model is, what it takes and gives, how to run it."""
    cfg = policy.cfg
    k = len(policy.members) if isinstance(policy, EnsemblePolicy) else 1
    ensemble = f" (the mean of {k} such policies, trained alike with other seeds)" if k > 1 else ""
    n = lambda m: sum(p.numel() for p in m.parameters())  # noqa: E731
    from daa.eval.card import HEADER

    return HEADER + f"""
# DAA policy (daa)

Dual-Action and Attention policy (Kim, Ohmura, Kuniyoshi, "Multi-task real-robot data with
gaze attention for dual-arm fine manipulation"): a gaze predictor on the low-resolution
left view ({n(policy.gaze_model) / 1e6:.2f}M parameters, {cfg.gaze.grid_rows}x{cfg.gaze.grid_cols} grid) and a
policy on the foveated crops around the gaze ({n(policy.policy_model) / 1e6:.2f}M parameters, fovea
{cfg.fovea.size} px cut from {cfg.fovea.side_frac:g} of the image width){ensemble}, language-conditioned
({cfg.language.encoder}), acting through the dual-action controller at 10 Hz.

- **Input** (one frame, the daa / LeRobot dataset's keys): `observation.images.left`,
  `observation.images.right` (H x W x 3 uint8), `observation.state` (20-D: per arm position
  (3), 6D rotation (6), gripper opening (1)), optionally `depth.left` (uint16
  mm); the instruction once per episode; the stereo calibration of the head cameras.
- **Output**: the 20-D target state of both arms for this step.

```python
from daa.eval.pretrained import PretrainedPolicy

agent = PretrainedPolicy.from_pretrained("THIS_FOLDER")
agent.reset(instruction, calibration)
target = agent.select_action(observation)
```

`daa eval --agent ref=THIS_FOLDER ...` evaluates it in the simulator (a training-run folder;
an export loads in Python as above). Files: `config.json`, the weights and the normaliser
as safetensors, their SHA-256 (verified on load). Nothing is pickled.
{extra}"""
