"""Whole-episode (or long-clip) samples for the annotator, from a training-view store.

The policy trains on single frames; the annotator reads an episode's frames as a time
series. A sample is an episode, or a random clip of at most `clip_frames` of it when
training, with per-frame fovea crops (jittered inside the store's margin, as the gaze at
test time is predicted, not recorded), the global view, the left gaze at the crop centre,
the absolute frame indices and the labels. `collate_episodes` pads a batch to its longest
member and marks the padding in `valid`.

Which episodes are "human-labelled" is fixed by `labelled_split`: a seeded fraction
(default 3%, at least one episode), the rest serve as ground truth for evaluation.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import torch
from torch.utils.data import Dataset

from daa.config import DEFAULT_LABEL_FRAC, AnnotatorConfig
from daa.data.loader import apply_augment, augment_params
from daa.data.views import ViewSettings, ViewStore
from daa.errors import ConfigError, DatasetError


def labelled_split(n_episodes: int, frac: float = DEFAULT_LABEL_FRAC,
                   seed: int = 0) -> tuple[list[int], list[int]]:
    """(labelled, unlabelled) episode indices: round(frac * n), at least 1, fixed by seed."""
    if n_episodes <= 0:
        raise DatasetError(None, "no episodes to split into labelled and unlabelled")
    if not 0.0 < frac <= 1.0:
        raise ConfigError(f"label fraction must be in (0, 1], got {frac!r}")
    k = min(n_episodes, max(1, int(round(frac * n_episodes))))
    perm = np.random.default_rng([seed, 0xA77]).permutation(n_episodes)
    return sorted(perm[:k].tolist()), sorted(perm[k:].tolist())


def view_settings(cfg: AnnotatorConfig, margin: float = 0.25) -> ViewSettings:
    """The training-view store the annotator reads (its own image sizes, room for jitter)."""
    return ViewSettings(global_height=cfg.global_height, global_width=cfg.global_width,
                        fovea=cfg.fovea, margin=margin)


class EpisodeSequences(Dataset):
    """Episodes `episodes` of the store at `store_path` as dicts of [T, ...] tensors.

    `train=True`: random clips of at most `cfg.clip_frames`, fovea jitter and one colour /
    lighting change per clip (`daa.data.loader.apply_augment`), drawn from a generator seeded by
    (seed, epoch, episode), so a sample never depends on the worker.
    `train=False`: the whole episode, crops centred on the recorded gaze.
    """

    def __init__(self, store_path: str | Path, episodes: Sequence[int], cfg: AnnotatorConfig,
                 train: bool = True, jitter: float = 0.05, seed: int = 0, color: float = 0.0,
                 lighting: float = 0.0):
        self.store_path = Path(store_path)
        self.episodes = [int(e) for e in episodes]
        self.cfg, self.train, self.jitter, self.seed = cfg, train, jitter, seed
        self.color, self.lighting = color, lighting
        self._store: ViewStore | None = None
        if not self.episodes:
            raise DatasetError(self.store_path, "no episodes selected for the annotator")

    def __getstate__(self):  # worker processes reopen the memory maps
        d = dict(self.__dict__)
        d["_store"] = None
        return d

    @property
    def store(self) -> ViewStore:
        if self._store is None:
            self._store = ViewStore(self.store_path)
            v = self._store.settings
            have, need = v.fovea, self.cfg.fovea
            if have.size != need.size or abs(have.side_frac - need.side_frac) > 1e-9:
                raise DatasetError(self.store_path, f"view store has fovea {have.size} px at "
                                   f"side {have.side_frac}, the annotator needs {need.size} "
                                   f"px at {need.side_frac}")
        return self._store

    def __len__(self) -> int:
        return len(self.episodes)

    def __getitem__(self, key: int | tuple[int, int]) -> dict[str, torch.Tensor]:
        epoch, pos = key if isinstance(key, tuple) else (0, key)
        st, cfg = self.store, self.cfg
        ep = self.episodes[pos]
        info = st.episodes[ep]
        start, length = int(info["start"]), int(info["length"])
        rng = np.random.default_rng([self.seed, epoch, ep])
        a, b = 0, length
        if self.train and length > cfg.clip_frames:
            a = int(rng.integers(0, length - cfg.clip_frames + 1))
            b = a + cfg.clip_frames
        idx = np.arange(start + a, start + b)
        t = len(idx)
        out = {
            "frames": torch.arange(a, b, dtype=torch.int64),
            "labels": torch.from_numpy(st["dual_action"][idx].astype(np.float32)),
            "valid": torch.ones(t, dtype=torch.bool),
        }
        gaze = st["gaze_filled"][idx, :2].astype(np.float32)
        if cfg.uses_fovea:
            v = st.settings
            size = v.fovea.size
            room = (v.stored_size - size) // 2
            shift = np.zeros((t, 2))
            if self.train and self.jitter > 0 and room > 0:
                shift = np.clip(np.round(rng.normal(0.0, self.jitter * size, (t, 2))), -room, room)
            fov = np.empty((t, size, size, 3), np.uint8)
            src = st["fovea_left"]
            for i, (g, (dx, dy)) in enumerate(zip(idx, shift.astype(int), strict=True)):
                ox, oy = room + dx, room + dy
                fov[i] = src[g, oy:oy + size, ox:ox + size]
            out["fovea"] = _tchw(self._augment(fov, rng))
            # The crop centre moved by the shift: one crop pixel is side_frac * W / size px.
            w, h = st.info["image_width"], st.info["image_height"]
            gaze = gaze + np.stack([shift[:, 0] * v.fovea.side_frac / size,
                                    shift[:, 1] * v.fovea.side_frac * w / (size * h)], 1)
        if cfg.uses_global:
            out["global_view"] = _tchw(self._augment(np.asarray(st["global"][idx]), rng))
        out["gaze"] = torch.from_numpy(np.clip(gaze, 0.0, 1.0).astype(np.float32))
        out["episode"] = torch.tensor(ep)
        return out


    def _augment(self, clip: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """The same random colour / lighting change on every frame of a training clip."""
        if not self.train or (self.color <= 0 and self.lighting <= 0):
            return clip
        params = torch.from_numpy(augment_params(rng, self.color, self.lighting)).float()
        x = torch.from_numpy(np.ascontiguousarray(clip)).permute(0, 3, 1, 2).float() / 255.0
        x = apply_augment(x, params[None].expand(len(x), -1))
        return (x * 255.0).round().to(torch.uint8).permute(0, 2, 3, 1).numpy()


def _tchw(images: np.ndarray) -> torch.Tensor:
    """(T, H, W, 3) uint8 -> (T, 3, H, W) uint8 tensor."""
    return torch.from_numpy(np.ascontiguousarray(images)).permute(0, 3, 1, 2).contiguous()


def collate_episodes(items: list[dict[str, torch.Tensor]]) -> dict[str, torch.Tensor]:
    """Stack samples of different lengths, zero-padded to the longest; `valid` marks frames."""
    longest = max(len(it["labels"]) for it in items)
    out = {}
    for key in items[0]:
        if items[0][key].ndim == 0:
            out[key] = torch.stack([it[key] for it in items])
            continue
        padded = []
        for it in items:
            x = it[key]
            pad = longest - len(x)
            if pad:
                x = torch.cat([x, x.new_zeros((pad, *x.shape[1:]))])
            padded.append(x)
        out[key] = torch.stack(padded)
    return out
