"""Scoring a trained annotator against the ground-truth labels it did not train on.

The labelled fraction trains the annotator; every other episode's stored label is ground
truth. Both attention patterns are scored: `offline` (labelling recorded data) and
`causal` (what the controller gets online; equal to the streaming mode). The result is a
plain dict (scores per mode, per-episode predictions for plots); `plot_episodes` renders
predicted p(local) against the true label for a few episodes.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from tqdm import tqdm

from daa.annotate.checkpoint import load_annotator
from daa.annotate.metrics import score_labels
from daa.annotate.predict import episode_logits, probs_to_labels
from daa.annotate.sequences import EpisodeSequences, view_settings
from daa.config import ATTENTION_MODES
from daa.errors import DatasetError


def evaluate_annotator(
    model_path: str | Path,
    data: str | Path,
    episodes: Sequence[int] | None = None,
    modes: Sequence[str] = ATTENTION_MODES,
    views_dir: str | Path | None = None,
    device: str = "auto",
    threshold: float = 0.5,
    min_run: int = 1,
    progress: bool = True,
) -> dict:
    """Scores per mode on `episodes` (default: those the checkpoint did not train on)."""
    from daa.data.reader import DaaDataset
    from daa.data.views import build_views, dataset_fingerprint
    from daa.train.distributed import pick_device

    model, meta = load_annotator(model_path, pick_device(device))
    with DaaDataset(data) as ds:
        store = build_views(ds, view_settings(model.cfg), views_dir, progress=progress)
        n = ds.num_episodes
    trained_here = meta.get("fingerprint") == dataset_fingerprint(data)
    if episodes is None:
        episodes = meta.get("unlabelled_episodes", []) if trained_here else list(range(n))
    episodes = [int(e) for e in episodes]
    bad = [e for e in episodes if not 0 <= e < n]
    if bad:
        raise DatasetError(data, f"episode {bad[0]} outside 0..{n - 1}")
    if not episodes:
        raise DatasetError(data, "no episodes to evaluate (every episode was a training one)")
    overlap = sorted(set(episodes) & set(meta.get("labelled_episodes", []))) if trained_here else []
    seqs = EpisodeSequences(store, episodes, model.cfg, train=False)
    true, probs = [], {m: [] for m in modes}
    for pos in tqdm(range(len(seqs)), desc="evaluating annotator", unit="episode",
                    disable=not progress):
        sample = seqs[pos]
        true.append(sample["labels"].numpy().astype(np.int64))
        for mode in modes:
            logits = episode_logits(model, sample, mode)
            probs[mode].append(1.0 / (1.0 + np.exp(-logits)))
    scores = {m: score_labels(true, [probs_to_labels(p, threshold, min_run) for p in probs[m]]
                              ).to_dict() for m in modes}
    baseline = None
    if trained_here and meta.get("labelled_episodes"):
        train_seqs = EpisodeSequences(store, meta["labelled_episodes"], model.cfg, train=False)
        switch = time_baseline([train_seqs[i]["labels"].numpy() for i in range(len(train_seqs))])
        baseline = {"switch_frame": switch, **score_labels(
            true, [(np.arange(len(t)) >= switch).astype(np.int64) for t in true]).to_dict()}
    return {
        "checkpoint": str(Path(model_path).resolve()),
        "dataset": str(Path(data).resolve()),
        "inputs": model.cfg.inputs,
        "episodes": episodes,
        "trained_on": meta.get("labelled_episodes", []) if trained_here else [],
        "overlap_with_training": overlap,
        "threshold": threshold,
        "min_run": min_run,
        "scores": scores,
        "time_baseline": baseline,
        "true": true,
        "probs": probs,
    }


def time_baseline(train_labels: Sequence[np.ndarray]) -> int:
    """The median first local frame of the training episodes: the switch frame of a labeller
    that looks at the clock only (global before it, local after). A yardstick: an annotator
    must beat it to have learned anything from the images."""
    firsts = [int(np.argmax(y)) if np.any(y) else len(y) for y in
              (np.asarray(t).reshape(-1) > 0 for t in train_labels)]
    return int(np.median(firsts))


def save_result(result: dict, path: str | Path) -> Path:
    """The scores (without per-frame arrays) as JSON."""
    path = Path(path)
    keep = {k: v for k, v in result.items() if k not in ("true", "probs")}
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(keep, indent=1) + "\n")
    return path


def plot_episodes(result: dict, path: str | Path, n: int = 4, threshold: float = 0.5) -> Path:
    """A figure of true labels and predicted p(local) per mode for the first `n` episodes."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = max(1, min(n, len(result["true"])))
    fig, axes = plt.subplots(n, 1, figsize=(9, 1.9 * n), sharex=False, squeeze=False)
    for i in range(n):
        ax = axes[i, 0]
        y = result["true"][i]
        t = np.arange(len(y))
        ax.fill_between(t, 0, y, step="post", color="0.85", label="true (local = 1)")
        for mode, style in zip(result["probs"], ("C0-", "C3--"), strict=False):
            ax.plot(t, result["probs"][mode][i], style, lw=1.4, drawstyle="steps-post",
                    label=f"p(local) {mode}")
        ax.axhline(threshold, color="0.5", lw=0.6, ls=":")
        ax.set_ylim(-0.05, 1.05)
        ax.set_ylabel(f"ep {result['episodes'][i]}")
        if i == 0:
            ax.legend(loc="upper left", fontsize=7, ncol=3)
    axes[-1, 0].set_xlabel("frame")
    fig.suptitle(f"dual-action annotator ({result['inputs']}): predicted vs true", fontsize=10)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
