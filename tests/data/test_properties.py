"""Property-based round trips over random lengths, image sizes, task strings and values."""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from daa.data.reader import DaaDataset
from daa.data.schema import EpisodeMeta, Schema
from daa.data.synthetic import make_episode
from daa.data.writer import DatasetWriter

even = st.integers(4, 20).map(lambda v: 2 * v)
tasks = st.text(min_size=1, max_size=40).filter(lambda s: s.strip())


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    lengths=st.lists(st.integers(1, 9), min_size=1, max_size=3),
    height=even,
    width=even,
    kind=st.sampled_from(["image", "video"]),
    task_list=st.lists(tasks, min_size=3, max_size=3),
    seed=st.integers(0, 2**16),
)
def test_any_episode_round_trips(lengths, height, width, kind, task_list, seed):
    schema = Schema(image_height=height, image_width=width, image_kind=kind)
    rng = np.random.default_rng(seed)
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp) / "ds"
        written = []
        with DatasetWriter(root, schema) as w:
            for i, n in enumerate(lengths):
                frames = make_episode(schema, n, rng)
                frames["observation.state"] = rng.normal(size=(n, 20)).astype(np.float32) * 1e3
                w.write_episode(frames, task_list[i], EpisodeMeta(task_group="grasp", seed=i))
                written.append(frames)
        ds = DaaDataset(root)
        assert ds.num_frames == sum(lengths)
        assert ds.tasks == list(dict.fromkeys(task_list[: len(lengths)]))
        for ep, frames in enumerate(written):
            assert ds.episode_task(ep) == task_list[ep]
            got = ds.episode(ep)
            for key in schema.numeric_keys:
                np.testing.assert_array_equal(got[key], frames[key])
            for key in schema.camera_keys:
                assert got[key].shape == frames[key].shape
                if kind == "image":
                    np.testing.assert_array_equal(got[key], frames[key])
