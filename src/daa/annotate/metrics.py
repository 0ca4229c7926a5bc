"""How well predicted dual-action labels match the ground truth: pure functions on arrays.

Frame accuracy alone hides what the controller cares about: *when* it hands over from the
global trajectory to local reaction. So besides accuracy and the F1 of the local class we
measure the switch time: each global->local switch of the ground truth (a frame t with
label 1 whose predecessor is 0; before its first frame an episode counts as global, so a
local frame 0 is a switch at 0) is matched to the nearest predicted switch, and the error
is their distance in frames. A true switch with no predicted switch
anywhere in the episode costs the episode length (the worst possible), so a model that
never switches cannot score well.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass

import numpy as np


def switch_frames(labels: np.ndarray) -> np.ndarray:
    """Frames t where the label goes from 0 (global) at t-1 to 1 (local) at t: (T,) -> (K,).

    Before frame 0 the episode counts as global, so a local frame 0 is a switch at 0.
    """
    y = np.concatenate([[False], np.asarray(labels).reshape(-1).astype(bool)])
    return np.flatnonzero(y[1:] & ~y[:-1])


def switch_errors(true: np.ndarray, pred: np.ndarray) -> np.ndarray:
    """|t_true - nearest predicted switch| in frames for each true switch: -> (K,) float.

    A true switch with no predicted switch in the episode costs the episode length.
    """
    ts, ps = switch_frames(true), switch_frames(pred)
    if len(ts) == 0:
        return np.zeros(0)
    if len(ps) == 0:
        return np.full(len(ts), float(len(np.asarray(true).reshape(-1))))
    return np.abs(ts[:, None] - ps[None, :]).min(axis=1).astype(float)


def smooth_labels(labels: np.ndarray, min_run: int) -> np.ndarray:
    """Remove runs shorter than `min_run` frames (each takes its left neighbour's label).

    Per-frame predictions flicker near a switch; a flicker adds a spurious switch.
    """
    y = np.asarray(labels).reshape(-1).astype(np.int64).copy()
    if min_run <= 1 or len(y) == 0:
        return y
    start = 0
    for t in range(1, len(y) + 1):
        if t == len(y) or y[t] != y[start]:
            if t - start < min_run and start > 0:
                y[start:t] = y[start - 1]
            start = t
    return y


@dataclass
class LabelScores:
    """Agreement of predicted with true labels over a set of episodes."""

    accuracy: float
    """Fraction of frames whose predicted label is the true one."""
    f1_local: float
    """F1 score of the local-action class (1); 1.0 when neither has a local frame."""
    precision_local: float
    """Precision of the local class."""
    recall_local: float
    """Recall of the local class."""
    switch_mae: float
    """Mean |error| in frames of the global->local switch times (NaN without true switches)."""
    true_switches: int
    """Number of global->local switches in the ground truth."""
    pred_switches: int
    """Number of global->local switches in the predictions."""
    frames: int
    """Frames scored."""
    episodes: int
    """Episodes scored."""

    def to_dict(self) -> dict:
        return asdict(self)


def score_labels(true: Sequence[np.ndarray], pred: Sequence[np.ndarray]) -> LabelScores:
    """Scores of per-episode predicted labels against the true ones (lists of (T_i,) 0/1)."""
    if len(true) != len(pred):
        raise ValueError(f"{len(true)} true episodes but {len(pred)} predicted")
    tp = fp = fn = correct = n = 0
    errors, n_true, n_pred = [], 0, 0
    for t, p in zip(true, pred, strict=True):
        t = np.asarray(t).reshape(-1).astype(bool)
        p = np.asarray(p).reshape(-1).astype(bool)
        if t.shape != p.shape:
            raise ValueError(f"episode with {len(t)} true labels but {len(p)} predicted")
        tp += int((t & p).sum())
        fp += int((~t & p).sum())
        fn += int((t & ~p).sum())
        correct += int((t == p).sum())
        n += len(t)
        errors.append(switch_errors(t, p))
        n_true += len(switch_frames(t))
        n_pred += len(switch_frames(p))
    precision = tp / (tp + fp) if tp + fp else 1.0 if fn == 0 else 0.0
    recall = tp / (tp + fn) if tp + fn else 1.0
    f1 = 2 * tp / (2 * tp + fp + fn) if tp + fp + fn else 1.0
    err = np.concatenate(errors) if errors else np.zeros(0)
    return LabelScores(
        accuracy=correct / n if n else float("nan"),
        f1_local=f1, precision_local=precision, recall_local=recall,
        switch_mae=float(err.mean()) if len(err) else float("nan"),
        true_switches=n_true, pred_switches=n_pred, frames=n, episodes=len(true),
    )
