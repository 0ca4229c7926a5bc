"""Full integrity check of a dataset: every problem found, one line each.

`deep=True` also hashes every data and video file and compares it with the SHA-256 the
writer recorded (daa.data.checksums): byte flips inside video frame data decode without an
error and parquet pages can too, so only the digest catches them."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from tqdm import tqdm

from daa.data import checksums, layout
from daa.data.confine import confined_file
from daa.data.meta import read_episode_rows
from daa.data.reader import DaaDataset
from daa.data.schema import EPISODE_INDEX, INDEX, TASK_INDEX
from daa.data.stats import stats_problems
from daa.data.video import VideoFile
from daa.errors import DaaError


def validate_dataset(
    root: str | Path,
    decode_video: bool = True,
    progress: bool = False,
    deep: bool = False,
    notes: list[str] | None = None,
) -> list[str]:
    """Problems of the dataset at `root` (empty when valid). Decodes every video frame.

    `deep`: also verify every data and video file against its recorded SHA-256; a mismatch
    is a problem naming the file. What is worth knowing but not wrong (a dataset written
    before checksums were recorded) is appended to `notes` when given."""
    root = Path(root)
    try:
        ds = DaaDataset(root)
    except DaaError as e:
        return [str(e)]
    problems: list[str] = []
    expect_from = 0
    for ep in tqdm(range(ds.num_episodes), desc="validate", disable=not progress):
        row = ds.episode_row(ep)
        length = int(row["length"])
        where = f"{root / layout.EPISODES_DIR}: episode {ep}"
        if (
            row["dataset_from_index"] != expect_from
            or row["dataset_to_index"] != expect_from + length
        ):
            problems.append(
                f"{where}: frame range {row['dataset_from_index']}:{row['dataset_to_index']}, "
                f"expected {expect_from}:{expect_from + length}"
            )
        expect_from = int(row["dataset_to_index"])
        task = row["tasks"][0] if row.get("tasks") else None
        if task not in ds.tasks:
            problems.append(f"{where}: task {task!r} not in {layout.TASKS_PATH}")
        try:
            cols = ds.numeric(ep)
        except DaaError as e:
            problems.append(str(e))
            continue
        if not np.array_equal(
            cols[INDEX], np.arange(row["dataset_from_index"], row["dataset_from_index"] + length)
        ):
            problems.append(f"{where}: index column is not {row['dataset_from_index']}..")
        if (cols[EPISODE_INDEX] != ep).any():
            problems.append(f"{where}: episode_index column is not {ep}")
        if task in ds.tasks and (cols[TASK_INDEX] != ds.tasks.index(task)).any():
            problems.append(f"{where}: task_index column does not match task {task!r}")
        gaze = cols["gaze"]
        finite = gaze[np.isfinite(gaze)]
        if finite.size and (finite.min() < -0.5 or finite.max() > 1.5):
            problems.append(
                f"{where}: gaze outside [0, 1] ({finite.min():.2f}..{finite.max():.2f})"
            )
        for key in ds.image_keys:
            feat = ds.schema.features[key]
            try:
                if feat.kind == "video":
                    problems += _check_video(ds, ep, key, length, decode_video)
                else:
                    ds.episode(ep, cameras=(key,))
            except DaaError as e:
                problems.append(str(e))
    if not (root / layout.STATS_PATH).exists():
        problems.append(f"{root / layout.STATS_PATH}: file not found")
    else:
        try:
            missing = [k for k in ds.schema.features if k not in ds.stats]
            if missing:
                problems.append(f"{root / layout.STATS_PATH}: no stats for {', '.join(missing)}")
        except DaaError as e:
            problems.append(str(e))
    problems += _check_episode_stats(ds)
    try:
        problems += [
            f"{p}: orphan file (not in meta; the next writer removes it)" for p in _orphans(ds)
        ]
    except DaaError as e:  # a file pointer that names no file: orphans cannot be told
        problems.append(str(e))
    if deep:
        found, said = checksums.verify_dataset(ds)
        problems += found
        if notes is not None:
            notes += said
    ds.close()
    return list(dict.fromkeys(problems))  # a bad row can be met by two checks


def _check_episode_stats(ds: DaaDataset) -> list[str]:
    """Every feature's `stats/...` columns of every episode: LeRobot merges them when it
    loads the dataset and the writer when it resumes, so a corrupt one breaks both."""
    where = ds.root / layout.EPISODES_DIR
    try:
        rows = read_episode_rows(ds.root, ds.num_episodes, with_stats=True)
    except DaaError as e:
        return [str(e)]
    problems = []
    for row in rows:
        for key, feat in ds.schema.features.items():
            raw = {c.rsplit("/", 1)[1]: v for c, v in row.items() if c.startswith(f"stats/{key}/")
                   and c.count("/") == key.count("/") + 2}
            shape = (3, 1, 1) if feat.kind in ("video", "image") else (int(np.prod(feat.shape)),)
            if feat.kind == "depth" and np.size(raw.get("mean", 0)) != shape[0]:
                # daa's: over the whole map (per pixel in older datasets); LeRobot's own:
                # (1, 1, 1) for a depth camera, per column (W,) for an (H, W) array
                ndim, size = np.ndim(raw.get("mean", 0)), np.size(raw.get("mean", 0))
                shape = (1, 1, 1) if ndim == 3 else (feat.shape[-1],) if size == feat.shape[-1] else (1,)
            problems += [f"{where}: episode {row[EPISODE_INDEX]}: stats/{key}: {p}"
                         for p in stats_problems(raw, shape, int(row["length"]))]
    return problems


def _check_video(ds: DaaDataset, ep: int, key: str, length: int, decode: bool) -> list[str]:
    path = confined_file(ds.root, ds.video_file(ep, key))
    with VideoFile(path, ds.fps) as video:
        if not decode:
            return []
        offset = ds.video_offset(ep, key)
        frames = video.read(range(offset, offset + length))
    want = ds.schema.features[key].shape
    if frames.shape[1:] != want:
        return [f"{path}: frames {frames.shape[1:]}, expected {want}"]
    return []


def _orphans(ds: DaaDataset) -> list[Path]:
    """Files under data/, videos/ (and meta/episodes/ for daa's grouping) no episode uses."""
    used = set()
    for ep in range(ds.num_episodes):
        row = ds.episode_row(ep)
        used.add(ds.data_file(ep))
        for key in ds.camera_keys:
            if f"videos/{key}/chunk_index" in row:
                used.add(ds.video_file(ep, key))
        if "meta/episodes/chunk_index" in row:
            used.add(ds.root / layout.EPISODES_PATH.format(**ds.file_pointer(ep, "meta/episodes")))
    out = []
    subs = ["data", "videos"]
    if ds.num_episodes and "meta/episodes/chunk_index" in ds.episode_row(0):
        subs.append(layout.EPISODES_DIR)
    for sub in subs:
        folder = ds.root / sub
        if folder.exists():
            out += [p for p in sorted(folder.rglob("*")) if p.is_file() and p not in used]
    return out
