"""Predicting dual-action labels for whole episodes, and writing the annotated dataset.

`annotate_dataset` reads every episode of a dataset, keeps the labels of the episodes a
human labelled (the annotator's training episodes, or any whose metadata says
`extra["labels"] == "human"`) and replaces the others with the annotator's offline
prediction, writing a new dataset through `DatasetWriter` (the original is never opened
for writing). Each episode's `extra` records `labels: human|predicted` and the checkpoint
that predicted it. Episodes already in the output (an interrupted run) are checked against
the input and skipped, so re-running the command resumes.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from daa.annotate.checkpoint import load_annotator
from daa.annotate.metrics import smooth_labels
from daa.data.schema import DUAL_ACTION, GAZE, IMAGE_LEFT
from daa.data.targets import fill_gaze
from daa.errors import ConfigError, DatasetError
from daa.fovea import crop_squares, resize_frames
from daa.models.annotator import Annotator

HUMAN, PREDICTED = "human", "predicted"


@torch.no_grad()
def episode_logits(model: Annotator, sample: dict[str, torch.Tensor], mode: str = "offline",
                   chunk: int = 256) -> np.ndarray:
    """Per-frame logits of one whole episode; `sample` holds unbatched [T, ...] tensors.

    The backbone runs on `chunk` frames at a time (bounded memory), the Transformer on the
    whole episode at once.
    """
    model.eval()
    dev = next(model.parameters()).device
    t = len(sample["gaze"])
    parts = []
    for a in range(0, t, chunk):
        def piece(key, a=a):
            x = sample.get(key)
            return None if x is None else x[None, a:a + chunk].to(dev)
        parts.append(model.frame_tokens(piece("fovea"), piece("global_view"), piece("gaze")))
    tokens = torch.cat(parts, dim=1)
    frames = sample.get("frames", torch.arange(t))[None].to(dev)
    valid = torch.ones(1, t, dtype=torch.bool, device=dev)
    return model.temporal(tokens, frames, valid, mode)[0].float().cpu().numpy()


def frames_to_sample(model: Annotator, left: np.ndarray, gaze: np.ndarray) -> dict[str, torch.Tensor]:
    """Model inputs of an episode from its decoded left images (T, H, W, 3) and gaze (T, 4).

    The same crops and resizing as the training-view store, so the network sees at
    labelling time what it saw in training.
    """
    cfg = model.cfg
    g = fill_gaze(np.asarray(gaze, dtype=np.float32))[:, :2]
    out = {"gaze": torch.from_numpy(np.clip(g, 0.0, 1.0).astype(np.float32)),
           "frames": torch.arange(len(left))}
    if cfg.uses_fovea:
        crops = crop_squares(left, g, cfg.fovea.side_px(left.shape[2]), cfg.fovea.size)
        out["fovea"] = torch.from_numpy(crops).permute(0, 3, 1, 2).contiguous()
    if cfg.uses_global:
        small = resize_frames(left, cfg.global_height, cfg.global_width)
        out["global_view"] = torch.from_numpy(small).permute(0, 3, 1, 2).contiguous()
    return out


def probs_to_labels(probs: np.ndarray, threshold: float = 0.5, min_run: int = 1) -> np.ndarray:
    """0/1 labels (T,) int64 from p(local), runs shorter than `min_run` frames removed."""
    return smooth_labels((np.asarray(probs) >= threshold).astype(np.int64), min_run)


def annotate_dataset(
    model_path: str | Path,
    data: str | Path,
    out: str | Path,
    device: str = "auto",
    threshold: float = 0.5,
    min_run: int = 1,
    progress: bool = True,
) -> dict:
    """Write `out`: `data` with predicted labels for unlabelled episodes. Returns a summary."""
    from daa.data.reader import DaaDataset
    from daa.data.views import dataset_fingerprint
    from daa.data.writer import DatasetWriter
    from daa.train.distributed import pick_device

    data, out = Path(data), Path(out)
    if out.resolve() == data.resolve():
        raise ConfigError(f"--out {out} is the input dataset; the annotated copy needs its own folder")
    if not 0.0 < threshold < 1.0:
        raise ConfigError(f"threshold must be in (0, 1), got {threshold!r}")
    model, meta = load_annotator(model_path, pick_device(device))
    same_data = meta.get("fingerprint") == dataset_fingerprint(data)
    human = set(meta.get("labelled_episodes", [])) if same_data else set()
    summary = {HUMAN: 0, PREDICTED: 0, "skipped": 0, "changed_frames": 0, "frames": 0}
    with DaaDataset(data) as ds, DatasetWriter(out, ds.schema, ds.calibration,
                                               ds.robot_type or "dual_ur5e") as writer:
        done = writer.num_episodes
        if done > ds.num_episodes:
            raise DatasetError(out, f"holds {done} episodes, more than the {ds.num_episodes} of {data}")
        _check_done(ds, writer, done, out)
        summary["skipped"] = done
        bar = tqdm(total=ds.num_episodes, initial=done, desc="annotating", unit="episode",
                   disable=not progress)
        for ep in range(done, ds.num_episodes):
            frames = ds.episode(ep)
            ep_meta = ds.episode_meta(ep)
            is_human = ep in human or ep_meta.extra.get("labels") == HUMAN
            old = np.asarray(frames[DUAL_ACTION]).reshape(-1)
            extra = dict(ep_meta.extra)
            if is_human:
                extra["labels"] = HUMAN
            else:
                sample = frames_to_sample(model, frames[IMAGE_LEFT], frames[GAZE])
                probs = 1.0 / (1.0 + np.exp(-episode_logits(model, sample, "offline")))
                labels = probs_to_labels(probs, threshold, min_run)
                frames[DUAL_ACTION] = labels[:, None]
                summary["changed_frames"] += int((labels != old).sum())
                extra.update(labels=PREDICTED, annotator=str(Path(model_path).resolve()),
                             annotator_step=meta.get("step"))
            summary["frames"] += len(old)
            summary[HUMAN if is_human else PREDICTED] += 1
            new_meta = type(ep_meta)(**{**ep_meta.to_dict(), "extra": extra})
            writer.write_episode(frames, ds.episode_task(ep), new_meta)
            bar.update(1)
        bar.close()
    return summary


def _check_done(ds, writer, done: int, out: Path) -> None:
    """The episodes already in `out` must be the first `done` of the input, in order."""
    from daa.data.reader import DaaDataset

    if done == 0:
        return
    with DaaDataset(out) as prev:
        for ep in range(done):
            if (prev.episode_task(ep) != ds.episode_task(ep)
                    or prev.episode_length(ep) != ds.episode_length(ep)):
                raise DatasetError(out, f"episode {ep} differs from {ds.root}'s (task or length): "
                                   "not an annotation of this dataset; choose another --out")
