"""The LeRobot v3.0 on-disk layout: paths, `meta/info.json`, and atomic file writes.

One episode is one data parquet file and one mp4 per camera (v3.0 allows many files per
chunk), so a new episode never rewrites a file another episode lives in. The commit point
of an episode is the atomic replacement of `meta/info.json`: readers trust only the first
`total_episodes` rows of `meta/episodes`, and every file an uncommitted episode left behind
is an orphan that the next writer removes (see docs/dataset-format.md, "Crash safety").
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

from daa.data.confine import check_template, confined_file
from daa.data.schema import BOOKKEEPING, Schema, StereoCalibration
from daa.errors import (
    CodebaseVersionError,
    ConfigError,
    CorruptFileError,
    MissingFileError,
    SchemaError,
)

CODEBASE_VERSION = "v3.0"
CHUNKS_SIZE = 1000
"""Files per chunk folder, as in LeRobot."""
INFO_PATH = "meta/info.json"
STATS_PATH = "meta/stats.json"
TASKS_PATH = "meta/tasks.parquet"
EPISODES_DIR = "meta/episodes"
DATA_PATH = "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
VIDEO_PATH = "videos/{video_key}/chunk-{chunk_index:03d}/file-{file_index:03d}.mp4"
EPISODES_PATH = EPISODES_DIR + "/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
LOCK_NAME = ".daa-writer.lock"
CREATED_NAME = ".daa-created"
"""Written by a writer that found its folder new or empty: until `meta/info.json` exists,
it is the proof that the files under data/, videos/ and meta/episodes/ are the writer's."""
DAA_KEY = "daa"
"""Key of our extra metadata in info.json (LeRobot ignores unknown keys)."""
TMP_PREFIX = ".tmp-"
COUNTS = ("total_episodes", "total_frames", "total_tasks", "chunks_size")
"""Counts in info.json: each must be a non-negative integer."""


def chunk_file(index: int) -> tuple[int, int]:
    """(chunk_index, file_index) of file number `index` (an episode, or a meta file)."""
    return index // CHUNKS_SIZE, index % CHUNKS_SIZE


def data_path(root: Path, ep: int) -> Path:
    c, f = chunk_file(ep)
    return root / DATA_PATH.format(chunk_index=c, file_index=f)


def video_path(root: Path, key: str, ep: int) -> Path:
    c, f = chunk_file(ep)
    return root / VIDEO_PATH.format(video_key=key, chunk_index=c, file_index=f)


def episodes_path(root: Path, meta_file: int) -> Path:
    c, f = chunk_file(meta_file)
    return root / EPISODES_PATH.format(chunk_index=c, file_index=f)


def tmp_path(path: Path) -> Path:
    """A sibling temp name that LeRobot's `*.parquet` / `*.mp4` globs never match."""
    return path.with_name(f"{TMP_PREFIX}{path.name}.{os.getpid()}")


def fsync_dir(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def commit_file(tmp: Path, final: Path) -> None:
    """fsync `tmp`, then rename it onto `final` (atomic on POSIX) and fsync the folder."""
    with open(tmp, "rb+") as f:
        os.fsync(f.fileno())
    os.replace(tmp, final)
    fsync_dir(final.parent)


def write_bytes_atomic(path: Path, data: bytes) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = tmp_path(path)
    tmp.write_bytes(data)
    commit_file(tmp, path)


def write_json_atomic(path: Path, obj) -> None:
    write_bytes_atomic(path, (json.dumps(obj, indent=2, allow_nan=False) + "\n").encode())


def write_parquet_atomic(path: Path, table: pa.Table, **kwargs) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = tmp_path(path)
    pq.write_table(table, tmp, **kwargs)
    commit_file(tmp, path)


def read_json(path: Path) -> dict:
    if not path.exists():
        raise MissingFileError(path, "file not found")
    try:
        return json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise CorruptFileError(path, f"invalid JSON ({e})") from e


def read_parquet(path: Path, columns: list[str] | None = None) -> pa.Table:
    """Read a parquet file, turning every failure into a typed error naming the file."""
    if not path.exists():
        raise MissingFileError(path, "file not found")
    try:
        return pq.read_table(path, columns=columns)
    except (pa.ArrowInvalid, pa.ArrowException, OSError) as e:
        raise CorruptFileError(path, f"cannot read parquet ({e})") from e
    except KeyError as e:  # a column that is not there
        raise SchemaError(path, f"missing column {e}") from e


# --- info.json ---------------------------------------------------------------------------


def build_info(
    schema: Schema,
    total_episodes: int,
    total_frames: int,
    total_tasks: int,
    robot_type: str,
    calibration: StereoCalibration | None,
    video_info: dict[str, dict],
) -> dict:
    """`meta/info.json` as LeRobot 0.6 writes it, plus our settings under the `daa` key."""
    features = {}
    for key, feat in schema.features.items():
        entry = feat.lerobot_info()
        if feat.kind == "video" and key in video_info:
            entry["info"] = video_info[key]
        features[key] = entry
    for key, (dtype, shape) in BOOKKEEPING.items():
        features[key] = {"dtype": dtype, "shape": list(shape), "names": None}
    return {
        "codebase_version": CODEBASE_VERSION,
        "robot_type": robot_type,
        "total_episodes": total_episodes,
        "total_frames": total_frames,
        "total_tasks": total_tasks,
        "chunks_size": CHUNKS_SIZE,
        "data_files_size_in_mb": 100,
        "video_files_size_in_mb": 200,
        "fps": schema.fps,
        "splits": {"train": f"0:{total_episodes}"} if total_episodes else {},
        "data_path": DATA_PATH,
        "video_path": VIDEO_PATH if schema.image_kind == "video" else None,
        "features": features,
        DAA_KEY: {
            "schema": schema.to_dict(),
            "calibration": None if calibration is None else calibration.to_dict(),
        },
    }


def load_info(root: Path) -> dict:
    """Read and check `meta/info.json`: its version, required keys and the type of every value
    the reader uses, so a malformed value is one SchemaError naming it, not a crash later.

    Counts are only checked to be non-negative integers here; the reader checks them against
    what the files hold (read_episode_rows) before sizing anything by them."""
    path = confined_file(root, root / INFO_PATH)
    info = read_json(path)
    if not isinstance(info, dict):
        raise CorruptFileError(path, f"must hold a JSON object, got {_json_kind(info)}")
    version = info.get("codebase_version")
    if version != CODEBASE_VERSION:
        raise CodebaseVersionError(
            path, f"codebase_version {version!r}, this reader supports {CODEBASE_VERSION}"
        )
    for key in ("fps", "features", "total_episodes", "total_frames", "data_path"):
        if key not in info:
            raise SchemaError(path, f"lacks key {key!r}")
    for key in COUNTS:
        if key in info and not is_count(info[key]):
            raise SchemaError(path, f"{key} {info[key]!r} is not a non-negative integer")
    fps = info["fps"]
    if isinstance(fps, bool) or not isinstance(fps, int | float) or fps <= 0 or fps % 1:
        raise SchemaError(path, f"fps {fps!r} is not a positive integer")
    _check_objects(info, path)
    check_template(info["data_path"], "data_path", path)
    if info.get("video_path") is not None:
        check_template(info["video_path"], "video_path", path)
    return info


def is_count(value) -> bool:
    """Whether a metadata value is a non-negative integer (JSON's true is not a count)."""
    return isinstance(value, int) and not isinstance(value, bool) and value >= 0


def _check_objects(info: dict, path: Path) -> None:
    """`features` must map keys to objects, and the `daa` block be an object or null."""
    feats = info["features"]
    if not isinstance(feats, dict):
        raise SchemaError(path, f"features must be an object, got {_json_kind(feats)}")
    for key, feat in feats.items():
        if not isinstance(feat, dict):
            raise SchemaError(path, f"feature {key!r} must be an object, got {feat!r}")
    daa = info.get(DAA_KEY)
    if daa is not None and not isinstance(daa, dict):
        raise SchemaError(path, f"{DAA_KEY} must be an object, got {daa!r}")


def _json_kind(value) -> str:
    """A JSON value's type in JSON's words, for messages."""
    kinds = {dict: "an object", list: "a list", str: "a string", bool: "a boolean"}
    return "null" if value is None else kinds.get(type(value), "a number")


def schema_from_info(info: dict, path: Path) -> Schema:
    """Our Schema from info.json: the `daa` block if present, else inferred from LeRobot features."""
    from daa.data.schema import IMAGE_LEFT

    daa = info.get(DAA_KEY) or {}
    feats = info.get("features") or {}
    depth, storage = _depth_form(feats)
    if "schema" in daa:
        try:  # the features decide the depth form: a resumed older dataset keeps its own
            return Schema(**{**daa["schema"], "depth": depth, "depth_storage": storage})
        except (TypeError, ConfigError) as e:
            raise SchemaError(path, f"bad daa.schema ({e})") from e
    if IMAGE_LEFT not in feats:
        raise SchemaError(path, f"no feature {IMAGE_LEFT!r}")
    cam = feats[IMAGE_LEFT]
    try:
        h, w = cam["shape"][:2]
        return Schema(
            image_height=int(h),
            image_width=int(w),
            depth=depth,
            depth_storage=storage,
            image_kind="video" if cam["dtype"] == "video" else "image",
            fps=int(info["fps"]),
        )
    except (KeyError, TypeError, ValueError, ConfigError) as e:
        raise SchemaError(path, f"feature {IMAGE_LEFT!r}: bad shape or dtype ({e})") from e


def _depth_form(feats: dict) -> tuple[bool, str]:
    """Whether the features hold depth, and in which `Schema.depth_storage` form."""
    from daa.data.schema import DEPTH_LEFT, LEGACY_DEPTH_LEFT

    if DEPTH_LEFT in feats:
        return True, "array"
    legacy = feats.get(LEGACY_DEPTH_LEFT)
    if not isinstance(legacy, dict):
        return False, "array"
    return True, "image" if legacy.get("dtype") == "image" else "legacy-array"


def calibration_from_info(info: dict, path: Path) -> StereoCalibration | None:
    """The stereo calibration kept under `daa.calibration`, or None; malformed: SchemaError."""
    cal = (info.get(DAA_KEY) or {}).get("calibration")
    if cal is None:
        return None
    try:
        return StereoCalibration.from_dict(cal)
    except KeyError as e:
        raise SchemaError(path, f"{DAA_KEY}.calibration lacks {e}") from e
    except (TypeError, ValueError, AttributeError) as e:
        raise SchemaError(path, f"{DAA_KEY}.calibration is malformed ({e})") from e


def video_gop(info: dict, key: str, path: Path) -> int:
    """Keyframe interval of a camera's video from its feature's `info` (10 if not recorded)."""
    block = info["features"][key].get("info") or {}
    if not isinstance(block, dict):
        raise SchemaError(path, f"feature {key!r}: info must be an object, got {block!r}")
    gop = block.get("video.g")
    if gop is None:
        return 10
    if not is_count(gop) or gop < 1:
        raise SchemaError(path, f"feature {key!r}: video.g {gop!r} is not a positive integer")
    return gop


def check_features(schema: Schema, info: dict, path: Path) -> None:
    """Every schema feature must be in info.json with the same dtype and shape."""
    feats = info["features"]
    for key, feat in schema.features.items():
        if key not in feats:
            raise SchemaError(path, f"missing feature {key!r}")
        want = feat.lerobot_info()
        got = feats[key]
        if got.get("dtype") != want["dtype"] or got.get("shape") != want["shape"]:
            raise SchemaError(
                path,
                f"feature {key!r}: {got.get('dtype')} {got.get('shape')}, expected {want['dtype']} {want['shape']}",
            )
