"""Per-feature statistics in the shape of LeRobot 0.6's `stats.json`.

Each feature gets min, max, mean, std, count and the quantiles q01, q10, q50, q90, q99.
Vectors reduce over time (one value per entry); images reduce over time and pixels, per
channel, on sub-sampled frames scaled to [0, 1], with LeRobot's (3, 1, 1) shape. Values are
NaN-aware: a lost gaze sample is left out instead of poisoning the statistics. Datasets merge
episode statistics as LeRobot does: count-weighted means and quantiles, pooled variance.
"""

from __future__ import annotations

import numpy as np

QUANTILES = {"q01": 0.01, "q10": 0.10, "q50": 0.50, "q90": 0.90, "q99": 0.99}
MAX_IMAGE_SAMPLES = 16
"""Frames per episode that image statistics look at."""


def sample_indices(length: int, max_samples: int = MAX_IMAGE_SAMPLES) -> np.ndarray:
    """Evenly spread frame indices used for image statistics."""
    n = min(length, max_samples)
    return np.round(np.linspace(0, length - 1, n)).astype(int) if n else np.zeros(0, int)


def image_sampling(length: int, height: int, width: int) -> tuple[np.ndarray, int]:
    """The frames (indices) and the pixel stride that an episode's image statistics read."""
    return sample_indices(length), max(1, max(height, width) // 150)  # about LeRobot's 150 px


def image_weight(length: int, height: int, width: int) -> int:
    """Pixels per channel that an episode's image statistics count: their weight when
    episodes merge. An episodes-table row does not keep it (LeRobot's columns), so a
    dataset read back weighs its episodes as the writer that computed them did."""
    frames, step = image_sampling(length, height, width)
    return len(frames) * len(range(0, height, step)) * len(range(0, width, step))


def _reduce(x: np.ndarray, axis) -> dict[str, np.ndarray]:
    """NaN-aware stats of x over `axis`; an all-NaN entry gives NaN (dropped when merging)."""
    x = x.astype(np.float64)
    valid = np.isfinite(x)
    if valid.all():  # fast path: images, states, actions
        out = {
            "min": x.min(axis=axis),
            "max": x.max(axis=axis),
            "mean": x.mean(axis=axis),
            "std": x.std(axis=axis),
        }
        qs = np.quantile(x, list(QUANTILES.values()), axis=axis)
        out.update(zip(QUANTILES, qs, strict=True))
        out["valid"] = valid.sum(axis=axis)
        return out
    with np.errstate(all="ignore"):
        import warnings

        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            out = {
                "min": np.nanmin(x, axis=axis),
                "max": np.nanmax(x, axis=axis),
                "mean": np.nanmean(x, axis=axis),
                "std": np.nanstd(x, axis=axis),
            }
            qs = np.nanquantile(x, list(QUANTILES.values()), axis=axis)
    for name, q in zip(QUANTILES, qs, strict=True):
        out[name] = q
    out["valid"] = valid.sum(axis=axis)
    return out


def _uint8_quantiles(channel: np.ndarray) -> np.ndarray:
    """numpy's (linear) quantiles of uint8 values, exactly, from a 256-bin histogram."""
    cdf = np.cumsum(np.bincount(channel, minlength=256))
    pos = np.array(list(QUANTILES.values())) * (len(channel) - 1)
    lo, hi = np.floor(pos).astype(int), np.ceil(pos).astype(int)
    a, b = np.searchsorted(cdf, lo, side="right"), np.searchsorted(cdf, hi, side="right")
    return a + (pos - lo) * (b - a)


def _image_stats(frames: np.ndarray) -> dict[str, np.ndarray]:
    """Per-channel stats of uint8 frames (..., 3) scaled to [0, 1]; each value shape (3,)."""
    x = np.ascontiguousarray(frames.reshape(-1, 3).T)  # (3, N), channels contiguous
    f = x.astype(np.float64) / 255.0
    out = {"min": f.min(axis=1), "max": f.max(axis=1), "mean": f.mean(axis=1), "std": f.std(axis=1)}
    qs = np.stack([_uint8_quantiles(c) for c in x]) / 255.0  # (3, 5)
    out.update({name: qs[:, i] for i, name in enumerate(QUANTILES)})
    out["valid"] = np.full(3, x.shape[1])
    return out


def feature_stats(values: np.ndarray, is_image: bool = False, form: str = "each") -> dict[str, np.ndarray]:
    """Statistics of one feature over an episode: values (T, ...) as stored.

    Images (T, H, W, 3) uint8 are sub-sampled in time and space, scaled to [0, 1] and reduced
    per channel to shape (3, 1, 1); vectors (T, D) reduce to (D,); scalars (T,) to (1,).
    Other features reduce per entry (`form="each"`), or to (1,) over every value of every
    frame (`"whole"`: depth maps, whose per-pixel statistics would be ten numbers per pixel
    and episode, 23 MB of Python floats for one 180x320 episode held by the writer for every
    episode it has written), or over all but the last axis (`"columns"`: what LeRobot writes
    for an (H, W) feature, (W,)).
    """
    if form not in ("each", "whole", "columns"):
        raise ValueError(f"unknown statistics form {form!r}")
    t = len(values)
    if is_image:
        indices, step = image_sampling(t, *values.shape[1:3])
        frames = values[indices]
        out = {k: v.reshape(3, 1, 1) for k, v in _image_stats(frames[:, ::step, ::step]).items()}
    elif form == "whole":
        out = _reduce(values.reshape(-1, 1), axis=0)
    elif form == "columns":
        out = _reduce(values.reshape(-1, values.shape[-1]), axis=0)
    else:
        x = values.reshape(t, -1)
        out = _reduce(x, axis=0)
    out["count"] = np.array([t], dtype=np.int64)
    return out


def aggregate(stats_list: list[dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
    """Merge per-episode stats of one feature, weighting each entry by its valid count."""
    if not stats_list:
        return {}
    counts = np.stack(
        [np.broadcast_to(s.get("valid", s["count"]), s["mean"].shape) for s in stats_list]
    ).astype(np.float64)
    means = np.stack([s["mean"] for s in stats_list])
    ok = np.isfinite(means) & (counts > 0)
    w = np.where(ok, counts, 0.0)
    total = w.sum(axis=0)
    safe = np.where(total > 0, total, 1.0)

    def wavg(key: str) -> np.ndarray:
        v = np.where(ok, np.stack([s[key] for s in stats_list]), 0.0)
        return np.where(total > 0, (v * w).sum(axis=0) / safe, np.nan)

    mean = wavg("mean")
    var_terms = np.stack([s["std"] ** 2 for s in stats_list]) + (means - mean) ** 2
    var = np.where(total > 0, (np.where(ok, var_terms, 0.0) * w).sum(axis=0) / safe, np.nan)
    mins = np.where(ok, np.stack([s["min"] for s in stats_list]), np.inf).min(axis=0)
    maxs = np.where(ok, np.stack([s["max"] for s in stats_list]), -np.inf).max(axis=0)
    out = {
        "min": np.where(total > 0, mins, np.nan),
        "max": np.where(total > 0, maxs, np.nan),
        "mean": mean,
        "std": np.sqrt(var),
        "count": np.array([int(sum(int(s["count"][0]) for s in stats_list))], dtype=np.int64),
    }
    for q in QUANTILES:
        out[q] = wavg(q)
    out["valid"] = total.astype(np.int64)
    return out


def to_json(stats: dict[str, dict[str, np.ndarray]]) -> dict:
    """stats.json content: lists of floats, NaN (no valid sample at all) written as 0."""
    out = {}
    for key, s in stats.items():
        out[key] = {}
        for name, v in s.items():
            if name == "valid":
                continue
            arr = np.asarray(v)
            if arr.dtype.kind == "f":
                arr = np.nan_to_num(arr, nan=0.0, posinf=0.0, neginf=0.0)
            out[key][name] = arr.tolist()
    return out


def from_json(d: dict) -> dict[str, dict[str, np.ndarray]]:
    return {k: {n: np.asarray(v) for n, v in s.items()} for k, s in d.items()}


REQUIRED = ("min", "max", "mean", "std", "count")
"""Statistics every feature of an episode has (LeRobot reads them to merge datasets)."""


def stats_problems(raw: dict[str, object], shape: tuple[int, ...], length: int) -> list[str]:
    """What is wrong with one feature's stored episode statistics (raw column values).

    `shape`: the statistics' shape ((3, 1, 1) for images, (D,) for vectors); `length`: the
    episode's frames. Values must be numbers of that shape, finite (a mean may be NaN where
    no sample was valid, like a gaze lost all episode), min <= max, std >= 0, and the count
    a positive integer no larger than the episode."""
    out = [f"no {name}" for name in REQUIRED if raw.get(name) is None]
    parsed = {}
    for name, value in raw.items():
        if value is None:
            continue
        try:
            parsed[name] = np.asarray(value, dtype=np.float64)
        except (TypeError, ValueError):
            out.append(f"{name} is not numeric")
    mean = parsed.get("mean")
    seen = np.isfinite(mean) if mean is not None and mean.shape == tuple(shape) else True
    for name, v in parsed.items():
        if name == "count":
            if v.shape != (1,) or not (np.isfinite(v[0]) and v[0] == int(v[0]) and 1 <= v[0] <= length):
                out.append(f"count {raw[name]} is not one integer in 1..{length}")
        elif v.shape != tuple(shape):
            out.append(f"{name} has shape {v.shape}, expected {tuple(shape)}")
        elif name != "valid" and not np.isfinite(np.where(seen, v, 0.0)).all():
            out.append(f"{name} is not finite")
    lo, hi, std = parsed.get("min"), parsed.get("max"), parsed.get("std")
    if lo is not None and hi is not None and lo.shape == hi.shape == tuple(shape):
        with np.errstate(invalid="ignore"):
            if (lo > hi).any():
                out.append("min > max")
    if std is not None and std.shape == tuple(shape):
        with np.errstate(invalid="ignore"):
            if (std < 0).any():
                out.append("std < 0")
    return out
