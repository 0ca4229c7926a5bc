"""Mean/std normalisation of states and local-action deltas, saved with every checkpoint.

States (and the targets that are states: the global trajectory and the goal) share one
set of statistics; the local action a(t) - s(t) is orders of magnitude smaller and has
its own. A policy that predicts a chunk of local steps a(t+k) - s(t) (`policy.local_chunk`)
has statistics per step k too: the k-step delta spreads about k times as far. Gaze stays in [0, 1] and is not normalised. A floor on the std keeps constant
dimensions (a gripper that never moves) from blowing up at test time.

Stored as `normalizer.safetensors` (the four vectors) + `normalizer.json` (the settings);
nothing is pickled.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from safetensors.numpy import load_file, save_file

from daa.data.schema import STATE, STATE_DIM
from daa.errors import CheckpointError, DatasetError
from daa.outdir import as_created

MIN_STD = 1e-2
"""Default std floor, in the state's units (metres, 6D entries, gripper fraction)."""
DELTA_MIN_STD = 1e-4
"""Default std floor of the per-step deltas (0.1 mm at 10 Hz)."""

Array = np.ndarray | torch.Tensor


@dataclass(frozen=True)
class Normalizer:
    """z = (x - mean) / std for states and for deltas; the inverse for predictions."""

    state_mean: np.ndarray
    """(20,) mean of `observation.state`."""
    state_std: np.ndarray
    """(20,) std of `observation.state`, floored."""
    delta_mean: np.ndarray
    """(20,) mean of the local action a(t) - s(t) (the command's offset from the state)."""
    delta_std: np.ndarray
    """(20,) std of a(t) - s(t), floored."""
    chunk_mean: np.ndarray | None = None
    """(K, 20) mean of a(t+k) - s(t) for k < K (a chunked local action); None: one step."""
    chunk_std: np.ndarray | None = None
    """(K, 20) std of a(t+k) - s(t), floored."""

    def __post_init__(self):
        for name in ("state_mean", "state_std", "delta_mean", "delta_std"):
            v = np.asarray(getattr(self, name), dtype=np.float32)
            if v.shape != (STATE_DIM,) or not np.isfinite(v).all():
                raise CheckpointError(f"normaliser {name}: need {STATE_DIM} finite values, got {v}")
            object.__setattr__(self, name, v)
        if (self.chunk_mean is None) != (self.chunk_std is None):
            raise CheckpointError("normaliser chunk_mean and chunk_std come together")
        if self.chunk_mean is not None:
            for name in ("chunk_mean", "chunk_std"):
                v = np.asarray(getattr(self, name), dtype=np.float32)
                if v.ndim != 2 or v.shape[1] != STATE_DIM or not np.isfinite(v).all():
                    raise CheckpointError(f"normaliser {name}: need (K, {STATE_DIM}) finite values, "
                                          f"got shape {v.shape}")
                object.__setattr__(self, name, v)
            if self.chunk_mean.shape != self.chunk_std.shape or (self.chunk_std <= 0).any():
                raise CheckpointError("normaliser chunk statistics: equal shapes, positive std")
        if (self.state_std <= 0).any() or (self.delta_std <= 0).any():
            raise CheckpointError("normaliser std must be positive")

    @property
    def chunk(self) -> int:
        """Local steps the statistics cover (1 without chunk statistics)."""
        return 1 if self.chunk_std is None else len(self.chunk_std)

    # --- construction -------------------------------------------------------------------

    @staticmethod
    def from_arrays(
        states: np.ndarray, deltas: np.ndarray, min_std: float = MIN_STD,
        delta_min_std: float = DELTA_MIN_STD, chunks: np.ndarray | None = None,
    ) -> Normalizer:
        """Statistics of (N, 20) states and (N, 20) deltas, and of (N, K, 20) chunked local
        actions a(t+k) - s(t) when given."""
        states = np.asarray(states, dtype=np.float64).reshape(-1, STATE_DIM)
        deltas = np.asarray(deltas, dtype=np.float64).reshape(-1, STATE_DIM)
        if len(states) == 0:
            raise DatasetError(None, "no frames to compute normalisation statistics from")
        chunk_mean = chunk_std = None
        if chunks is not None:
            chunks = np.asarray(chunks, dtype=np.float64)
            chunk_mean, chunk_std = chunks.mean(0), np.maximum(chunks.std(0), delta_min_std)
        return Normalizer(
            states.mean(0),
            np.maximum(states.std(0), min_std),
            deltas.mean(0),
            np.maximum(deltas.std(0), delta_min_std),
            chunk_mean,
            chunk_std,
        )

    @staticmethod
    def from_stats(
        stats: dict, deltas: np.ndarray, min_std: float = MIN_STD, delta_min_std: float = DELTA_MIN_STD
    ) -> Normalizer:
        """State statistics from a dataset's `meta/stats.json` dict, delta ones from arrays."""
        entry = stats.get(STATE) if isinstance(stats, dict) else None
        if not entry or "mean" not in entry or "std" not in entry:
            raise DatasetError(None, f"meta/stats.json lacks mean/std of {STATE}")
        deltas = np.asarray(deltas, dtype=np.float64).reshape(-1, STATE_DIM)
        return Normalizer(
            np.asarray(entry["mean"], dtype=np.float64).reshape(-1),
            np.maximum(np.asarray(entry["std"], dtype=np.float64).reshape(-1), min_std),
            deltas.mean(0),
            np.maximum(deltas.std(0), delta_min_std),
        )

    # --- use ----------------------------------------------------------------------------

    def normalize_state(self, x: Array) -> Array:
        """(..., 20) state (or state trajectory / goal) -> normalised."""
        return (x - _like(self.state_mean, x)) / _like(self.state_std, x)

    def unnormalize_state(self, z: Array) -> Array:
        return z * _like(self.state_std, z) + _like(self.state_mean, z)

    def normalize_delta(self, x: Array) -> Array:
        """(..., 20) local action a(t) - s(t) -> normalised."""
        return (x - _like(self.delta_mean, x)) / _like(self.delta_std, x)

    def unnormalize_delta(self, z: Array) -> Array:
        return z * _like(self.delta_std, z) + _like(self.delta_mean, z)

    def _chunk_stats(self) -> tuple[np.ndarray, np.ndarray]:
        if self.chunk_std is None:
            return self.delta_mean[None], self.delta_std[None]
        return self.chunk_mean, self.chunk_std

    def normalize_chunk(self, x: Array) -> Array:
        """(..., K, 20) chunked local action a(t+k) - s(t) -> normalised, step by step."""
        mean, std = self._chunk_stats()
        return (x - _like(mean, x)) / _like(std, x)

    def unnormalize_chunk(self, z: Array) -> Array:
        mean, std = self._chunk_stats()
        return z * _like(std, z) + _like(mean, z)

    # --- storage ------------------------------------------------------------------------

    def save(self, directory: str | Path) -> None:
        """Write `normalizer.safetensors` and `normalizer.json` into `directory`."""
        d = Path(directory)
        d.mkdir(parents=True, exist_ok=True)
        fields = _FIELDS + (_CHUNK_FIELDS if self.chunk_std is not None else ())
        save_file({k: getattr(self, k) for k in fields}, str(d / "normalizer.safetensors"))
        as_created(d / "normalizer.safetensors")
        info = {"format": 1, "fields": list(fields), "state": STATE, "dim": STATE_DIM}
        (d / "normalizer.json").write_text(json.dumps(info, indent=2) + "\n")

    @staticmethod
    def load(directory: str | Path) -> Normalizer:
        path = Path(directory) / "normalizer.safetensors"
        if not path.is_file():
            raise CheckpointError(f"{path}: missing normaliser statistics")
        try:
            arrays = load_file(str(path))
        except Exception as e:  # safetensors raises its own error types
            raise CheckpointError(f"{path}: cannot read ({e})") from e
        missing = [k for k in _FIELDS if k not in arrays]
        if missing:
            raise CheckpointError(f"{path}: lacks {', '.join(missing)}")
        return Normalizer(**{k: arrays[k] for k in _FIELDS + _CHUNK_FIELDS if k in arrays})

    def same_states(self, other: Normalizer) -> bool:
        """Whether both normalise states alike (what a state-reading gaze predictor needs)."""
        return (np.array_equal(self.state_mean, other.state_mean)
                and np.array_equal(self.state_std, other.state_std))

    def equals(self, other: Normalizer) -> bool:
        if (self.chunk_std is None) != (other.chunk_std is None):
            return False
        fields = _FIELDS + (_CHUNK_FIELDS if self.chunk_std is not None else ())
        return all(np.array_equal(getattr(self, k), getattr(other, k)) for k in fields)


_FIELDS = ("state_mean", "state_std", "delta_mean", "delta_std")
_CHUNK_FIELDS = ("chunk_mean", "chunk_std")


def _like(v: np.ndarray, x: Array) -> Array:
    """`v` as the same kind of array as `x` (numpy or a torch tensor on x's device)."""
    if isinstance(x, torch.Tensor):
        return torch.as_tensor(v, dtype=x.dtype if x.is_floating_point() else torch.float32, device=x.device)
    return v
