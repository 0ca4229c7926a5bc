"""The dataset round trip of the interim main job: write synthetic episodes, read them back,
compare, validate, summarise. Returns the figures so a caller (e.g. `daa demo`) prints them."""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from tqdm import tqdm

from daa.data.reader import DaaDataset
from daa.data.schema import EpisodeMeta, Schema
from daa.data.summary import format_summary
from daa.data.synthetic import TASKS, make_episode
from daa.data.validate import validate_dataset
from daa.data.writer import DatasetWriter, remove_dataset
from daa.errors import DatasetError


@dataclass(frozen=True)
class RoundTrip:
    """What the round trip measured."""

    root: Path
    """The dataset written."""
    episodes: int
    """Episodes written and read back."""
    frames: int
    """Frames written and read back."""
    numeric_exact: bool
    """Whether every numeric feature came back bit-exact (NaN gaze included)."""
    video_psnr_db: float
    """Lowest per-episode PSNR of the decoded camera frames against the written ones."""
    problems: list[str]
    """What `validate_dataset` found (empty when valid)."""
    write_s: float
    """Seconds spent writing."""
    summary: str
    """`daa dataset info`'s text for the dataset."""

    def report(self) -> str:
        ok = self.numeric_exact and not self.problems
        return "\n".join(
            [
                self.summary,
                "",
                f"round trip: {self.episodes} episodes, {self.frames} frames written in {self.write_s:.1f} s; "
                f"numeric bit-exact: {self.numeric_exact}; video PSNR >= {self.video_psnr_db:.1f} dB; "
                f"validate: {'valid' if not self.problems else f'{len(self.problems)} problem(s)'}",
                f"round trip {'PASSED' if ok else 'FAILED'}",
            ]
        )


def round_trip(
    root: str | Path,
    episodes: int = 4,
    length: int = 20,
    schema: Schema | None = None,
    seed: int = 0,
    overwrite: bool = True,
) -> RoundTrip:
    """Write `episodes` synthetic episodes to a fresh dataset at `root` and check them."""
    root = Path(root)
    schema = schema or Schema(image_height=90, image_width=160)
    if overwrite:
        remove_dataset(root)
    elif root.exists():
        raise DatasetError(root, "exists (pass overwrite=True to replace it)")
    rng = np.random.default_rng(seed)
    written = []
    t = time.perf_counter()
    with DatasetWriter(root, schema) as w:
        for ep in tqdm(range(episodes), desc="write episodes"):
            group, task = TASKS[ep % len(TASKS)]
            frames = make_episode(schema, length, rng)
            w.write_episode(frames, task, EpisodeMeta(task_group=group, seed=seed * 100003 + ep))
            written.append(frames)
    write_s = time.perf_counter() - t
    exact, psnr = True, float("inf")
    with DaaDataset(root) as ds:
        for ep, frames in enumerate(tqdm(written, desc="read back")):
            got = ds.episode(ep)
            exact &= all(
                np.array_equal(got[k], frames[k], equal_nan=True) for k in schema.numeric_keys
            )
            for key in schema.camera_keys:
                mse = np.mean((got[key].astype(np.float64) - frames[key]) ** 2)
                psnr = min(psnr, float("inf") if mse == 0 else 10 * np.log10(255.0**2 / mse))
        summary = format_summary(ds)
        n = ds.num_frames
    return RoundTrip(root, episodes, n, bool(exact), psnr, validate_dataset(root), write_s, summary)
