"""Synthetic episodes: moving coloured shapes and smooth arm trajectories.

For tests and the interim main job. The images move, so a video round trip is meaningful;
the state is a valid 20-D arm state (unit 6D rotations, gripper in [0, 1]); the gaze follows
the first shape (NaN now and then, as when a tracker loses the eye); the dual-action label
is 1 while the first shape is near the image centre and in the last 40% of the episode.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from daa.data.schema import (
    ACTION,
    ARM_STATE_DIM,
    DEPTH_LEFT,
    DUAL_ACTION,
    GAZE,
    IMAGE_LEFT,
    IMAGE_RIGHT,
    STATE,
    CameraIntrinsics,
    EpisodeMeta,
    Schema,
    StereoCalibration,
)
from daa.errors import ConfigError

TASKS = (
    ("grasp", "grasp the red nut with the right gripper"),
    ("grasp", "grasp the blue bolt with the left gripper"),
    ("place", "place the nut on the white plate with the right gripper"),
    ("move-bowl", "move the bowl with both grippers"),
)
COLOURS = np.array([[230, 40, 40], [40, 90, 230], [250, 210, 40]], dtype=np.uint8)


def _rot6d(angle: np.ndarray) -> np.ndarray:
    """6D rotation (first two columns of Rz(angle)), shape (T, 6)."""
    c, s, z = np.cos(angle), np.sin(angle), np.zeros_like(angle)
    return np.stack([c, s, z, -s, c, z], axis=1)


def make_episode(
    schema: Schema, length: int, rng: np.random.Generator, texture: int = 0
) -> dict[str, np.ndarray]:
    """A frames dict (T, ...) for every feature of `schema`, as DatasetWriter takes it.

    `texture` > 0 adds a drifting noise pattern of that amplitude (0..255) to the images,
    like a rendered tablecloth, so video codecs have real work (benchmarks).
    """
    h, w, t = schema.image_height, schema.image_width, length
    time = np.linspace(0.0, 1.0, t)
    # Shapes: centre paths (T, n, 2) in pixels.
    n = len(COLOURS)
    start = rng.uniform(0.15, 0.85, (n, 2)) * [w, h]
    end = rng.uniform(0.15, 0.85, (n, 2)) * [w, h]
    centres = start[None] + (end - start)[None] * time[:, None, None]
    radius = max(2, min(h, w) // 12)
    yy, xx = np.mgrid[0:h, 0:w]
    base = np.array([40, 120, 50], np.uint8)  # green tablecloth
    left = np.empty((t, h, w, 3), np.uint8)
    for i in range(t):
        img = np.empty((h, w, 3), np.uint8)
        img[:] = base
        img[:, :, 0] = (base[0] + 40 * yy / h).astype(np.uint8)
        for k in range(n):
            cx, cy = centres[i, k]
            mask = (
                (np.abs(xx - cx) < radius) & (np.abs(yy - cy) < radius)
                if k % 2
                else ((xx - cx) ** 2 + (yy - cy) ** 2 < radius**2)
            )
            img[mask] = COLOURS[k]
        left[i] = img
    if texture:
        noise = rng.integers(-texture, texture + 1, (h + t, w + t, 3)).astype(np.int16)
        noise = (noise + np.roll(noise, 1, 0) + np.roll(noise, 1, 1)) // 3
        for i in range(t):
            left[i] = np.clip(left[i] + noise[i : i + h, i : i + w], 0, 255).astype(np.uint8)
    shift = max(1, w // 40)  # the right camera sees the scene shifted by the disparity
    right = np.roll(left, -shift, axis=2)

    state = np.zeros((t + 1, 2 * ARM_STATE_DIM), np.float32)
    tt = np.linspace(0.0, 1.0, t + 1)
    for arm in range(2):
        o = arm * ARM_STATE_DIM
        p0, p1 = rng.uniform(-0.3, 0.3, 3), rng.uniform(-0.3, 0.3, 3)
        state[:, o : o + 3] = p0 + (p1 - p0) * tt[:, None] + [0.0, 0.0, 1.0]
        state[:, o + 3 : o + 9] = _rot6d(rng.uniform(-1, 1) * tt)
        state[:, o + 9] = 0.5 + 0.5 * np.cos(np.pi * tt * rng.uniform(1, 3))
    gaze = np.empty((t, 4), np.float32)
    gaze[:, 0] = centres[:, 0, 0] / w
    gaze[:, 1] = centres[:, 0, 1] / h
    gaze[:, 2] = (centres[:, 0, 0] - shift) / w
    gaze[:, 3] = gaze[:, 1]
    lost = rng.random(t) < 0.05
    lost[t // 2] = t >= 5  # always one lost sample in a long enough episode
    gaze[lost] = np.nan
    near = (np.hypot(centres[:, 0, 0] / w - 0.5, centres[:, 0, 1] / h - 0.5) < 0.25) | (time > 0.6)
    frames = {
        IMAGE_LEFT: left,
        IMAGE_RIGHT: right,
        STATE: state[:-1],
        ACTION: state[1:],
        GAZE: gaze,
        DUAL_ACTION: near.astype(np.int64)[:, None],
    }
    if schema.depth:
        depth = (800 + 300 * yy / h).astype(np.uint16)
        frames[DEPTH_LEFT] = np.repeat(depth[None], t, axis=0)
    return frames


def sample_calibration(schema: Schema, baseline: float = 0.063) -> StereoCalibration:
    """A rectified head camera for the synthetic images (about 60 degrees across), so
    that what needs a calibration (gaze anchoring, triangulation) runs on sample data."""
    w, h = schema.image_width, schema.image_height
    K = CameraIntrinsics(0.9 * w, 0.9 * w, w / 2, h / 2, w, h)
    left, right = np.eye(4), np.eye(4)
    left[0, 3], right[0, 3] = -baseline / 2, baseline / 2
    as_rows = lambda T: tuple(tuple(float(v) for v in row) for row in T)  # noqa: E731
    return StereoCalibration(K, K, baseline, as_rows(left), as_rows(right))


def write_sample_dataset(
    root: str | Path,
    episodes: int = 4,
    length: int = 20,
    schema: Schema | None = None,
    seed: int = 0,
    progress: bool = False,
) -> Path:
    """Write (or extend to) `episodes` synthetic episodes at `root`; returns the root.

    `episodes` and `length` must be >= 1 (checked before the folder is touched)."""
    from tqdm import tqdm

    from daa.data.writer import DatasetWriter

    for name, value in (("episodes", episodes), ("length", length)):
        if value < 1:
            raise ConfigError(f"sample dataset: {name} must be >= 1, got {value}")

    schema = schema or Schema(image_height=90, image_width=160)
    rng = np.random.default_rng(seed)
    with DatasetWriter(root, schema, sample_calibration(schema)) as writer:
        for ep in tqdm(
            range(writer.num_episodes, episodes), desc="sample episodes", disable=not progress
        ):
            group, task = TASKS[ep % len(TASKS)]
            ep_rng = np.random.default_rng([seed, ep])
            n = int(length + rng.integers(-length // 4, length // 4 + 1)) if length > 4 else length
            meta = EpisodeMeta(
                task_group=group,
                seed=seed * 100003 + ep,
                lighting=("easy", "medium", "difficult")[ep % 3],
            )
            writer.write_episode(make_episode(schema, max(1, n), ep_rng), task, meta)
    return Path(root)
