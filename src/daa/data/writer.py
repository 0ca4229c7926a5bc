"""DatasetWriter: append whole episodes to a LeRobot v3.0 dataset, crash-safely.

An episode is written as new files under temp names, fsynced and renamed into place; then
the tasks, the episodes table and stats.json are replaced atomically, and last
`meta/info.json` (whose `total_episodes` is the commit point). A writer killed at any moment
leaves the committed episodes readable; the next writer removes what the dead one left.
One writer at a time: an exclusive `flock` on `.daa-writer.lock` in the dataset root.
Each finished data and video file's SHA-256 goes into info.json with the episode's commit
(daa.data.checksums), for `daa dataset validate --deep`.

A writer deletes only what it can prove a writer made: files named like the layout's data,
video and episode files (or its temp files) that no committed episode uses, in a dataset
(`meta/info.json`) or in a folder a writer found new or empty (`.daa-created`). It refuses
a non-empty folder that is neither, and never touches any other file.
"""

from __future__ import annotations

import fcntl
import os
import re
import shutil
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from daa.checksum import sha256_file
from daa.data import checksums, layout, stats, tables
from daa.data.confine import confined_file
from daa.data.episode import meta_from_row, meta_to_row, row_stats, validate_frames
from daa.data.meta import read_episode_rows, read_tasks
from daa.data.schema import (
    DUAL_ACTION,
    EPISODE_INDEX,
    FRAME_INDEX,
    INDEX,
    TASK_INDEX,
    TIMESTAMP,
    EpisodeMeta,
    Schema,
    StereoCalibration,
)
from daa.data.video import VideoCodec, encode_video
from daa.errors import DatasetError, SchemaError, WriterLockedError

if TYPE_CHECKING:
    from daa.data.reader import DaaDataset

_OWN_FILE = re.compile(
    r"(data/chunk-\d{3,}/file-\d{3,}\.parquet"
    r"|videos/[^/]+/chunk-\d{3,}/file-\d{3,}\.mp4"
    r"|meta/episodes/chunk-\d{3,}/file-\d{3,}\.parquet)"
)
"""Relative paths of the files a writer makes (layout.DATA_PATH, VIDEO_PATH, EPISODES_PATH)."""


def _is_writer_file(rel: str) -> bool:
    return bool(_OWN_FILE.fullmatch(rel)) or rel.rsplit("/", 1)[-1].startswith(layout.TMP_PREFIX)


class DatasetWriter:
    """Open-or-create a dataset at `root` and append episodes to it."""

    def __init__(
        self,
        root: str | Path,
        schema: Schema,
        calibration: StereoCalibration | None = None,
        robot_type: str = "dual_ur5e",
        codec: VideoCodec | None = None,
    ):
        self.root = Path(root)
        self.schema, self.calibration, self.robot_type = schema, calibration, robot_type
        self.codec = codec or VideoCodec()
        self.root.mkdir(parents=True, exist_ok=True)
        self._lock = open(self.root / layout.LOCK_NAME, "a+")  # noqa: SIM115 (held until close)
        try:
            fcntl.flock(self._lock.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError as e:
            self._lock.close()
            raise WriterLockedError(self.root, "another writer has this dataset open") from e
        try:
            self._open_existing()
        except BaseException:
            self.close()
            raise

    # --- opening and recovery ------------------------------------------------------------

    def _open_existing(self) -> None:
        self._rows: list[dict] = []  # committed episodes-table rows, in order
        self._tasks: list[str] = []
        self._ep_stats: dict[str, dict] = {}  # running aggregate per feature
        self._video_info: dict[str, dict] = {}
        self._checksums: dict[str, str] = {}  # relative path -> SHA-256 of committed files
        info_path = self.root / layout.INFO_PATH
        if not info_path.exists():
            self._claim_folder()
        if info_path.exists():
            info = layout.load_info(self.root)
            stored = layout.schema_from_info(info, info_path)
            if stored != self.schema:
                raise SchemaError(
                    info_path, f"dataset schema {stored} differs from the writer's {self.schema}"
                )
            stored_cal = layout.calibration_from_info(info, info_path)
            if stored_cal is not None:
                if self.calibration is not None and self.calibration != stored_cal:
                    raise SchemaError(info_path, "calibration differs from the dataset's")
                self.calibration = stored_cal
            self.robot_type = info.get("robot_type") or self.robot_type
            n = int(info["total_episodes"])
            self._rows = read_episode_rows(self.root, n)
            self._tasks = read_tasks(self.root)
            index = {t: i for i, t in enumerate(self._tasks)}
            used = max((index.get(t, -1) for r in self._rows for t in r["tasks"]), default=-1)
            self._tasks = self._tasks[: used + 1]
            self._video_info = {k: f["info"] for k, f in info["features"].items() if "info" in f}
            recorded = checksums.read_recorded(info, info_path)
            if recorded is not None and recorded.total_episodes == n:
                used = {checksums.relative(self.root, p) for p in self._used_files()}
                self._checksums = {k: v for k, v in recorded.files.items() if k in used}
            # else none, or stale (another tool changed the dataset): only new files get one
        self._ep_stats = {}
        for row in self._rows:
            self._merge_stats(row_stats(row, self.schema))
        # Depth statistics over the whole map, unless a resumed dataset holds them per pixel
        # (older daa datasets) or per column (LeRobot's form for an (H, W) feature): one
        # dataset keeps one form so they still merge.
        self._stats_form = {k: _depth_stats_form(f, self._ep_stats.get(k))
                            for k, f in self.schema.features.items() if f.kind == "depth"}
        self._columns = list(dict.fromkeys(k for r in self._rows for k in r))  # LeRobot's lack ours
        self._file_no = self._next_file()
        self._meta_cache: dict[int, pa.Table] = {}
        self._committed = len(self._rows)  # rows the meta files hold
        self._commit_every = 1
        if info_path.exists() and self._needs_repair():
            self._commit_meta(rewrite_all=True)  # before removing anything: drops uncommitted rows
        self._remove_orphans()

    def _claim_folder(self) -> None:
        """A folder without a dataset is ours only if a writer found it new or empty."""
        marker = self.root / layout.CREATED_NAME
        if marker.exists():
            return
        others = sorted(p.name for p in self.root.iterdir() if p.name != layout.LOCK_NAME)
        if others:
            raise DatasetError(self.root, f"is not empty ({', '.join(others[:3])}"
                               f"{', ...' if len(others) > 3 else ''}) and holds no dataset "
                               "(no meta/info.json); write into a new or empty folder or an existing dataset")
        with open(marker, "w") as f:
            f.write("created empty by daa's DatasetWriter\n")
            f.flush()
            os.fsync(f.fileno())

    def _needs_repair(self) -> bool:
        """Whether meta holds what a dead writer left (rows past total_episodes, unused tasks,
        stats that may count them) or episode rows grouped other than 1000 per file (LeRobot's
        size-based grouping): then meta is rewritten. Otherwise it is left byte for byte."""
        files = sorted((self.root / layout.EPISODES_DIR).glob("*/*.parquet"))
        rows = sum(pq.read_metadata(p).num_rows for p in files)
        grouped = all(
            layout.chunk_file(i // layout.CHUNKS_SIZE)
            == (r["meta/episodes/chunk_index"], r["meta/episodes/file_index"])
            for i, r in enumerate(self._rows)
        )
        return (
            rows != len(self._rows) or len(read_tasks(self.root)) != len(self._tasks) or not grouped
        )

    def _used_files(self) -> set[Path]:
        """Every file a committed episode points to (LeRobot may share one file among many)."""
        used = set()
        for row in self._rows:
            used.add(
                self.root
                / layout.DATA_PATH.format(
                    chunk_index=row["data/chunk_index"], file_index=row["data/file_index"]
                )
            )
            used.add(
                self.root
                / layout.EPISODES_PATH.format(
                    chunk_index=row["meta/episodes/chunk_index"],
                    file_index=row["meta/episodes/file_index"],
                )
            )
            for key in self.schema.camera_keys:
                if f"videos/{key}/chunk_index" in row:
                    used.add(
                        self.root
                        / layout.VIDEO_PATH.format(
                            video_key=key,
                            chunk_index=row[f"videos/{key}/chunk_index"],
                            file_index=row[f"videos/{key}/file_index"],
                        )
                    )
        return used

    def _next_file(self) -> int:
        """File number of a new episode's files: after every file in use (= the episode index
        for datasets daa wrote, one file per episode)."""
        numbers = [
            r["data/chunk_index"] * layout.CHUNKS_SIZE + r["data/file_index"] for r in self._rows
        ]
        for key in self.schema.camera_keys:
            numbers += [
                r[f"videos/{key}/chunk_index"] * layout.CHUNKS_SIZE + r[f"videos/{key}/file_index"]
                for r in self._rows
                if f"videos/{key}/chunk_index" in r
            ]
        return max(numbers, default=-1) + 1

    def _remove_orphans(self) -> None:
        """Delete files of uncommitted episodes and temp files a dead writer left (only
        files with a writer's names: anything else in the folder stays)."""
        keep = self._used_files()
        for sub in ("data", "videos", layout.EPISODES_DIR):
            folder = self.root / sub
            if not folder.exists():
                continue
            for path in sorted(folder.rglob("*")):
                rel = path.relative_to(self.root).as_posix()
                if path.is_file() and path not in keep and _is_writer_file(rel):
                    path.unlink()
        for path in (
            (self.root / "meta").glob(f"{layout.TMP_PREFIX}*")
            if (self.root / "meta").exists()
            else []
        ):
            path.unlink()

    # --- public API ----------------------------------------------------------------------

    @property
    def num_episodes(self) -> int:
        return len(self._rows)

    @property
    def num_frames(self) -> int:
        return int(self._rows[-1]["dataset_to_index"]) if self._rows else 0

    def episode_metas(self) -> list[EpisodeMeta]:
        return [meta_from_row(r) for r in self._rows]

    def write_episode(self, frames: dict[str, np.ndarray], task: str, meta: EpisodeMeta) -> int:
        """Append one episode; it becomes visible to readers only when this returns (in a
        `batched` block: at its next commit)."""
        if self._lock.closed:
            raise WriterLockedError(self.root, "writer is closed")
        if not isinstance(task, str) or not task.strip():
            raise SchemaError(None, f"task must be a non-empty string, got {task!r}")
        if not isinstance(meta, EpisodeMeta):
            raise SchemaError(None, f"meta must be an EpisodeMeta, got {type(meta).__name__}")
        frames = validate_frames(self.schema, frames, where=f"episode {self.num_episodes}")
        return self._append(lambda ep: self._write(ep, frames, task, meta))

    def copy_episode(self, source: DaaDataset, episode: int) -> int:
        """Append episode `episode` of `source`, another dataset daa wrote with this schema,
        as `write_episode` would have written its frames: its videos copied byte for byte
        (never encoded twice), its data table with the episode, frame and task indices
        renumbered, its statistics from its row (those of the renumbered columns anew)."""
        if self._lock.closed:
            raise WriterLockedError(self.root, "writer is closed")
        where = source.root / layout.INFO_PATH
        if source.schema != self.schema:
            raise SchemaError(where, f"dataset schema {source.schema} differs from the writer's {self.schema}")
        for key in self.schema.video_keys:
            info = source.info["features"][key].get("info")
            if key in self._video_info and info is not None and info != self._video_info[key]:
                raise SchemaError(where, f"{key}: video {info} differs from the writer's {self._video_info[key]}")
        return self._append(lambda ep: self._copy(ep, source, episode))

    def _append(self, write) -> int:
        """Run `write(ep)` for the next episode index; on any failure leave the writer as
        before (the files it left are orphans that the next writer removes)."""
        ep = self.num_episodes
        saved = (
            list(self._tasks),
            dict(self._ep_stats),
            dict(self._video_info),
            list(self._columns),
            dict(self._checksums),
        )
        try:
            write(ep)
        except BaseException:
            self._tasks, self._ep_stats, self._video_info, self._columns, self._checksums = saved
            del self._rows[ep:]
            raise
        self._file_no += 1
        return ep

    def _task_index(self, task: str) -> int:
        if task not in self._tasks:
            self._tasks.append(task)
        return self._tasks.index(task)

    def _index_columns(self, ep: int, start: int, length: int, task_index: int) -> dict[str, np.ndarray]:
        """The bookkeeping columns of an episode's data table, by key."""
        frame_index = np.arange(length, dtype=np.int64)
        return {
            TIMESTAMP: (frame_index / self.schema.fps).astype(np.float32),
            FRAME_INDEX: frame_index,
            EPISODE_INDEX: np.full(length, ep, np.int64),
            INDEX: start + frame_index,
            TASK_INDEX: np.full(length, task_index, np.int64),
        }

    def _write_data(self, columns: dict, ep: int, start: int, length: int, task_index: int) -> None:
        """The episode's data file: its features' `columns`, then the bookkeeping ones."""
        index = self._index_columns(ep, start, length, task_index)
        columns = {**columns, **{k: pa.array(v) for k, v in index.items()}}
        table = pa.table(columns).replace_schema_metadata(tables.hf_metadata(self.schema))
        layout.write_parquet_atomic(layout.data_path(self.root, self._file_no), table, compression="zstd")
        self._record(layout.data_path(self.root, self._file_no))

    def _write(self, ep: int, frames: dict[str, np.ndarray], task: str, meta: EpisodeMeta) -> None:
        length = len(frames[DUAL_ACTION])
        start = self.num_frames
        task_index = self._task_index(task)
        feats = self.schema.features
        file_no = self._file_no

        # 1. data parquet and videos, under temp names, then renamed in.
        columns = {k: tables.to_arrow(f, frames[k]) for k, f in feats.items() if f.kind != "video"}
        self._write_data(columns, ep, start, length, task_index)
        for key, feat in feats.items():
            if feat.kind != "video":
                continue
            path = layout.video_path(self.root, key, file_no)
            path.parent.mkdir(parents=True, exist_ok=True)
            tmp = layout.tmp_path(path)
            encode_video(tmp, frames[key], self.schema.fps, self.codec)
            layout.commit_file(tmp, path)
            self._record(path)
            h, w = feat.shape[:2]
            self._video_info[key] = self.codec.info(h, w, self.schema.fps)

        # 2. the episode's row and statistics; 3. the meta files.
        ep_stats = {
            k: stats.feature_stats(frames[k], is_image=feats[k].kind in ("video", "image"),
                                   form=self._stats_form.get(k, "each"))
            for k in feats
        }
        self._add_row(ep, task_index, task, length, start, meta, ep_stats)

    def _copy(self, ep: int, source: DaaDataset, episode: int) -> None:
        row = source.episode_row(episode)
        length, start = int(row["length"]), self.num_frames
        task_index = self._task_index(source.episode_task(episode))
        data = confined_file(source.root, source.data_file(episode))
        offsets = [source.video_offset(episode, k) for k in self.schema.video_keys]
        stored = {k: f for k, f in self.schema.features.items() if f.kind != "video"}
        table = layout.read_parquet(data, columns=list(stored))
        if table.num_rows != length or any(offsets):
            raise DatasetError(data, f"holds more than episode {episode}: only datasets daa "
                                     "wrote (one file per episode) can be copied")
        columns = {k: table[k].cast(tables.arrow_type(f)) for k, f in stored.items()}
        self._write_data(columns, ep, start, length, task_index)
        for key in self.schema.video_keys:
            path = layout.video_path(self.root, key, self._file_no)
            path.parent.mkdir(parents=True, exist_ok=True)
            tmp = layout.tmp_path(path)
            shutil.copyfile(confined_file(source.root, source.video_file(episode, key)), tmp)
            layout.commit_file(tmp, path)
            self._record(path)
            self._video_info[key] = source.info["features"][key].get("info") or self._video_info.get(key)
        ep_stats = source.episode_stats(episode)
        for key in self._stats_form:
            form = _depth_stats_form(self.schema.features[key], ep_stats.get(key))
            if form != self._stats_form[key]:
                raise SchemaError(source.root / layout.EPISODES_DIR,
                                  f"episode {episode}: depth statistics {form} where this dataset's "
                                  f"are {self._stats_form[key]} (per value, per column or whole map)")
        ep_stats = {k: ep_stats[k] for k in self.schema.features}
        self._add_row(ep, task_index, source.episode_task(episode), length, start,
                      source.episode_meta(episode), ep_stats)

    def _add_row(self, ep: int, task_index: int, task: str, length: int, start: int,
                 meta: EpisodeMeta, ep_stats: dict[str, dict]) -> None:
        """The row of an episode whose files are in place (file number `_file_no`), with
        the statistics of its features (`ep_stats`) and of its bookkeeping; then commit."""
        c, f = layout.chunk_file(self._file_no)
        row = {
            EPISODE_INDEX: ep,
            "tasks": [task],
            "length": length,
            "data/chunk_index": c,
            "data/file_index": f,
            "dataset_from_index": start,
            "dataset_to_index": start + length,
        }
        for key in self.schema.video_keys:
            row[f"videos/{key}/chunk_index"] = c
            row[f"videos/{key}/file_index"] = f
            row[f"videos/{key}/from_timestamp"] = 0.0
            row[f"videos/{key}/to_timestamp"] = length / self.schema.fps
        row.update(meta_to_row(meta))
        row[TASK_INDEX] = task_index
        frame_index = np.arange(length)
        ep_stats = {
            **ep_stats,
            TIMESTAMP: stats.feature_stats(frame_index / self.schema.fps),
            FRAME_INDEX: stats.feature_stats(frame_index),
            EPISODE_INDEX: stats.feature_stats(np.full(length, ep)),
            INDEX: stats.feature_stats(start + frame_index),
            TASK_INDEX: stats.feature_stats(np.full(length, task_index)),
        }
        ep_stats = {k: _shaped_like(s, self._ep_stats.get(k)) for k, s in ep_stats.items()}
        for key, s in ep_stats.items():
            for name, value in s.items():
                if name == "valid" and value.ndim > 1:
                    continue
                row[f"stats/{key}/{name}"] = value.tolist()
        row["meta/episodes/chunk_index"], row["meta/episodes/file_index"] = 0, 0  # set on commit
        self._rows.append(row)
        self._columns += [k for k in row if k not in set(self._columns)]
        self._merge_stats(ep_stats)
        if len(self._rows) - self._committed >= self._commit_every:
            self._commit_meta()

    @contextmanager
    def batched(self, episodes: int) -> Iterator[DatasetWriter]:
        """Commit after every `episodes` appended episodes, and at the end, instead of after
        each one: a commit rewrites `info.json`, whose checksums grow with the dataset, so
        committing each of many appended episodes (a merge) costs time quadratic in their
        number. A crash loses the episodes since the last commit (their files are orphans
        that the next writer removes); the committed ones stay whole."""
        previous, self._commit_every = self._commit_every, max(1, episodes)
        try:
            yield self
        finally:
            self._commit_every = previous
            if len(self._rows) > self._committed and not self._lock.closed:
                self._commit_meta()

    def close(self) -> None:
        """Release the lock. Metadata is already final after every episode."""
        if not self._lock.closed:
            fcntl.flock(self._lock.fileno(), fcntl.LOCK_UN)
            self._lock.close()

    def __enter__(self) -> DatasetWriter:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # --- internals -----------------------------------------------------------------------

    def _meta_file_table(self, m: int, rows: list[dict]) -> pa.Table:
        """The table of episodes-meta file m: the cached one plus the new row when only a row
        was appended (each episode then costs one row's conversion), else built anew."""
        cached = self._meta_cache.get(m)
        if cached is not None and cached.num_rows == len(rows) - 1:
            row = pa.Table.from_pylist([{k: rows[-1].get(k) for k in self._columns}])
            table = pa.concat_tables([cached, row], promote_options="default").combine_chunks()
        else:
            table = pa.Table.from_pylist([{k: r.get(k) for k in self._columns} for r in rows])
        self._meta_cache = {m: table}
        return table

    def _record(self, path: Path) -> None:
        """Keep the SHA-256 of a finished data or video file for the next commit."""
        self._checksums[checksums.relative(self.root, path)] = sha256_file(path)

    def _merge_stats(self, ep_stats: dict[str, dict]) -> None:
        for key, s in ep_stats.items():
            prev = self._ep_stats.get(key)
            self._ep_stats[key] = s if prev is None else stats.aggregate([prev, s])

    def _commit_meta(self, rewrite_all: bool = False) -> None:
        if self._tasks:
            layout.write_parquet_atomic(
                self.root / layout.TASKS_PATH, tables.tasks_table(self._tasks)
            )
        per_file = layout.CHUNKS_SIZE
        n_files = (len(self._rows) + per_file - 1) // per_file
        first_dirty = 0 if rewrite_all else min(self._committed // per_file, max(0, n_files - 1))
        files = range(first_dirty, n_files)
        for m in files:
            first = m * per_file
            rows = self._rows[first : first + per_file]
            mc, mf = layout.chunk_file(m)
            for r in rows:
                r["meta/episodes/chunk_index"], r["meta/episodes/file_index"] = mc, mf
            table = self._meta_file_table(m, rows)
            layout.write_parquet_atomic(layout.episodes_path(self.root, m), table)
        layout.write_json_atomic(self.root / layout.STATS_PATH, stats.to_json(self._ep_stats))
        info = layout.build_info(
            self.schema,
            len(self._rows),
            self.num_frames,
            len(self._tasks),
            self.robot_type,
            self.calibration,
            self._video_info,
        )
        info[layout.DAA_KEY]["codec"] = {
            "name": self.codec.name,
            "gop": self.codec.gop,
            "crf": self.codec.crf,
        }
        info[layout.DAA_KEY][checksums.KEY] = checksums.Recorded(
            len(self._rows), self._checksums
        ).to_info()
        layout.write_json_atomic(self.root / layout.INFO_PATH, info)
        self._committed = len(self._rows)


def remove_dataset(root: str | Path) -> None:
    """Delete a dataset folder (for tests and `--overwrite`), refusing while a writer holds it."""
    root = Path(root)
    if not root.exists():
        return
    with open(root / layout.LOCK_NAME, "a+") as lock:
        try:
            fcntl.flock(lock.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError as e:
            raise WriterLockedError(root, "another writer has this dataset open") from e
        shutil.rmtree(root)


def _depth_stats_form(feat, existing: dict[str, np.ndarray] | None) -> str:
    """`feature_stats`'s form for a depth map: the one the dataset's episodes hold, else whole."""
    size = np.size((existing or {}).get("mean", 0))
    if size <= 1:
        return "whole"
    return "columns" if size == feat.shape[-1] else "each"


def _shaped_like(new: dict[str, np.ndarray], existing: dict[str, np.ndarray] | None) -> dict[str, np.ndarray]:
    """An episode's stats in the shape the dataset's earlier episodes hold them: LeRobot
    keeps a depth camera's one value per channel as (1, 1, 1), daa as (1,)."""
    if not existing or "mean" not in existing or "mean" not in new:
        return new
    shape = np.shape(existing["mean"])
    if np.shape(new["mean"]) == shape or np.size(new["mean"]) != int(np.prod(shape)):
        return new
    return {k: v if k == "count" else np.reshape(v, shape) if np.size(v) == int(np.prod(shape)) else v
            for k, v in new.items()}
