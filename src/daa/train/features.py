"""The policy's frozen vision, computed once per run instead of at every step.

A frozen backbone (`policy.backbone.frozen`: ImageNet weights and FiLM layers that do not
train) makes the same map of a crop at every step, and with the fovea centred on the
recorded gaze (`data.fovea_jitter` 0) every epoch shows it the same crops. With
`train.vision_cache` the run computes the maps of every frame it uses when it starts, and
each step gathers them by frame index (`TrainModule.set_vision_maps`) instead of running the
backbone: on the `tiny` policy with the frozen Lite0 the backbone's forward is 44% of a step
at batch 8 and 67% at batch 32 (docs/training.md). Evaluation is unchanged: the controller
runs the backbone on each crop it cuts, as before.
"""

from __future__ import annotations

import torch
from tqdm import tqdm

from daa.config import DaaConfig
from daa.data.loader import TrainingSamples, eval_batches, make_loader
from daa.errors import ConfigError
from daa.train.modules import to_float


def check_cacheable(cfg: DaaConfig) -> None:
    """A ConfigError naming the setting that makes cached maps differ from live ones."""
    if not cfg.policy.backbone.frozen:
        raise ConfigError("train.vision_cache needs a frozen policy backbone "
                          "(policy.backbone.frozen=true): a trained one changes its maps every step")
    if cfg.data.fovea_jitter > 0:
        raise ConfigError(f"train.vision_cache needs data.fovea_jitter=0 (got {cfg.data.fovea_jitter}): "
                          "a cached map is of the crop centred on the recorded gaze")


@torch.no_grad()
def frozen_maps(policy: torch.nn.Module, samples: TrainingSamples, lang_pooled: torch.Tensor,
                device: torch.device, batch: int = 64, workers: int = 0,
                progress: bool = True) -> tuple[torch.Tensor, torch.Tensor]:
    """(rows [N_store] long: each store frame's row in `maps`, -1 for frames not in
    `samples`; maps [len(samples), 2, C, h, w] float32 on `device`): `policy.vision_features`
    of every frame of `samples` (which must draw unjittered, unaugmented crops), each with
    its own instruction's pooled embedding (`lang_pooled` [tasks, D]) as the FiLM input."""
    rows = torch.full((samples.store.num_frames,), -1, dtype=torch.long)
    rows[torch.from_numpy(samples.frames)] = torch.arange(len(samples.frames))
    maps = []
    batches = eval_batches(len(samples), batch)
    for b in tqdm(make_loader(samples, batches, workers), total=len(batches), disable=not progress,
                  desc="frozen vision", unit="batch", leave=False):
        pooled = lang_pooled[b["task_index"].long().to(lang_pooled.device)]
        maps.append(policy.vision_features(to_float(b["fovea_left"].to(device)),
                                           to_float(b["fovea_right"].to(device)), pooled.to(device)))
    return rows.to(device), torch.cat(maps)
