"""Torch samples from a training-view store: jittered fovea, augmentation, targets, order.

A sample of frame t holds the model inputs (the left global view, both fovea crops, the
normalised state, the previous command or state, the gaze at the crop centre, the task
index for the language table) and the targets (goal, global trajectory + mask, local
delta or chunk of deltas, dual-action label, gaze cell).
Every random choice of a sample (jitter, colour, lighting) comes from a generator seeded
by (seed, epoch, frame), so a sample does not depend on the worker that made it, on the
number of workers or on where a run was resumed. `StepBatches` fixes the order: one
permutation per epoch, cut into optimiser steps, each cut into one micro-batch per
(process, accumulation step), so 2 processes and 1 process accumulating 2 micro-batches
see the same samples.
"""

from __future__ import annotations

import fnmatch
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from torch.utils.data import DataLoader, Dataset, Sampler

from daa.data.normalize import Normalizer
from daa.data.schema import ARM_OFFSET, GRIPPER, POS
from daa.data.targets import GAZE_GRID, GLOBAL_HORIZON, gaze_cell, local_chunk
from daa.data.views import ViewStore
from daa.errors import ConfigError, DatasetError

# --- which episodes -------------------------------------------------------------------------


def select_episodes(
    store: ViewStore, tasks: Sequence[str] = (), task_groups: Sequence[str] = ()
) -> list[int]:
    """Episodes whose task matches one of `tasks` (exact or shell pattern, e.g. '*red nut*')
    and whose task group is one of `task_groups`; empty filters select everything."""
    eps = store.episodes
    groups = sorted({e["task_group"] for e in eps})
    for g in task_groups:
        if g not in groups:
            raise DatasetError(store.info.get("dataset"), f"no episode of task group {g!r}; "
                               f"groups present: {', '.join(groups)} (instructions are chosen by "
                               "daa train --instructions)")
    for t in tasks:
        if not any(fnmatch.fnmatchcase(e["task"], t) for e in eps):
            raise DatasetError(store.info.get("dataset"), f"no episode with task {t!r}; tasks "
                               f"present: {'; '.join(sorted({e['task'] for e in eps}))}")
    out = []
    for i, e in enumerate(eps):
        if task_groups and e["task_group"] not in task_groups:
            continue
        if tasks and not any(fnmatch.fnmatchcase(e["task"], t) for t in tasks):
            continue
        out.append(i)
    if not out:
        raise DatasetError(store.info.get("dataset"), "no episode matches both the task and task-group filters")
    return out


def split_episodes(episodes: Sequence[int], val_frac: float, seed: int) -> tuple[list[int], list[int]]:
    """A train / validation split by episode, fixed by `seed` (95/5 in the paper).

    At least one validation episode when `val_frac > 0` and there are two or more episodes;
    never an empty training split.
    """
    eps = np.asarray(sorted(episodes), dtype=np.int64)
    if len(eps) == 0:
        raise DatasetError(None, "no episodes to split")
    n_val = int(np.ceil(len(eps) * val_frac)) if val_frac > 0 else 0
    n_val = min(max(n_val, 1 if val_frac > 0 and len(eps) > 1 else 0), len(eps) - 1)
    perm = np.random.default_rng([seed, 0x5B1]).permutation(len(eps))
    val = sorted(eps[perm[:n_val]].tolist())
    train = sorted(eps[perm[n_val:]].tolist())
    return train, val


# --- samples --------------------------------------------------------------------------------


@dataclass(frozen=True)
class SampleSettings:
    """How a sample is drawn from the store."""

    jitter: float = 0.05
    """Std of the fovea-centre shift as a fraction of the fovea side (clipped to the
    store's margin); 0 = centred on the recorded gaze."""
    color: float = 0.0
    """Strength of brightness / contrast / saturation jitter; 0 disables."""
    lighting: float = 0.0
    """Strength of a global illumination gain and colour tint; 0 disables."""
    horizon: int = GLOBAL_HORIZON
    """Steps of the global-action target."""
    chunk: int = 1
    """Steps of the local-action target (`policy.local_chunk`); above 1 a sample also holds
    `local_chunk` (K, 20)."""
    seed: int = 0
    """Seed of the per-sample generators."""
    whole: bool = False
    """Give the whole frames (store built with `whole`) in place of the fovea crops."""
    previous: str = "command"
    """What the sample's `previous` holds: `command` a(t-1) (`policy.previous_command`) or
    `state` s(t-1) (`policy.velocity`); the state s(t) at an episode's first frame."""
    previous_noise: float = 0.0
    """Std (m) of noise on the previous command's arm positions (ten times it on the
    gripper openings, clipped to [0, 1]); 0 disables."""
    gaze_shift: float = 0.0
    """Largest translation of the gaze predictor's global view, as a fraction of its width
    and height (the gaze label moves with it; uncovered pixels are black); 0 disables.
    With few scenes the gaze predictor memorises where objects were; shifted views make
    it find them by how they look."""
    images: tuple[str, ...] = ("global", "fovea")
    """The images a sample holds: `global` (the gaze predictor's view), `fovea` (both eyes'
    crops, or the whole frames with `whole`). A training leaves out what its networks do
    not read (a policy on cached vision maps reads neither); the random draws stay the
    same, so every sample's numbers are those of a sample with both."""

    def __post_init__(self):
        unknown = set(self.images) - {"global", "fovea"}
        if unknown:
            raise ConfigError(f"sample images are global and fovea, got {sorted(unknown)}")


class TrainingSamples(Dataset):
    """Frames `frames` of the store at `store_path` as dicts of tensors (see module doc)."""

    def __init__(self, store_path: str | Path, frames: np.ndarray, normalizer: Normalizer,
                 settings: SampleSettings, grid: tuple[int, int] = GAZE_GRID):
        self.store_path = Path(store_path)
        self.frames = np.asarray(frames, dtype=np.int64)
        self.normalizer = normalizer
        self.settings = settings
        self.grid = grid
        self._store: ViewStore | None = None

    def __getstate__(self):  # worker processes reopen the memory maps instead of copying
        d = dict(self.__dict__)
        d["_store"] = None
        return d

    @property
    def store(self) -> ViewStore:
        if self._store is None:
            self._store = ViewStore(self.store_path)
        return self._store

    def __len__(self) -> int:
        return len(self.frames)

    def __getitem__(self, key: int | tuple[int, int]) -> dict[str, torch.Tensor]:
        epoch, pos = key if isinstance(key, tuple) else (0, key)
        i = int(self.frames[pos])
        st, s = self.store, self.settings
        rng = np.random.default_rng([s.seed, epoch, i])
        v = st.settings
        full, size = v.stored_size, v.fovea.size

        # Fovea window: a `size` square inside the stored crop, shifted by the jitter.
        room = (full - size) // 2
        shift = np.zeros(2)
        if s.jitter > 0 and room > 0:
            shift = np.clip(np.round(rng.normal(0.0, s.jitter * size, 2)), -room, room)
        ox, oy = int(room + shift[0]), int(room + shift[1])
        images: dict[str, np.ndarray] = {}
        if s.whole:  # No-gaze ablation: whole frames, nothing to shift
            shift[:] = 0
            if "fovea" in s.images:
                images["fovea_left"], images["fovea_right"] = st["whole_left"][i], st["whole_right"][i]
        elif "fovea" in s.images:
            images["fovea_left"] = st["fovea_left"][i, oy:oy + size, ox:ox + size]
            images["fovea_right"] = st["fovea_right"][i, oy:oy + size, ox:ox + size]
        raw_left = st["gaze"][i, :2]
        if s.gaze_shift > 0:
            offset = view_offset(rng, s.gaze_shift, st.settings.global_width, st.settings.global_height)
            raw_left = shifted_gaze(raw_left, offset, st.settings.global_width, st.settings.global_height)
            if "global" in s.images:
                images["global_image"] = shifted_image(st["global"][i], offset)
        elif "global" in s.images:
            images["global_image"] = st["global"][i]
        # The shift in image fractions: one output pixel is side_frac * W / size image pixels.
        w, h = st.info["image_width"], st.info["image_height"]
        dx = shift[0] * v.fovea.side_frac / size
        dy = shift[1] * v.fovea.side_frac * w / (size * h)
        gaze = st["gaze_filled"][i] + np.array([dx, dy, dx, dy], dtype=np.float32)

        aug = augment_params(rng, s.color, s.lighting) if s.color > 0 or s.lighting > 0 else None

        nrm = self.normalizer
        k = i + np.arange(s.horizon)
        last = int(st["last_global"][i])
        mask = k <= last
        traj = st["action"][np.minimum(k, last)]  # commanded targets (daa.data.targets)
        state = st["state"][i]
        column = "action" if s.previous == "command" else "state"  # a(t-1) or s(t-1)
        previous = state if st["frame"][i] == 0 else st[column][i - 1]
        if s.previous_noise > 0:
            previous = perturb_command(previous, rng, s.previous_noise)
        cell, valid = gaze_cell(raw_left, self.grid)
        out = {
            **{key: _chw(image) for key, image in images.items()},
            "state": torch.from_numpy(nrm.normalize_state(state).astype(np.float32)),
            "previous": torch.from_numpy(nrm.normalize_state(previous).astype(np.float32)),
            "gaze": torch.from_numpy(np.clip(gaze, 0.0, 1.0).astype(np.float32)),
            "gaze_xy": torch.from_numpy(np.nan_to_num(raw_left, nan=0.0).astype(np.float32)),
            "gaze_valid": torch.tensor(bool(valid)),
            "gaze_cell": torch.tensor(int(cell)),
            "task_index": torch.tensor(int(st.task_index_of(i))),
            "goal": torch.from_numpy(nrm.normalize_state(st["action"][st["episode_end"][i]]).astype(np.float32)),
            "global": torch.from_numpy(nrm.normalize_state(traj).astype(np.float32)),
            "global_mask": torch.from_numpy(mask),
            "local": torch.from_numpy(nrm.normalize_delta(st["action"][i] - state).astype(np.float32)),
            "dual_action": torch.tensor(int(st["dual_action"][i])),
            "index": torch.tensor(i),
        }
        if s.chunk > 1:
            chunk = local_chunk(st["state"], st["action"], s.chunk, np.array([i]), st["episode_end"][i])[0]
            out["local_chunk"] = torch.from_numpy(nrm.normalize_chunk(chunk).astype(np.float32))
        if aug is not None:
            out["augment"] = torch.from_numpy(aug)
        return out


def perturb_command(command: np.ndarray, rng: np.random.Generator, sigma: float) -> np.ndarray:
    """A copy of the 20-D `command` with N(0, sigma) on both arms' positions and
    N(0, 10 sigma) on their gripper openings (clipped to [0, 1])."""
    out = np.array(command, np.float64)
    for offset in ARM_OFFSET.values():
        out[offset + POS.start:offset + POS.stop] += rng.normal(0.0, sigma, 3)
        out[offset + GRIPPER] = np.clip(out[offset + GRIPPER] + rng.normal(0.0, 10 * sigma), 0.0, 1.0)
    return out.astype(np.float32)


def shift_view(image: np.ndarray, gaze_xy: np.ndarray, rng: np.random.Generator,
               max_frac: float) -> tuple[np.ndarray, np.ndarray]:
    """`image` (H, W, 3) translated by a random whole number of pixels, up to `max_frac` of
    each side, and the normalised gaze point (2,) moved with it (NaN if it leaves the view)."""
    h, w = image.shape[:2]
    offset = view_offset(rng, max_frac, w, h)
    return shifted_image(image, offset), shifted_gaze(gaze_xy, offset, w, h)


def view_offset(rng: np.random.Generator, max_frac: float, width: int, height: int) -> tuple[int, int]:
    """A random translation (dx, dy) in whole pixels, up to `max_frac` of each side."""
    dx, dy = (int(v) for v in np.round(rng.uniform(-max_frac, max_frac, 2) * (width, height)))
    return dx, dy


def shifted_image(image: np.ndarray, offset: tuple[int, int]) -> np.ndarray:
    """`image` (H, W, 3) translated by `offset` (dx, dy) pixels, uncovered pixels black."""
    (dx, dy), (h, w) = offset, image.shape[:2]
    out = np.zeros_like(image)
    out[max(dy, 0):h + min(dy, 0), max(dx, 0):w + min(dx, 0)] = \
        image[max(-dy, 0):h + min(-dy, 0), max(-dx, 0):w + min(-dx, 0)]
    return out


def shifted_gaze(gaze_xy: np.ndarray, offset: tuple[int, int], width: int, height: int) -> np.ndarray:
    """The normalised gaze point (2,) of a view translated by `offset` pixels (NaN if it
    leaves the view)."""
    moved = np.asarray(gaze_xy, np.float64) + (offset[0] / width, offset[1] / height)
    if not np.all((moved >= 0) & (moved <= 1)):
        moved = np.full(2, np.nan)
    return moved.astype(np.float32)


def _chw(img: np.ndarray) -> torch.Tensor:
    """(H, W, 3) uint8 -> (3, H, W) uint8 tensor (the trainer scales to [0, 1] on device)."""
    return torch.from_numpy(np.array(img, dtype=np.uint8)).permute(2, 0, 1).contiguous()


AUGMENT_IDENTITY = np.array([1.0, 1.0, 1.0, 0.0, 0.0, 0.0], dtype=np.float32)
"""Augmentation parameters that change nothing: RGB gains, brightness, contrast, saturation."""


def augment_params(rng: np.random.Generator, color: float, lighting: float) -> np.ndarray:
    """One sample's random lighting and colour change, as 6 numbers (applied on the device
    by `apply_augment`, where it costs a fraction of doing it per sample in a worker).

    lighting: a global gain exp(N(0, l)) times a per-channel tint exp(N(0, l / 2));
    color: brightness shift, contrast and saturation factors uniform in +- c.
    """
    p = AUGMENT_IDENTITY.copy()
    if lighting > 0:
        p[:3] = np.exp(rng.normal(0.0, lighting)) * np.exp(rng.normal(0.0, lighting / 2, 3))
    if color > 0:
        p[3:] = rng.uniform(-color, color, 3)
    return p


def apply_augment(images: torch.Tensor, params: torch.Tensor) -> torch.Tensor:
    """The changes `params` [B, 6] applied to images [B, 3, H, W] float in [0, 1].

    Gains per channel, + brightness, contrast about each image's mean, saturation about
    its luma; the result is clipped to [0, 1]. The same parameters on the three images of
    a sample give them one lighting, as in the scene.
    """
    p = params.to(images.dtype)
    x = images * p[:, :3, None, None] + p[:, 3, None, None, None]
    mean = x.mean(dim=(1, 2, 3), keepdim=True)
    x = (x - mean) * (1.0 + p[:, 4, None, None, None]) + mean
    luma = torch.tensor([0.299, 0.587, 0.114], dtype=x.dtype, device=x.device)
    grey = (x * luma[None, :, None, None]).sum(1, keepdim=True)
    x = (x - grey) * (1.0 + p[:, 5, None, None, None]) + grey
    return x.clamp(0.0, 1.0)


# --- order ----------------------------------------------------------------------------------


class StepBatches(Sampler):
    """The micro-batches of one process for one epoch, from optimiser step `start_step` on.

    Each epoch permutes the `n` samples (seeded by seed, epoch) and cuts the permutation
    into steps of `global_batch` samples (dropping the rest); step s holds micro-batches
    j = 0 .. world * accum - 1 of `global_batch / (world * accum)` samples; process `rank`
    takes j = rank * accum .. rank * accum + accum - 1. Items are (epoch, position) pairs.
    """

    def __init__(self, n: int, global_batch: int, epoch: int, seed: int, rank: int = 0,
                 world: int = 1, accum: int = 1, start_step: int = 0, shuffle: bool = True):
        if global_batch % (world * accum):
            raise ConfigError(f"batch of {global_batch} does not split into {world} processes x "
                              f"{accum} accumulation steps")
        self.n, self.global_batch, self.epoch, self.seed = n, global_batch, epoch, seed
        self.rank, self.world, self.accum = rank, world, accum
        self.start_step, self.shuffle = start_step, shuffle
        self.micro = global_batch // (world * accum)

    @staticmethod
    def steps_per_epoch(n: int, global_batch: int) -> int:
        return n // global_batch

    def __len__(self) -> int:
        return max(0, self.steps_per_epoch(self.n, self.global_batch) - self.start_step) * self.accum

    def __iter__(self) -> Iterator[list[tuple[int, int]]]:
        if self.shuffle:
            order = np.random.default_rng([self.seed, self.epoch, 0x0DE]).permutation(self.n)
        else:
            order = np.arange(self.n)
        for s in range(self.start_step, self.steps_per_epoch(self.n, self.global_batch)):
            base = s * self.global_batch
            for a in range(self.accum):
                j = self.rank * self.accum + a
                idx = order[base + j * self.micro: base + (j + 1) * self.micro]
                yield [(self.epoch, int(p)) for p in idx]


def eval_batches(n: int, batch: int, rank: int = 0, world: int = 1) -> list[list[tuple[int, int]]]:
    """Validation micro-batches of one process: every sample once, in order, strided by rank."""
    mine = np.arange(rank, n, world)
    return [[(0, int(p)) for p in mine[a:a + batch]] for a in range(0, len(mine), batch)]


def make_loader(samples: TrainingSamples, batches, num_workers: int = 0) -> DataLoader:
    """A DataLoader over `batches` (a StepBatches or a list of index lists)."""
    return DataLoader(
        samples, batch_sampler=batches, num_workers=num_workers,
        persistent_workers=False, pin_memory=torch.cuda.is_available(),
        prefetch_factor=4 if num_workers > 0 else None,
    )
