"""The losses glue: the trained networks in one module whose forward is the training loss.

`TrainModule` holds the gaze predictor and/or the policy (`daa train gaze|policy|all`) and
the language table (one embedding per task string of the dataset, encoded once, gathered
by task index), takes a batch from `daa.data.loader` (applying its colour and lighting
augmentation on the device) and returns every named loss and their sum. One module means one DDP/FSDP wrapper, one optimiser and one checkpoint for
any choice of parts.
"""

from __future__ import annotations

import torch
from torch import nn

from daa.config import DaaConfig
from daa.data.loader import apply_augment
from daa.data.normalize import Normalizer
from daa.data.schema import StereoCalibration
from daa.errors import TrainingError
from daa.geometry import cell_center
from daa.models import build_gaze, build_policy
from daa.models.language import LanguageEmbedding, build_language_encoder

PART_CHOICES = {"gaze": ("gaze",), "policy": ("policy",), "all": ("gaze", "policy")}


def build_models(cfg: DaaConfig, parts: tuple[str, ...], language=None):
    """(language encoder, gaze model or None, policy model or None) for `cfg`; `language`,
    an encoder already built for `cfg.language`, is used instead of building another."""
    if language is None:
        language = build_language_encoder(cfg.language)
    gaze = build_gaze(cfg) if "gaze" in parts else None
    policy = build_policy(cfg) if "policy" in parts else None
    return language, gaze, policy


def to_float(x: torch.Tensor) -> torch.Tensor:
    """uint8 [B,3,H,W] from the loader -> float in [0, 1]."""
    return x.float().div_(255.0) if x.dtype == torch.uint8 else x


class TrainModule(nn.Module):
    """forward(batch) -> {"gaze", "policy", "policy/<term>", ..., "total"} losses."""

    def __init__(self, gaze: nn.Module | None, policy: nn.Module | None, table: LanguageEmbedding,
                 normalizer: Normalizer | None = None, calibration: StereoCalibration | None = None,
                 global_step_std=None, fovea_side: float | None = None):
        super().__init__()
        self.gaze = gaze
        self.fovea_side = fovea_side
        self.policy = policy
        if policy is not None and normalizer is not None:
            if normalizer.chunk != policy.cfg.local_chunk:
                raise TrainingError(f"the normaliser covers {normalizer.chunk} local steps, the "
                                    f"policy predicts {policy.cfg.local_chunk}")
            policy.set_state_stats(normalizer.state_mean, normalizer.state_std, normalizer.delta_std,
                                   normalizer.chunk_std, global_step_std)
        if policy is not None and policy.cfg.gaze_anchor:
            if calibration is None:
                raise TrainingError("policy.gaze_anchor needs the dataset's stereo calibration, and "
                                    "the dataset has none; train with --set policy.gaze_anchor=false")
            policy.set_camera(calibration)
        self.register_buffer("lang_tokens", table.tokens.float(), persistent=False)
        self.register_buffer("lang_mask", table.mask.bool(), persistent=False)
        self.register_buffer("lang_pooled", table.pooled.float(), persistent=False)
        self.vision_rows: torch.Tensor | None = None
        self.vision_maps: torch.Tensor | None = None

    def set_vision_maps(self, rows: torch.Tensor, maps: torch.Tensor) -> None:
        """Use the policy's precomputed backbone maps (`daa.train.features.frozen_maps`):
        each batch gathers its frames' maps by store index and the crops are not read."""
        self.vision_rows, self.vision_maps = rows, maps

    @property
    def parts(self) -> tuple[str, ...]:
        return tuple(p for p in ("gaze", "policy") if getattr(self, p) is not None)

    def language(self, task_index: torch.Tensor) -> LanguageEmbedding:
        i = task_index.long().view(-1)
        return LanguageEmbedding(self.lang_tokens[i], self.lang_mask[i], self.lang_pooled[i])

    def forward(self, batch: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        lang = self.language(batch["task_index"])
        aug = batch.get("augment")

        def images(x: torch.Tensor) -> torch.Tensor:
            x = to_float(x)
            return x if aug is None else apply_augment(x, aug)

        losses: dict[str, torch.Tensor] = {}
        total = 0.0
        if self.gaze is not None:
            logits = self.gaze(images(batch["global_image"]), lang, batch["state"])
            losses["gaze"] = self.gaze.loss(logits.float(), batch["gaze_xy"], batch["gaze_valid"])
            total = total + losses["gaze"]
            if not self.training and self.fovea_side:
                losses["gaze/in_fovea"] = self._in_fovea(logits, batch)
        if self.policy is not None:
            if self.vision_maps is None:  # (an RT-1 policy takes no `features`)
                fovea, cached = (images(batch["fovea_left"]), images(batch["fovea_right"])), {}
            else:
                rows = self.vision_rows[batch["index"].long()]
                if (rows < 0).any():
                    raise TrainingError("a batch holds frames whose vision maps were not computed")
                fovea, cached = (None, None), {"features": self.vision_maps[rows]}
            out = self.policy(*fovea, batch["state"], batch["gaze"], lang, batch.get("previous"), **cached)
            out = _float(out)
            terms = self.policy.loss(out, batch)
            losses["policy"] = terms.pop("total")
            losses |= {f"policy/{k}": v for k, v in terms.items()}
            total = total + losses["policy"]
        losses["total"] = total
        return losses


    def _in_fovea(self, logits: torch.Tensor, batch: dict[str, torch.Tensor]) -> torch.Tensor:
        """Share of the frames with a recorded gaze whose gaze point lies inside the fovea
        centred where the predictor would look: what closed-loop success needs of it, which
        its cross-entropy does not say (a lower validation loss has come with worse
        closed-loop gaze, docs/training.md section 7)."""
        from daa.models.gaze import refine_cell

        rows, cols = self.gaze.cfg.grid_rows, self.gaze.cfg.grid_cols
        prob = torch.softmax(logits.float(), -1)
        pred = (refine_cell(prob.view(-1, rows, cols), prob.argmax(-1)) if self.gaze.cfg.refine
                else cell_center(prob.argmax(-1), rows, cols))
        target = batch["gaze_xy"].float()
        keep = batch["gaze_valid"].bool() & torch.isfinite(target).all(-1)
        h, w = batch["global_image"].shape[-2:]
        half = torch.tensor([1.0, w / h], device=target.device) * self.fovea_side / 2
        inside = ((pred - target).abs() <= half).all(-1) & keep
        return inside.float().sum() / keep.float().sum().clamp_min(1.0)


def _float(out):
    """The policy output in float32, so the losses are computed outside low precision."""
    from dataclasses import fields, is_dataclass, replace

    if is_dataclass(out):
        return replace(out, **{f.name: _float(getattr(out, f.name)) for f in fields(out)})
    if isinstance(out, torch.Tensor) and out.is_floating_point():
        return out.float()
    return out
