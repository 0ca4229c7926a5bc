"""Training views: every frame's model inputs decoded and cropped once, memory-mapped after.

Decoding full-resolution video for every sample starves the GPU. A view store holds, for
every frame of a dataset:
- `global.npy`      (N, 144, 256, 3) uint8, the left global view for the gaze predictor;
- `fovea_left.npy`, `fovea_right.npy` (N, S', S', 3) uint8, square crops centred on the
  recorded gaze (lost samples filled, see `targets.fill_gaze`) with a margin: the crop
  covers side_frac * width * (1 + margin) pixels and is resized to S' = size * (1 + margin),
  so a window of `size` pixels at any offset inside it is exactly the fovea the model sees
  at test time, centred up to margin / 2 of a side away (the training-time jitter);
- with `whole`, `whole_left.npy` / `whole_right.npy` (N, size, size, 3): both whole frames
  resized, the policy's input in the No-gaze ablation (`policy.vision = "global"`);
- the numeric columns and the per-frame target indices (`last_global`, `episode_end`)
  from which `daa.data.loader` assembles the targets (`daa.data.targets`: built from the
  commanded `action` column) without a loop.

The store lives in `<views_dir or the user's cache>/<dataset name>-<path hash>-<key>/`
(`view_dir`), never inside the dataset, where the key hashes the content of the dataset's `meta/` files and the view settings: it is
built once with a progress bar, reused by every later run, and rebuilt only when the
dataset or the settings change. Writes go to a temporary folder renamed at the end, so a
store is either complete or absent.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from tqdm import tqdm

from daa.cache import views_cache
from daa.data.schema import (
    ACTION,
    DUAL_ACTION,
    GAZE,
    IMAGE_LEFT,
    IMAGE_RIGHT,
    STATE,
    STATE_DIM,
)
from daa.data.targets import fill_gaze, last_global_step
from daa.errors import DatasetError
from daa.fovea import Fovea, crop_squares, resize_frames
from daa.vergence import FALLBACK_DEPTH, stereo_gaze_track

FORMAT = 3
"""Version of the store layout; part of the key, so a layout change rebuilds. 3: the
policy's stereo gaze (`gaze_filled`, the crop centres) has its right eye derived from the
left gaze and the recorded depth by the controller's rule (`policy_gaze`); 2 held the
recorded right gaze, which the controller never computes. 2: targets from the commanded
`action` column (1 held measured next states, which the simulator's arms never reach).
A store of another format is refused, never reused."""
IMAGE_ARRAYS = ("global", "fovea_left", "fovea_right")
WHOLE_ARRAYS = ("whole_left", "whole_right")
NUMERIC_ARRAYS = (
    "state", "action", "gaze", "gaze_filled", "dual_action", "episode", "frame",
    "last_global", "episode_end",
)


@dataclass(frozen=True)
class ViewSettings:
    """What a view store holds; every field is part of its key."""

    global_height: int = 144
    """Height of the stored left global view (the gaze predictor's input)."""
    global_width: int = 256
    """Width of the stored left global view."""
    fovea: Fovea = Fovea()
    """The fovea the views are cut at (the run config's `fovea`): its side, its size in
    pixels as the policy sees it, and the vergence hold that derives the right gaze
    (`policy_gaze`)."""
    margin: float = 0.25
    """Extra fraction of the fovea side stored around it, room for the jitter."""
    whole: bool = False
    """Also store both whole frames resized to size x size (the No-gaze ablation's input)."""
    chunk: int = 64
    """Frames decoded at once while building (memory bound, not part of the content)."""

    @property
    def stored_size(self) -> int:
        """Side in pixels of a stored fovea crop: size * (1 + margin), rounded."""
        return int(round(self.fovea.size * (1.0 + self.margin)))

    def key_dict(self) -> dict:
        """The store's key, the fovea's fields flat (as stores have always been keyed)."""
        d = asdict(self)
        d.pop("chunk")
        return d.pop("fovea") | d | {"format": FORMAT}

    @classmethod
    def from_key(cls, key: dict) -> ViewSettings:
        """The inverse of `key_dict` (a store's `view.json` settings)."""
        k = {n: v for n, v in key.items() if n != "format"}
        fovea = Fovea(**{n: k.pop(n) for n in ("side_frac", "size", "vergence_hold") if n in k})
        return cls(fovea=fovea, **k)


# --- keys and locations ---------------------------------------------------------------------


def dataset_fingerprint(root: str | Path) -> str:
    """sha256 of every file under `<root>/meta/` (names and bytes)."""
    meta = Path(root) / "meta"
    if not meta.is_dir():
        raise DatasetError(root, "not a dataset (no meta/ folder)")
    h = hashlib.sha256()
    for p in sorted(q for q in meta.rglob("*") if q.is_file()):
        h.update(str(p.relative_to(meta)).encode() + b"\0")
        h.update(p.read_bytes())
    return h.hexdigest()


def view_key(root: str | Path, settings: ViewSettings) -> str:
    """The store's name: a hash of the dataset's meta files and the view settings."""
    h = hashlib.sha256(dataset_fingerprint(root).encode())
    h.update(json.dumps(settings.key_dict(), sort_keys=True).encode())
    return h.hexdigest()[:16]


def view_dir(root: str | Path, settings: ViewSettings, views_dir: str | Path | None = None) -> Path:
    """Where the store for `root` and `settings` lives: under `views_dir`, else the user's
    cache (`daa.cache.views_cache()`), never inside the dataset. The key hashes the
    dataset's meta files, so a changed dataset gets a new store; the name also hashes
    where the dataset is, so two copies never share one (one of them may have been changed
    in a way its meta files do not show)."""
    key = view_key(root, settings)
    where = hashlib.sha256(str(Path(root).resolve()).encode()).hexdigest()[:8]
    return Path(views_dir or views_cache()) / f"{Path(root).resolve().name}-{where}-{key}"


# --- building -------------------------------------------------------------------------------


def episode_numeric(numeric: dict, where: str) -> dict[str, np.ndarray]:
    """The numeric columns a store needs from `ds.numeric(ep)`, checked and reshaped."""
    missing = [k for k in (STATE, ACTION, GAZE, DUAL_ACTION) if k not in numeric]
    if missing:
        raise DatasetError(where, f"lacks {', '.join(missing)}, needed for training")
    state = np.asarray(numeric[STATE], dtype=np.float32).reshape(-1, STATE_DIM)
    out = {
        "state": state,
        "action": np.asarray(numeric[ACTION], dtype=np.float32).reshape(-1, STATE_DIM),
        "gaze": np.asarray(numeric[GAZE], dtype=np.float32).reshape(-1, 4),
        "dual_action": np.asarray(numeric[DUAL_ACTION]).reshape(-1).astype(np.int64),
    }
    if any(len(v) != len(state) for v in out.values()) or len(state) == 0:
        raise DatasetError(where, "numeric columns have different (or zero) lengths")
    return out


def policy_gaze(ds, ep: int, gaze: np.ndarray, settings: ViewSettings) -> np.ndarray:
    """The stereo gaze [T, 4] the policy is given for episode `ep` of `ds`: the recorded
    gaze with lost samples filled (`fill_gaze`) and, where the dataset has depth, its right
    eye derived from the left gaze and the recorded depth by the controller's rule
    (`daa.vergence.stereo_gaze_track`), so that training sees the gaze execution computes.
    Without depth the recorded right gaze stays (the controller then matches the stereo
    pair)."""
    filled = fill_gaze(gaze)
    if not ds.schema.depth or ds.calibration is None:
        return filled
    key = ds.schema.depth_key
    depth = ds.episode(ep, cameras=[key])[key]
    derived = stereo_gaze_track(filled[:, :2], depth, ds.calibration, settings.fovea.side_frac,
                                settings.fovea.vergence_hold, FALLBACK_DEPTH)
    return derived.astype(np.float32)


def build_views(
    ds,
    settings: ViewSettings,
    views_dir: str | Path | None = None,
    progress: bool = True,
    workers: int = 0,
) -> Path:
    """The store of `ds` (a `DaaDataset`) for `settings`: reused when present, else built
    (decoding episodes in `workers` processes when > 1)."""
    root = Path(ds.root)
    target = view_dir(root, settings, views_dir)
    if (target / "view.json").is_file():
        return target
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = target.parent / f"{target.name}.partial-{os.getpid()}"
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir()
    try:
        _write_store(ds, settings, tmp, progress, workers)
        try:
            tmp.rename(target)
        except OSError:  # another process finished the same store first
            if not (target / "view.json").is_file():
                raise
            shutil.rmtree(tmp, ignore_errors=True)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return target


def _write_store(ds, settings: ViewSettings, out: Path, progress: bool, workers: int) -> None:
    episodes = list(range(ds.num_episodes))
    if not episodes:
        raise DatasetError(ds.root, "dataset has no episodes")
    numerics = [episode_numeric(ds.numeric(ep), f"{ds.root} episode {ep}") for ep in episodes]
    lengths = np.array([len(n["state"]) for n in numerics], dtype=np.int64)
    starts = np.concatenate([[0], np.cumsum(lengths)[:-1]]).astype(np.int64)
    total = int(lengths.sum())

    arrays: dict[str, np.ndarray] = {}
    for name, key in (("state", "state"), ("action", "action"), ("gaze", "gaze"),
                      ("dual_action", "dual_action")):
        arrays[name] = np.concatenate([n[key] for n in numerics])
    arrays["gaze_filled"] = np.concatenate(
        [policy_gaze(ds, ep, n["gaze"], settings) for ep, n in zip(episodes, numerics, strict=True)])
    arrays["episode"] = np.repeat(np.arange(len(episodes), dtype=np.int64), lengths)
    arrays["frame"] = np.concatenate([np.arange(n, dtype=np.int64) for n in lengths])
    # Global index (into action) of the last command of each frame's global action.
    arrays["last_global"] = np.concatenate(
        [s + last_global_step(n["dual_action"]) for s, n in zip(starts, numerics, strict=True)]
    )
    arrays["episode_end"] = np.repeat(starts + lengths - 1, lengths)
    for name in NUMERIC_ARRAYS:
        np.save(out / f"{name}.npy", arrays[name])

    s = settings
    shapes = {"global": (s.global_height, s.global_width, 3),
              "fovea_left": (s.stored_size, s.stored_size, 3),
              "fovea_right": (s.stored_size, s.stored_size, 3)}
    if s.whole:
        shapes |= {name: (s.fovea.size, s.fovea.size, 3) for name in WHOLE_ARRAYS}
    for name, shape in shapes.items():
        np.lib.format.open_memmap(out / f"{name}.npy", mode="w+", dtype=np.uint8, shape=(total, *shape))
    bar = tqdm(total=total, desc="building training views", unit="frame", disable=not progress)
    jobs = [(int(ep), int(st), int(n)) for ep, st, n in zip(episodes, starts, lengths, strict=True)]
    if workers <= 1:
        for ep, st, n in jobs:
            bar.update(_fill_episode(ds, out, s, ep, st, n, arrays["gaze_filled"][st:st + n]))
    else:  # one episode per task; every worker opens the dataset and the memory maps itself
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        ctx = multiprocessing.get_context("spawn")  # no fork of a process holding torch threads
        with ProcessPoolExecutor(workers, mp_context=ctx) as pool:
            futures = [pool.submit(_fill_episode_worker, str(ds.root), str(out), s, ep, st, n,
                                   arrays["gaze_filled"][st:st + n]) for ep, st, n in jobs]
            for f in futures:
                bar.update(f.result())
    bar.close()

    info = {
        "format": FORMAT,
        "settings": s.key_dict(),
        "dataset": str(Path(ds.root).resolve()),
        "fingerprint": dataset_fingerprint(ds.root),
        "num_frames": total,
        "image_width": ds.schema.image_width,
        "image_height": ds.schema.image_height,
        "episodes": [
            {"index": ep, "start": int(st), "length": int(n), "task_index": _task_index(ds, ep),
             "task": ds.episode_task(ep), "task_group": ds.episode_meta(ep).task_group}
            for ep, st, n in zip(episodes, starts, lengths, strict=True)
        ],
        "tasks": list(ds.tasks),
    }
    (out / "view.json").write_text(json.dumps(info, indent=1) + "\n")


def _fill_episode(ds, out: Path, s: ViewSettings, ep: int, start: int, length: int,
                  gaze: np.ndarray) -> int:
    """Decode one episode chunk by chunk and write its rows of the image arrays."""
    img = {name: np.load(out / f"{name}.npy", mmap_mode="r+")
           for name in IMAGE_ARRAYS + (WHOLE_ARRAYS if s.whole else ())}
    side_px = s.fovea.side_px(ds.schema.image_width) * s.stored_size / s.fovea.size
    for a in range(0, length, s.chunk):
        b = min(length, a + s.chunk)
        frames = ds.episode(ep, start=a, stop=b, cameras=(IMAGE_LEFT, IMAGE_RIGHT))
        left, right = _camera(frames, IMAGE_LEFT, ds, ep), _camera(frames, IMAGE_RIGHT, ds, ep)
        if len(left) != b - a or len(right) != b - a:
            raise DatasetError(ds.root, f"episode {ep}: decoded {len(left)} frames, expected {b - a}")
        g, rows = gaze[a:b], slice(start + a, start + b)
        img["global"][rows] = resize_frames(left, s.global_height, s.global_width)
        img["fovea_left"][rows] = crop_squares(left, g[:, :2], side_px, s.stored_size)
        img["fovea_right"][rows] = crop_squares(right, g[:, 2:], side_px, s.stored_size)
        if s.whole:
            img["whole_left"][rows] = resize_frames(left, s.fovea.size, s.fovea.size)
            img["whole_right"][rows] = resize_frames(right, s.fovea.size, s.fovea.size)
    for m in img.values():
        m.flush()
    return length


def _fill_episode_worker(root: str, out: str, s: ViewSettings, ep: int, start: int, length: int,
                         gaze: np.ndarray) -> int:
    import torch

    from daa.data.reader import DaaDataset

    torch.set_num_threads(1)
    return _fill_episode(DaaDataset(root), Path(out), s, ep, start, length, gaze)


def _camera(frames: dict, key: str, ds, ep: int) -> np.ndarray:
    if key not in frames:
        raise DatasetError(ds.root, f"episode {ep} lacks {key}, needed for training views")
    arr = np.asarray(frames[key])
    if arr.ndim != 4 or arr.shape[-1] != 3 or arr.dtype != np.uint8:
        raise DatasetError(ds.root, f"episode {ep}: {key} has shape {arr.shape} {arr.dtype}, "
                                    "expected (T, H, W, 3) uint8")
    return arr


def _task_index(ds, ep: int) -> int:
    task = ds.episode_task(ep)
    tasks = list(ds.tasks)
    if task not in tasks:
        raise DatasetError(ds.root, f"episode {ep}: task {task!r} is not in meta/tasks")
    return tasks.index(task)


# --- reading --------------------------------------------------------------------------------


class ViewStore:
    """A built store, memory-mapped read-only (cheap to open in every loader worker)."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        info_path = self.path / "view.json"
        if not info_path.is_file():
            raise DatasetError(self.path, "not a complete training-view store (no view.json)")
        self.info = json.loads(info_path.read_text())
        if self.info.get("format") != FORMAT:
            raise DatasetError(info_path, f"training-view store of format {self.info.get('format')}, "
                               f"expected {FORMAT} (an older daa built it, with other targets); "
                               "delete the folder and train again to rebuild it")
        self.settings = ViewSettings.from_key(self.info["settings"])
        self.num_frames = int(self.info["num_frames"])
        self.episodes = self.info["episodes"]
        self.tasks: list[str] = self.info["tasks"]
        self.arrays: dict[str, np.ndarray] = {}
        for name in NUMERIC_ARRAYS:
            self.arrays[name] = np.load(self.path / f"{name}.npy", allow_pickle=False)
        for name in IMAGE_ARRAYS + (WHOLE_ARRAYS if self.settings.whole else ()):
            self.arrays[name] = np.load(self.path / f"{name}.npy", mmap_mode="r", allow_pickle=False)
        bad = [n for n, a in self.arrays.items() if len(a) != self.num_frames]
        if bad:
            raise DatasetError(self.path, f"arrays {', '.join(bad)} do not hold {self.num_frames} frames")
        per_ep = np.array([e["task_index"] for e in self.episodes], dtype=np.int64)
        self.frame_task = per_ep[self.arrays["episode"]]

    def __getitem__(self, name: str) -> np.ndarray:
        return self.arrays[name]

    @property
    def num_episodes(self) -> int:
        return len(self.episodes)

    def episode_frames(self, episodes: list[int] | np.ndarray) -> np.ndarray:
        """Global frame indices of the given episodes, in order."""
        parts = [np.arange(self.episodes[e]["start"], self.episodes[e]["start"] + self.episodes[e]["length"])
                 for e in episodes]
        return np.concatenate(parts).astype(np.int64) if parts else np.zeros(0, np.int64)

    def task_index_of(self, i: int) -> int:
        """Task index (into `tasks`) of global frame `i`."""
        return int(self.frame_task[i])
