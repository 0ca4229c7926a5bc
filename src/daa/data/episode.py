"""One episode's representation beside its frames: validation of the stacked frames a
writer takes, and the `meta/episodes` row fields (EpisodeMeta columns, `stats/...` columns)."""

from __future__ import annotations

import json

import numpy as np

from daa.data.schema import BOOKKEEPING, DEPTH_LEFT, DUAL_ACTION, EpisodeMeta, Schema
from daa.data.stats import image_weight
from daa.errors import SchemaError

META_COLUMNS = (
    "task_group",
    "object_set",
    "lighting",
    "background",
    "clutter",
    "table_height",
    "success",
    "source",
    "seed",
    "extra",
)
"""EpisodeMeta fields stored as columns of `meta/episodes` (`extra` as a JSON string)."""


def meta_to_row(meta: EpisodeMeta) -> dict:
    d = meta.to_dict()
    d["extra"] = json.dumps(d["extra"], sort_keys=True)
    return d


def meta_from_row(row: dict) -> EpisodeMeta:
    kw = {k: row[k] for k in META_COLUMNS if k in row and row[k] is not None}
    if "extra" in kw:
        kw["extra"] = json.loads(kw["extra"])
    return EpisodeMeta(**kw)


def task_and_seed(meta: EpisodeMeta) -> tuple[str, int] | None:
    """What names a simulated episode: its task (`extra["task"]`, else its task group) and
    seed, from which the simulator makes it again; None for an episode without a seed."""
    if meta.seed is None:
        return None
    return str((meta.extra or {}).get("task", meta.task_group)), int(meta.seed)


def validate_frames(
    schema: Schema, frames: dict[str, np.ndarray], where: str = ""
) -> dict[str, np.ndarray]:
    """Check stacked frames (T, ...) against the schema; return them in the stored dtypes.
    Depth may come under `DEPTH_LEFT` (the simulator's and robot's key) for a dataset that
    keeps it elsewhere (`Schema.depth_key`)."""
    feats = schema.features
    if schema.depth and DEPTH_LEFT in frames and schema.depth_key not in frames:
        frames = {k: v for k, v in frames.items() if k != DEPTH_LEFT} | {schema.depth_key: frames[DEPTH_LEFT]}
    missing = [k for k in feats if k not in frames]
    if missing:
        raise SchemaError(where or None, f"episode lacks {', '.join(missing)}")
    extra = [k for k in frames if k not in feats and k not in BOOKKEEPING]
    if extra:
        raise SchemaError(where or None, f"episode has unknown keys {', '.join(extra)}")
    out, length = {}, None
    for key, feat in feats.items():
        arr = np.asarray(frames[key])
        if key == DUAL_ACTION and arr.ndim == 1:
            arr = arr[:, None]
        if arr.ndim != len(feat.shape) + 1 or arr.shape[1:] != feat.shape:
            raise SchemaError(
                where or None,
                f"{key}: shape {arr.shape}, expected (T, {', '.join(map(str, feat.shape))})",
            )
        want = np.dtype(feat.dtype)
        if arr.dtype != want:
            if not np.can_cast(arr.dtype, want, casting="same_kind") and not (
                arr.dtype.kind in "iub" and want.kind in "iu"
            ):
                raise SchemaError(where or None, f"{key}: dtype {arr.dtype}, expected {want}")
            arr = arr.astype(want)
        if length is None:
            length = len(arr)
        elif len(arr) != length:
            raise SchemaError(
                where or None, f"{key}: {len(arr)} frames, other features have {length}"
            )
        out[key] = arr
    if not length:
        raise SchemaError(where or None, "an episode needs at least one frame")
    bad = np.setdiff1d(np.unique(out[DUAL_ACTION]), [0, 1])
    if len(bad):
        raise SchemaError(where or None, f"{DUAL_ACTION} must be 0 or 1, got {bad[0]}")
    for key in schema.numeric_keys:
        if key != "gaze" and out[key].dtype.kind == "f" and not np.isfinite(out[key]).all():
            raise SchemaError(where or None, f"{key}: non-finite values (only gaze may be NaN)")
    return out


def row_stats(row: dict, schema: Schema | None = None) -> dict[str, dict[str, np.ndarray]]:
    """The per-episode statistics stored in an episodes-table row's `stats/...` columns.

    With the dataset's `schema`, its cameras' statistics get the weight the writer gave them
    (`stats.image_weight`: the pixels they counted, which the row does not keep), so that
    statistics merged from rows equal those merged as the episodes were written."""
    out: dict[str, dict[str, np.ndarray]] = {}
    for col, value in row.items():
        if col.startswith("stats/") and value is not None:
            key, name = col[len("stats/") :].rsplit("/", 1)
            out.setdefault(key, {})[name] = np.asarray(
                value, dtype=np.float64 if name != "count" else np.int64
            )
    for s in out.values():
        if "valid" not in s and "mean" in s:
            s["valid"] = np.where(np.isfinite(s["mean"]), s["count"][0], 0)
    for key, feat in (schema.features if schema is not None else {}).items():
        s = out.get(key)
        if feat.kind in ("video", "image") and s is not None and "mean" in s and "length" in row:
            weight = image_weight(int(row["length"]), *feat.shape[:2])
            s["valid"] = np.where(np.isfinite(s["mean"]), weight, 0)
    return out
