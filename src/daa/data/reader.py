"""DaaDataset: random access to frames and episodes of a LeRobot v3.0 dataset.

Only committed episodes are visible: the first `total_episodes` rows of `meta/episodes`
(see daa.data.writer). Numeric columns of an episode's data file are read once and cached;
video frames are decoded only for the cameras asked for, seeking to the nearest keyframe.
Works on datasets written by LeRobot 0.6 too (concatenated files, `from_timestamp` offsets).
"""

from __future__ import annotations

import json
import os
from collections import OrderedDict
from collections.abc import Iterator, Sequence
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from daa.data import layout, stats, tables
from daa.data.confine import confined_file, fill_template
from daa.data.episode import meta_from_row, row_stats
from daa.data.meta import read_episode_rows, read_tasks
from daa.data.schema import (
    BOOKKEEPING,
    EPISODE_INDEX,
    FRAME_INDEX,
    TIMESTAMP,
    EpisodeMeta,
    Schema,
)
from daa.data.video import VideoFile
from daa.errors import (
    CorruptFileError,
    DatasetIndexError,
    MissingFileError,
    SchemaError,
    TimestampError,
)

TOLERANCE_S = 1e-4
"""Allowed drift of a stored timestamp from frame_index / fps (LeRobot's tolerance)."""
ALL = None


class DaaDataset:
    """A read-only view of a dataset folder. Raises typed DatasetError subclasses."""

    def __init__(self, root: str | Path, cache_episodes: int = 8):
        self.root = Path(root)
        if not self.root.is_dir():
            raise MissingFileError(self.root, "dataset folder not found")
        self.info = layout.load_info(self.root)
        info_path = self.root / layout.INFO_PATH
        self.schema: Schema = layout.schema_from_info(self.info, info_path)
        layout.check_features(self.schema, self.info, info_path)
        self.calibration = layout.calibration_from_info(self.info, info_path)
        video_keys = [k for k, f in self.schema.features.items() if f.kind == "video"]
        if video_keys and self.info.get("video_path") is None:
            raise SchemaError(info_path, "video_path None, but the cameras are stored as video")
        self._gop = {k: layout.video_gop(self.info, k, info_path) for k in video_keys}
        self.fps: int = int(self.info["fps"])
        self.robot_type: str | None = self.info.get("robot_type")
        self.num_episodes: int = int(self.info["total_episodes"])
        self._rows = read_episode_rows(self.root, self.num_episodes, with_stats=False)
        self.tasks: list[str] = read_tasks(self.root)
        self._from = np.array([r["dataset_from_index"] for r in self._rows], dtype=np.int64)
        self._to = np.array([r["dataset_to_index"] for r in self._rows], dtype=np.int64)
        self.num_frames: int = int(self._to[-1]) if self.num_episodes else 0
        if self.num_frames != int(self.info["total_frames"]):
            raise CorruptFileError(
                info_path,
                f"total_frames {self.info['total_frames']} but episodes sum to {self.num_frames}",
            )
        self._cache: OrderedDict[int, dict[str, np.ndarray]] = OrderedDict()
        self._cache_size = cache_episodes
        self._videos: OrderedDict[tuple[int, str], VideoFile] = OrderedDict()
        self._lossless: dict[int, dict[str, pa.ChunkedArray]] = {}
        self._pid = os.getpid()
        self._stats = None
        self._stat_rows: list[dict] | None = None

    def __getstate__(self) -> dict:
        """Pickle without open decoders or caches (DataLoader workers with spawn)."""
        state = self.__dict__.copy()
        state["_videos"], state["_cache"], state["_lossless"] = OrderedDict(), OrderedDict(), {}
        state["_stat_rows"] = None
        return state

    # --- metadata ------------------------------------------------------------------------

    def __len__(self) -> int:
        return self.num_frames

    @property
    def camera_keys(self) -> tuple[str, ...]:
        """The RGB cameras."""
        return self.schema.camera_keys

    @property
    def image_keys(self) -> tuple[str, ...]:
        """Everything `cameras=` selects: the RGB cameras, and depth when stored."""
        return tuple(k for k, f in self.schema.features.items() if f.kind != "numeric")

    @property
    def episodes(self) -> list[dict]:
        """One dict per episode: index, task, length, frame range, EpisodeMeta fields."""
        out = []
        for r in self._rows:
            meta = self.episode_meta(r[EPISODE_INDEX])
            out.append(
                {
                    "episode_index": r[EPISODE_INDEX],
                    "task": r["tasks"][0],
                    "length": r["length"],
                    "dataset_from_index": r["dataset_from_index"],
                    "dataset_to_index": r["dataset_to_index"],
                    **meta.to_dict(),
                }
            )
        return out

    def episodes_table(self) -> pa.Table:
        """`episodes` as a pyarrow Table (one row per episode)."""
        return pa.Table.from_pylist([{**r, "extra": json.dumps(r["extra"])} for r in self.episodes])

    def tasks_table(self) -> pa.Table:
        """task_index and task of every instruction."""
        return pa.table(
            {"task_index": pa.array(range(len(self.tasks)), pa.int64()), "task": self.tasks}
        )

    def episode_row(self, ep: int) -> dict:
        """The raw `meta/episodes` row of an episode (file pointers, metadata; no `stats/`)."""
        return self._rows[self._check_ep(ep)]

    def episode_meta(self, ep: int) -> EpisodeMeta:
        row = self._rows[self._check_ep(ep)]
        if "task_group" not in row:  # a dataset LeRobot wrote: no daa metadata
            return EpisodeMeta(task_group="unknown", extra={"origin": "no daa metadata"})
        return meta_from_row(row)

    def episode_task(self, ep: int) -> str:
        return self._rows[self._check_ep(ep)]["tasks"][0]

    def episode_length(self, ep: int) -> int:
        return int(self._rows[self._check_ep(ep)]["length"])

    def episode_stats(self, ep: int) -> dict[str, dict[str, np.ndarray]]:
        """An episode's statistics from its `stats/...` columns, per feature (the episodes
        table is read with them once, on the first call), weighted as the writer merges them."""
        self._check_ep(ep)
        if self._stat_rows is None:
            self._stat_rows = read_episode_rows(self.root, self.num_episodes, with_stats=True)
        return row_stats(self._stat_rows[ep], self.schema)

    @property
    def stats(self) -> dict[str, dict[str, np.ndarray]]:
        if self._stats is None:
            path = self.root / layout.STATS_PATH
            if path.exists():
                self._stats = stats.from_json(layout.read_json(confined_file(self.root, path)))
            else:
                self._stats = {}
        return self._stats

    # --- files ---------------------------------------------------------------------------

    def file_pointer(self, ep: int, prefix: str) -> dict[str, int]:
        """chunk_index and file_index of the file `prefix` names in an episode's row ("data",
        "videos/KEY", "meta/episodes"), checked: they become part of a path."""
        row = self._rows[self._check_ep(ep)]
        out = {}
        for field in ("chunk_index", "file_index"):
            value = row.get(f"{prefix}/{field}")
            if not layout.is_count(value):
                raise CorruptFileError(
                    self.root / layout.EPISODES_DIR,
                    f"episode {ep}: {prefix}/{field} {value!r} is not a non-negative integer",
                )
            out[field] = value
        return out

    def data_file(self, ep: int) -> Path:
        """Where info.json's `data_path` puts an episode's data file (not checked to exist)."""
        return fill_template(
            self.root, self.info["data_path"], self.root / layout.INFO_PATH,
            **self.file_pointer(ep, "data"),
        )

    def video_file(self, ep: int, key: str) -> Path:
        """Where info.json's `video_path` puts an episode's video of camera `key`."""
        return fill_template(
            self.root, self.info["video_path"], self.root / layout.INFO_PATH,
            video_key=key, **self.file_pointer(ep, f"videos/{key}"),
        )

    def video_offset(self, ep: int, key: str) -> int:
        """Index of an episode's first frame in its video file (LeRobot concatenates episodes
        into one file and records where each starts as `from_timestamp`, in seconds)."""
        value = self._rows[self._check_ep(ep)].get(f"videos/{key}/from_timestamp", 0.0)
        if isinstance(value, bool) or not isinstance(value, int | float) or not 0 <= value < 1e9:
            raise CorruptFileError(
                self.root / layout.EPISODES_DIR,
                f"episode {ep}: videos/{key}/from_timestamp {value!r} is not a time in seconds",
            )
        return int(round(value * self.fps))

    def _data_path(self, ep: int) -> Path:
        """The episode's data file, to be opened: confined to the root and a regular file."""
        return confined_file(self.root, self.data_file(ep))

    # --- frames --------------------------------------------------------------------------

    def numeric(self, ep: int) -> dict[str, np.ndarray]:
        """The numeric features and bookkeeping columns of an episode as arrays (T, ...).

        No video decode and no lossless image or depth column read (see `episode`). Cached."""
        ep = self._check_ep(ep)
        if ep in self._cache:
            self._cache.move_to_end(ep)
            return self._cache[ep]
        path = self._data_path(ep)
        feats = {k: f for k, f in self.schema.features.items() if f.kind == "numeric"}
        want = list(dict.fromkeys([*feats, *BOOKKEEPING]))
        names = self._column_names(path)
        missing = [k for k in want if k not in names]
        if missing:
            raise SchemaError(path, f"missing column(s) {', '.join(missing)}")
        table = layout.read_parquet(path, columns=want)
        table = self._slice_episode(table, ep, path)
        out: dict[str, np.ndarray] = {}
        try:
            for key, feat in feats.items():
                out[key] = tables.from_arrow(feat, table[key])
            for key, (dtype, _) in BOOKKEEPING.items():
                out[key] = table[key].to_numpy().astype(dtype)
        except (pa.ArrowException, ValueError) as e:
            raise SchemaError(path, f"column does not match the schema ({e})") from e
        self._check_timestamps(out, ep, path)
        self._cache[ep] = out
        if len(self._cache) > self._cache_size:
            old, _ = self._cache.popitem(last=False)
            self._lossless.pop(old, None)
        return out

    def _column_names(self, path: Path) -> list[str]:
        try:
            return pq.read_schema(path).names
        except (pa.ArrowException, OSError) as e:
            raise CorruptFileError(path, f"cannot read parquet ({e})") from e

    def _lossless_column(self, ep: int, key: str) -> pa.ChunkedArray:
        """An episode's PNG-image or depth column, read on first use, cached with `numeric`."""
        cached = self._lossless.setdefault(ep, {})
        if key not in cached:
            path = self._data_path(ep)
            if key not in self._column_names(path):
                raise SchemaError(path, f"missing column {key}")
            table = layout.read_parquet(path, columns=[key, EPISODE_INDEX])
            cached[key] = self._slice_episode(table, ep, path)[key]
        return cached[key]

    def _slice_episode(self, table: pa.Table, ep: int, path: Path) -> pa.Table:
        """The rows of episode `ep` in a (possibly concatenated) data file."""
        idx = table[EPISODE_INDEX].to_numpy()
        rows = np.flatnonzero(idx == ep)
        length = self.episode_length(ep)
        if len(rows) != length:
            raise CorruptFileError(path, f"episode {ep} has {len(rows)} rows, meta says {length}")
        if len(rows) == table.num_rows:
            return table
        return table.slice(int(rows[0]), length)

    def _check_timestamps(self, cols: dict[str, np.ndarray], ep: int, path: Path) -> None:
        expected = cols[FRAME_INDEX] / self.fps
        drift = np.abs(cols[TIMESTAMP].astype(np.float64) - expected)
        if len(drift) and drift.max() > TOLERANCE_S + 1e-6 * expected.max():
            i = int(drift.argmax())
            raise TimestampError(
                path,
                f"episode {ep} frame {i}: timestamp {cols[TIMESTAMP][i]:.6f} s drifts "
                f"{drift[i]:.6f} s from frame_index/fps ({expected[i]:.6f} s)",
            )
        if not np.array_equal(cols[FRAME_INDEX], np.arange(len(drift))):
            raise TimestampError(path, f"episode {ep}: frame_index is not 0..{len(drift) - 1}")

    def _video(self, ep: int, key: str) -> VideoFile:
        if self._pid != os.getpid():  # forked (DataLoader worker): never share decoders
            self._videos = OrderedDict()
            self._pid = os.getpid()
        cache_key = (ep, key)
        if cache_key in self._videos:
            self._videos.move_to_end(cache_key)
            return self._videos[cache_key]
        path = confined_file(self.root, self.video_file(ep, key))
        video = VideoFile(path, self.fps, gop=self._gop[key])
        self._videos[cache_key] = video
        if len(self._videos) > 2 * self._cache_size:
            self._videos.popitem(last=False)[1].close()
        return video

    def _camera(self, ep: int, key: str, frame_idx: np.ndarray) -> np.ndarray:
        feat = self.schema.features[key]
        if feat.kind in ("image", "depth"):
            column = self._lossless_column(ep, key)
            try:
                return tables.from_arrow(feat, column.take(pa.array(frame_idx)))
            except (pa.ArrowException, ValueError, OSError) as e:
                raise CorruptFileError(self._data_path(ep), f"{key}: cannot decode ({e})") from e
        frames = self._video(ep, key).read(frame_idx + self.video_offset(ep, key))
        if frames.shape[1:] != feat.shape:
            raise SchemaError(
                self._video(ep, key).path, f"frames {frames.shape[1:]}, expected {feat.shape}"
            )
        return frames

    def _cameras(self, cameras) -> tuple[str, ...]:
        if cameras is ALL:
            return self.image_keys
        if not cameras:
            return ()
        cameras = (cameras,) if isinstance(cameras, str) else tuple(cameras)
        bad = [c for c in cameras if c not in self.image_keys]
        if bad:
            raise SchemaError(
                self.root, f"unknown camera {bad[0]!r}; cameras: {', '.join(self.image_keys)}"
            )
        return cameras

    def locate(self, index: int) -> tuple[int, int]:
        """(episode, frame in episode) of a global frame index."""
        if not 0 <= index < self.num_frames:
            raise DatasetIndexError(
                self.root, f"frame index {index} outside 0..{self.num_frames - 1}"
            )
        ep = int(np.searchsorted(self._to, index, side="right"))
        return ep, int(index - self._from[ep])

    def frame(self, index: int, cameras: Sequence[str] | None = ALL) -> dict[str, np.ndarray]:
        """One frame by global index: every numeric feature, plus the cameras asked for."""
        ep, t = self.locate(int(index))
        cols = self.numeric(ep)
        out = {k: v[t] for k, v in cols.items()}
        for key in self._cameras(cameras):
            out[key] = self._camera(ep, key, np.array([t]))[0]
        return out

    def episode(
        self, ep: int, start: int = 0, stop: int | None = None, cameras: Sequence[str] | None = ALL
    ) -> dict[str, np.ndarray]:
        """Frames start..stop of an episode, stacked (T, ...) like write_episode's input."""
        cols = self.numeric(ep)
        length = self.episode_length(ep)
        stop = length if stop is None else stop
        if not (0 <= start < stop <= length):
            raise DatasetIndexError(
                self.root, f"episode {ep}: slice {start}:{stop} outside 0:{length}"
            )
        out = {k: v[start:stop] for k, v in cols.items()}
        idx = np.arange(start, stop)
        for key in self._cameras(cameras):
            out[key] = self._camera(ep, key, idx)
        return out

    def iter_episodes(self, cameras: Sequence[str] | None = ALL) -> Iterator[dict[str, np.ndarray]]:
        for ep in range(self.num_episodes):
            yield self.episode(ep, cameras=cameras)

    def close(self) -> None:
        for v in self._videos.values():
            v.close()
        self._videos.clear()
        self._cache.clear()
        self._lossless.clear()

    def __enter__(self) -> DaaDataset:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _check_ep(self, ep: int) -> int:
        if not 0 <= int(ep) < self.num_episodes:
            raise DatasetIndexError(self.root, f"episode {ep} outside 0..{self.num_episodes - 1}")
        return int(ep)
