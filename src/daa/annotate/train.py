"""Training the annotator on the small labelled fraction of a dataset.

Only the `labelled_split` episodes (default 3%, at least one) are trained on; their labels
stand in for the paper's ~6,000 hand-labelled episodes, and every other episode's label is
kept as ground truth for `daa annotate-eval`. Each optimiser step draws `batch_episodes`
clips, picked and cut by generators seeded by (seed, step), so a run resumed from its
last checkpoint continues with exactly the samples it would have seen. The loss is the
binary cross-entropy of the local class under both attention patterns (offline and causal)
with the same weights, because one network labels recorded data and drives the robot.
"""

from __future__ import annotations

import time
from dataclasses import asdict
from functools import partial
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F
from torch.utils.data import DataLoader
from tqdm import tqdm

from daa.annotate import checkpoint as ckpt
from daa.annotate.sequences import (
    EpisodeSequences,
    collate_episodes,
    labelled_split,
    view_settings,
)
from daa.config import AnnotatorConfig, AnnotatorTrainConfig
from daa.errors import CheckpointError
from daa.models.annotator import Annotator
from daa.train.distributed import pick_device
from daa.train.metrics import RunLog
from daa.train.steps import Optimization


def annotator_loss(model: Annotator, batch: dict, causal_weight: float) -> tuple[torch.Tensor, dict]:
    """BCE of the local class, offline (+ causal_weight x causal), over valid frames."""
    valid, labels = batch["valid"], batch["labels"]
    tokens = model.frame_tokens(batch.get("fovea"), batch.get("global_view"), batch.get("gaze"),
                                valid)
    logs, total = {}, 0.0
    modes = [("offline", 1.0)] + ([("causal", causal_weight)] if causal_weight > 0 else [])
    for mode, weight in modes:
        logits = model.temporal(tokens, batch["frames"], valid, mode)
        loss = F.binary_cross_entropy_with_logits(logits[valid], labels[valid])
        acc = ((logits[valid] > 0).float() == labels[valid]).float().mean()
        total = total + weight * loss
        logs[f"loss_{mode}"], logs[f"acc_{mode}"] = float(loss.detach()), float(acc)
    return total, logs


def _backward(model: Annotator, batch: dict, causal_weight: float) -> dict[str, float]:
    """Forward and backward pass of one step's clips: its losses and accuracies."""
    loss, logs = annotator_loss(model, batch, causal_weight)
    loss.backward()
    return {"total": float(loss.detach()), **logs}


def train_annotator(
    data: str | Path,
    out: str | Path,
    cfg: AnnotatorConfig,
    tcfg: AnnotatorTrainConfig,
    views_dir: str | Path | None = None,
    device: str = "auto",
    resume: bool = True,
    progress: bool = True,
    tensorboard: bool = False,
) -> Path:
    """Train on the labelled episodes of the dataset at `data`; checkpoint folder `out`.

    With `resume` and a checkpoint in `out`, training continues from its step (the
    configs must match the saved ones). Metrics go to `out/metrics.jsonl` (and TensorBoard
    with `tensorboard`) through the policy trainer's `RunLog`. Returns `out`.
    """
    from daa.data.reader import DaaDataset
    from daa.data.views import build_views, dataset_fingerprint

    out = Path(out)
    dev = pick_device(device)
    with DaaDataset(data) as ds:
        store_path = build_views(ds, view_settings(cfg), views_dir, progress=progress)
        n = ds.num_episodes
    labelled, unlabelled = labelled_split(n, tcfg.label_frac, tcfg.label_seed)

    torch.manual_seed(tcfg.seed)
    model = Annotator(cfg).to(dev)
    opt = torch.optim.AdamW(model.parameters(), lr=tcfg.lr, weight_decay=tcfg.weight_decay)
    optimization = Optimization(opt, [model], tcfg, tcfg.steps)  # the policy trainer's step
    start = 0
    history: list[dict] = []
    if resume and (out / ckpt.RESUME_META).is_file():
        start, history = _resume(out, model, opt, cfg, tcfg, dev, dataset_fingerprint(data))

    samples = EpisodeSequences(store_path, labelled, cfg, train=True, jitter=tcfg.jitter,
                               seed=tcfg.seed, color=tcfg.color, lighting=tcfg.lighting)
    batches = [[(s, int(p)) for p in np.random.default_rng([tcfg.seed, s, 0xB47]).integers(
        0, len(labelled), tcfg.batch_episodes)] for s in range(start, tcfg.steps)]
    loader = DataLoader(samples, batch_sampler=batches, collate_fn=collate_episodes,
                        num_workers=tcfg.num_workers)
    meta = {
        "train": asdict(tcfg),
        "dataset": str(Path(data).resolve()),
        "fingerprint": dataset_fingerprint(data),
        "labelled_episodes": labelled,
        "unlabelled_episodes": unlabelled,
    }
    model.train()
    bar = tqdm(total=tcfg.steps, initial=start, desc="training annotator", unit="step",
               disable=not progress)
    out.mkdir(parents=True, exist_ok=True)
    log = RunLog(out, tensorboard=tensorboard)
    log.truncate_after(start)
    t0 = time.perf_counter()
    step = start
    for step, batch in enumerate(loader, start=start):
        batch = {k: v.to(dev) for k, v in batch.items()}
        losses, lr = optimization.step(step, partial(_backward, model, batch, tcfg.causal_weight))
        frames = int(batch["valid"].sum())
        record = {"kind": "train", "step": step + 1, "lr": lr,
                  "frames_per_s": frames / max(time.perf_counter() - t0, 1e-9), "loss": losses}
        t0 = time.perf_counter()
        history.append(record)
        log.write(record)
        bar.set_postfix(loss=f"{losses['total']:.3f}", acc=f"{losses['acc_offline']:.3f}", refresh=False)
        bar.update(1)
        if (step + 1) % tcfg.checkpoint_every == 0 or step + 1 == tcfg.steps:
            _save(out, model, opt, step + 1, meta, history)
            model.train()
    bar.close()
    log.close()
    if start >= tcfg.steps and not (out / ckpt.META).is_file():
        _save(out, model, opt, start, meta, history)
    return out


def _save(out: Path, model: Annotator, opt, step: int, meta: dict, history: list[dict]) -> None:
    ckpt.save_annotator(out, model, {**meta, "step": step,
                                     "last_loss": history[-1]["loss"] if history else None})
    tensors, groups = ckpt.optimizer_tensors(opt)
    ckpt.save_tensors(out / ckpt.RESUME_WEIGHTS, tensors)
    ckpt.save_json(out / ckpt.RESUME_META, {"step": step, **groups})


def _resume(out: Path, model, opt, cfg, tcfg, dev, fingerprint: str) -> tuple[int, list[dict]]:
    meta = ckpt.read_json(out / ckpt.META)
    if meta.get("fingerprint") != fingerprint:
        raise CheckpointError(f"{out / ckpt.META}: trained on another dataset ({meta.get('dataset')}); "
                              "use another --out or --no-resume")
    if ckpt.config_from_dict(meta.get("annotator", {}), str(out / ckpt.META)) != cfg:
        raise CheckpointError(f"{out / ckpt.META}: saved annotator config differs from this "
                              "run's; use another --out or the same config")
    saved = dict(meta.get("train", {}))
    mine = asdict(tcfg)
    differ = [k for k in mine if k not in ("steps", "checkpoint_every", "num_workers")
              and saved.get(k) != mine[k]]
    if differ:
        raise CheckpointError(f"{out / ckpt.META}: saved train.{differ[0]}={saved.get(differ[0])!r}, "
                              f"this run has {mine[differ[0]]!r}")
    weights = ckpt.read_tensors(out / ckpt.WEIGHTS)
    model.load_state_dict(weights)
    res = ckpt.read_json(out / ckpt.RESUME_META)
    ckpt.load_optimizer(opt, {k: v.to(dev) if k.endswith(("exp_avg", "exp_avg_sq")) else v
                              for k, v in ckpt.read_tensors(out / ckpt.RESUME_WEIGHTS).items()}, res)
    return int(res["step"]), []
